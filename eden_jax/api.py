"""The Python API: preset a config, train it, load a run, evaluate it. The CLIs are shells over these.

    import eden_jax

    cfg = eden_jax.preset("fast", scene="complex_room", total_steps=2_000_000, run_dir="runs/cr")
    result = eden_jax.train(cfg, progress_fn=lambda step, row: print(step, row["train/success_rate"]))
    result.eval["success_rate_mean_over_seeds"]     # the 1,000 test episodes at the end of training
    act = result.policy()                           # seed 0's deterministic policy, jitted, one observation
    run = eden_jax.load_run("runs/cr")              # the same run later, restored from its checkpoint
    record = eden_jax.evaluate(run, episodes=200, seed=7)

Errors are named and carry the message the CLI prints: `ConfigError` (a bad field, named as its flag),
`RunError` (a run directory that cannot be opened), `EncoderCheckpointError`, `DistributeError`,
`NonFiniteLoss` (the last good checkpoint is kept) and `TrainingStopped` (a signal or Ctrl-C: what was trained is
checkpointed and `train(resume_config(run_dir), resume=True)` goes on).
"""

from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path
from typing import Callable

import jax
import numpy as np

from eden_jax import evaluation
from eden_jax.interrupt import GracefulStop
from eden_jax.ppo import checkpoint
from eden_jax.ppo.build import build_trainer
from eden_jax.ppo.config import ConfigError, TrainConfig, check_resume, load_run_config, validate
from eden_jax.ppo.config import preset as _preset
from eden_jax.atomic_write import write_atomic
from eden_jax.runs import (CONFIG_FILE, DEVICES_FILE, METRICS_FILE, MetricsLog, Run, RunError, RunInUse, load_run,
                           note_devices, read_log_if_any, run_lock, truncate_log)

__all__ = ["ConfigError", "NonFiniteLoss", "RunError", "RunInUse", "TrainResult", "TrainingError", "TrainingStopped",
           "evaluate", "load_run", "preset", "resume_config", "train"]


class TrainingError(RuntimeError):
  """Training could not go on; the message says what is kept in the run directory."""


class NonFiniteLoss(TrainingError):
  """A loss turned NaN or infinite; the last good checkpoint is kept (the CLI's exit code 3)."""


class TrainingStopped(TrainingError):
  """A signal or Ctrl-C stopped training (the CLI's exit code 130); `step` is what the checkpoint holds."""

  def __init__(self, message: str, step: int | None):
    super().__init__(message)
    self.step = step


def callable_module(module_name: str, fn: Callable) -> None:
  """Make the module `module_name` callable as `fn`: `eden_jax.train` and `eden_jax.evaluate` are both the
  CLIs' modules (``python -m eden_jax.train``; Python sets a package's attribute to a submodule once it is
  imported) and the API's functions (`eden_jax.train(config)`)."""
  import types

  class _Callable(types.ModuleType):
    def __call__(self, *args, **kwargs):
      return fn(*args, **kwargs)

  sys.modules[module_name].__class__ = _Callable


def _platform() -> str:
  return "cpu" if jax.default_backend() == "cpu" else "gpu"


def preset(name: str = "fast", **overrides) -> TrainConfig:
  """The config of preset `name` (fast, paper, budget) for this machine's platform (`platform="cpu"|"gpu"`
  overrides it), with `overrides` (flat names, as the flags without dashes: ``num_envs=64``, ``encoder="online"``,
  ``encoder_mix=(0.1, 0.4)``; `preset=` names the preset too) on top. Validated: a bad
  field is a ConfigError naming it."""
  platform = overrides.pop("platform", None) or _platform()
  cfg = _preset(overrides.pop("preset", name), platform, **overrides)
  validate(cfg)
  return cfg


def resume_config(run_dir: str | Path, **changes) -> TrainConfig:
  """The stored config of the run in `run_dir` with the changes a resume may make (its length and logging
  cadence); ConfigError (RunError for a missing run) for anything else."""
  try:
    stored = load_run_config(Path(run_dir))
  except ConfigError as e:
    raise RunError(str(e)) from None
  cfg = check_resume(stored, changes).override(run_dir=str(Path(run_dir)))
  validate(cfg)
  return cfg


def default_run_dir(cfg: TrainConfig) -> str:
  """runs/<scene>-<modality>-<date>-<time>: where a run without --run-dir goes."""
  return str(Path("runs") / f"{Path(cfg.env.scene).stem}-{cfg.env.modality}-{time.strftime('%Y%m%d-%H%M%S')}")


def describe(cfg: TrainConfig) -> str:
  """One line on what `train(cfg)` will train, and where."""
  online = f" + online encoder ({cfg.online_encoder.input})" if cfg.online_encoder is not None else ""
  if cfg.online_encoder is not None and cfg.online_encoder.explore_envs:
    online += f" + {cfg.online_encoder.explore_envs} random-agent envs for it"
  online += f", {cfg.network.policy} policy on MJX physics" if cfg.env.physics else ""
  n = cfg.run.devices or jax.device_count()
  kind = jax.devices()[0].device_kind
  where = kind if n == 1 else f"{n} x {kind} (shard {cfg.run.shard})"
  env, ppo = cfg.env, cfg.ppo
  return (f"run {cfg.run.run_dir}: {env.scene} / {env.modality}{' + lidar' if env.lidar else ''}{online}, preset "
          f"{cfg.preset}, {ppo.num_seeds} seed(s) x {ppo.num_envs} envs, {ppo.total_iterations} iterations of "
          f"{cfg.ppo.batch_size:,} steps, on {where}")


@dataclasses.dataclass(frozen=True, eq=False)
class TrainResult:
  """What `train` hands back: the run directory, the last log point, the test record (eval.json) and the
  restored `run` (config, trainer, state of every seed)."""

  run_dir: Path
  metrics: dict
  eval: dict
  run: Run

  @property
  def params(self):
    """The policy parameters of every seed (leading axis: the seeds)."""
    return self.run.state.params

  def policy(self, seed_index: int = 0, deterministic: bool = True):
    """`Run.policy`: a jitted `(obs, key=None) -> action` of one seed for one env (the recurrent policy:
    `(obs, carry, key=None) -> (action, carry)` from `run.initial_carry()`)."""
    return self.run.policy(seed_index, deterministic)


def _chunk_summary(metrics: dict, num_seeds: int) -> dict:
  """Means over the chunk's iterations (and seeds) of each metric; per-seed lists for train/*."""
  out = {}
  for k, v in metrics.items():
    v = np.asarray(v, dtype=np.float64)  # [iterations, seeds]
    if k.startswith("train/episode_") or k == "train/success_rate":
      # Per-episode statistics, weighted by the episodes each iteration finished;
      # None (not 0) for a seed that finished none in this chunk.
      w = np.asarray(metrics["train/episodes"], dtype=np.float64)
      per_seed = np.where(w.sum(0) > 0, (v * w).sum(0) / np.maximum(w.sum(0), 1.0), np.nan)
    else:
      per_seed = v.mean(0)
    mean = float(np.nanmean(per_seed)) if np.any(np.isfinite(per_seed)) else None
    out[k] = mean
    if num_seeds > 1 and k.startswith("train/"):
      out.setdefault("per_seed", {})[k] = [None if not np.isfinite(x) else float(x) for x in per_seed]
  return out


def save_online_encoder(trainer, state, path: Path, step: int) -> None:
  """The first seed's online encoder in the drop-in format (`eden_jax.encoder.store`)."""
  from eden_jax.encoder.store import save_encoder

  cfg = trainer.cfg
  params = jax.tree.map(lambda x: x[0], state.encoder.params)
  save_encoder(path, params, trainer.online.module.cfg, trainer.online.input_size, cfg.env.scene,
               trained_by="online", run_dir=str(cfg.run.run_dir), env_steps=step, seed=cfg.ppo.seed)


def _eval_row(record: dict) -> dict:
  return {"eval/success_rate": record["success_rate_mean_over_seeds"],
          "eval/mean_reward": float(np.mean([s["mean_reward"]["mean"] for s in record["per_seed"]])),
          "eval/spl": float(np.mean([s["spl"]["mean"] for s in record["per_seed"]]))}


def train(config: TrainConfig, *, progress_fn: Callable[[int, dict], None] | None = None, resume: bool = False,
          start_fn: Callable[[str], None] | None = None) -> TrainResult:
  """Train `config` (in `config.run_dir`, or a new runs/<scene>-<modality>-<time>), evaluate it on its test
  episodes and return the result.

  `progress_fn(step, row)` gets every log point (the row metrics.jsonl gets); `start_fn(text)` the line
  `describe` gives, once the trainer is built. `resume`: go on from the run directory's last checkpoint
  (`resume_config` gives its config; a finished run is only evaluated again). The run directory gets
  config.json, metrics.jsonl, tb/, checkpoints/, devices.jsonl, eval.json and eval_trajectories.png.
  """
  cfg = config
  if not cfg.run.run_dir:
    cfg = cfg.override(run_dir=default_run_dir(cfg))
  validate(cfg)
  trainer = build_trainer(cfg)
  run_dir = Path(cfg.run.run_dir)
  with run_lock(run_dir):  # RunInUse while another process trains there
    return _train_in(cfg, trainer, run_dir, progress_fn, resume, start_fn)


def _train_in(cfg: TrainConfig, trainer, run_dir: Path, progress_fn, resume: bool, start_fn) -> TrainResult:
  """`train`'s work, in `run_dir`, whose writer lock the caller holds."""
  seeds = cfg.ppo.seeds
  start_step, state = 0, None
  if resume:  # into a template of shapes: the fresh init is built only when there is nothing to restore
    # The logs first (RunError for a damaged line before the last), so that a refusal leaves everything in place.
    logged = read_log_if_any(run_dir / METRICS_FILE)
    devices = read_log_if_any(run_dir / DEVICES_FILE)
    if not (run_dir / "checkpoints").is_dir() and logged:
      raise RunError(f"{run_dir}: checkpoints/ is missing, but {METRICS_FILE} logs training; refusing to start "
                     f"over in it (train into another --run-dir, or delete {METRICS_FILE} to start over here)")
    # A damaged newest checkpoint gives way to the one before it, and moves aside (CheckpointDamaged: none restores).
    start_step, state = checkpoint.restore(checkpoint.manager(run_dir), trainer.abstract_seeds(seeds),
                                           set_aside=True)
    if state is None:
      print(f"note: {run_dir} has no checkpoint yet; starting from scratch", file=sys.stderr)
      start_step = 0
  if state is None:
    state = trainer.init_seeds(seeds)
  state = trainer.distribute(state, cfg.run.devices, cfg.run.shard)  # DistributeError for a layout it cannot take
  log = MetricsLog(run_dir, start_step if resume else None)
  if resume:  # the segments trained after the checkpoint are redone; a torn last line goes (note_devices appends)
    truncate_log(run_dir / DEVICES_FILE, start_step, key="from_step", rows=devices)
  write_atomic(run_dir / CONFIG_FILE, cfg.to_json() + "\n")
  mngr = checkpoint.manager(run_dir)
  if start_fn is not None:
    start_fn(describe(cfg))

  batch, total_iters = cfg.ppo.batch_size, cfg.ppo.total_iterations
  it = int(np.asarray(state.iteration)[0])
  if it < total_iters:
    note_devices(run_dir, cfg, it * batch)
  calls, row = 0, {}
  last_saved = start_step if resume else None
  eval_key = evaluation.eval_key(cfg.ppo.seed)
  stop = GracefulStop("training")
  program = min(cfg.run.iterations_per_call, total_iters)  # one program: a shorter last call runs in it too
  try:
    with stop:  # a signal ends the loop after the call in flight (eden_jax.interrupt)
      while it < total_iters and not stop.requested:
        k = min(cfg.run.iterations_per_call, total_iters - it)
        compile_s = trainer.compile(state, program)
        t0 = time.perf_counter()
        new_state, metrics = trainer.run(state, k, program)
        metrics = jax.device_get(metrics)
        elapsed = time.perf_counter() - t0
        loss = np.asarray(metrics["loss/total"])
        if not np.all(np.isfinite(loss)):
          bad_it, bad_seed = np.argwhere(~np.isfinite(loss))[0]
          kept = f"the last good checkpoint (step {last_saved:,}) is kept" if last_saved is not None else \
              "no checkpoint had been written yet"
          raise NonFiniteLoss(f"non-finite loss at iteration {it + int(bad_it) + 1} (seed {seeds[int(bad_seed)]}); "
                              f"stopping, {kept} in {run_dir / 'checkpoints'}")
        state = new_state
        it += k
        calls += 1
        step = it * batch
        row = _chunk_summary(metrics, cfg.ppo.num_seeds)
        row.update({"iteration": it, "perf/sps": k * batch * cfg.ppo.num_seeds / elapsed,
                    "perf/sps_per_seed": k * batch / elapsed})
        if compile_s:
          row["perf/compile_s"] = compile_s
        if cfg.run.eval_every and calls % cfg.run.eval_every == 0 and it < total_iters:
          summaries, _ = evaluation.evaluate_seeds(trainer, state, eval_key, cfg.run.eval_episodes)
          row.update(_eval_row(evaluation.eval_record(cfg, summaries, step, True)))
        log.write(step, row)
        if progress_fn is not None:
          progress_fn(step, row)
        if calls % cfg.run.checkpoint_every == 0 or it >= total_iters:
          checkpoint.save(mngr, step, state, cfg)
          last_saved = step
  except KeyboardInterrupt:
    where = f"step {last_saved:,}" if last_saved is not None else "nothing saved yet"
    raise TrainingStopped(f"interrupted; last checkpoint: {where}. Continue with: python -m eden_jax.train "
                          f"--resume {run_dir}", last_saved) from None
  if last_saved != it * batch:
    checkpoint.save(mngr, it * batch, state, cfg)
  if stop.requested:
    done = "training is complete; the resume only evaluates" if it >= total_iters else f"of {total_iters * batch:,}"
    raise TrainingStopped(f"stopped by {stop.signal_name} at step {it * batch:,} ({done}), checkpointed. "
                          f"Continue with: python -m eden_jax.train --resume {run_dir}", it * batch)
  if trainer.online is not None:
    save_online_encoder(trainer, state, run_dir / "encoder", it * batch)
  try:
    summaries, raws = evaluation.evaluate_seeds(trainer, state, eval_key, cfg.run.eval_episodes)
  except KeyboardInterrupt:  # the training is safe in its checkpoint; only the test episodes are lost
    raise TrainingStopped(f"interrupted in the test episodes; training is complete and checkpointed at step "
                          f"{it * batch:,}. Evaluate with: python -m eden_jax.train --resume {run_dir}",
                          it * batch) from None
  record = evaluation.write_eval(run_dir, cfg, summaries, raws, it * batch, True)
  log.write(it * batch, _eval_row(record))
  run = Run(run_dir=run_dir, cfg=cfg, trainer=trainer, step=it * batch, state=state)
  return TrainResult(run_dir=run_dir, metrics={**row, **_eval_row(record)}, eval=record, run=run)


def evaluate(run: Run | str | Path, episodes: int | None = None, seed: int | None = None, stochastic: bool = False,
             name: str | None = None) -> dict:
  """The test record (what eval.json holds) of every seed of `run` (a `Run` or its directory) over `episodes`
  test episodes (default: the run's eval-episodes), from the starts of `seed` (default: the run's own, which
  recomputes the eval.json its training wrote), with the policy's mode (or sampled actions, `stochastic`).
  `name`: also write <name>.json and <name>_trajectories.png into the run directory."""
  if not isinstance(run, Run):
    run = load_run(run)
  if episodes is not None and episodes <= 0:
    raise ConfigError(f"episodes must be positive, got {episodes}")
  if name is not None and (not name or Path(name).name != name or name in (".", "..")):
    raise ConfigError(f"name is a file name without a folder, got {name!r}")
  cfg = run.cfg
  key = evaluation.eval_key(cfg.ppo.seed) if seed is None else jax.random.PRNGKey(seed)
  episodes = cfg.run.eval_episodes if episodes is None else episodes
  summaries, raws = evaluation.evaluate_seeds(run.trainer, run.state, key, episodes, deterministic=not stochastic)
  record = evaluation.eval_record(cfg, summaries, run.step, not stochastic)
  if name is not None:
    evaluation.save_eval(run.run_dir, cfg, record, raws, name)
  return record
