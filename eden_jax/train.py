"""Train EDEN policies with PPO: ``python -m eden_jax.train [options]``.

With no options: the `fast` preset sized for this machine, open_room, the
ground-truth grid code; on 2 CPU cores that is about a minute of training
followed by a 1,000-episode evaluation. Every option is a field of
`eden_jax.ppo.config.TrainConfig`; `--preset` picks the defaults the other
options override. The run directory gets config.json, metrics.jsonl,
TensorBoard events (tb/), orbax checkpoints (checkpoints/), devices.jsonl
(the card each training segment ran on), eval.json and eval_trajectories.png.
`--resume RUN_DIR` continues a run from its last checkpoint (only the length
and logging cadence may change).

Exit codes: 0 done, 2 bad options (nothing was compiled), 3 a non-finite loss
(the last good checkpoint is kept), 130 interrupted.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import jax
import numpy as np

from eden_jax import config_cli
from eden_jax.interrupt import GracefulStop
from eden_jax.ppo.distribute import DistributeError
from eden_jax.ppo.config import (ConfigError, TrainConfig, check_resume, load_run_config, preset,
                                 validate)
# The run directory's files live in eden_jax.runs; training_devices stays importable from here for the scripts.
from eden_jax.runs import CONFIG_FILE, MetricsLog, note_devices, training_devices  # noqa: F401


def env_options(cfg: TrainConfig) -> dict:
  """The `make_env` options of `cfg` besides scene, modality, LiDAR and extra sensors: its sensor settings,
  the office scenes' control period and, on the physics tier, the robot (so that other tools build the env a
  run was trained in)."""
  from eden_jax.envs import RobotConfig, SensorConfig
  from eden_jax.envs.camera import CameraConfig

  sensors = SensorConfig(detector_miss_rate=cfg.detector_miss_rate, detector_noise=cfg.detector_noise,
                         lidar_rays_per_beam=cfg.lidar_rays_per_beam, lidar_noise=cfg.lidar_noise,
                         camera=CameraConfig(width=cfg.image_size, height=cfg.image_size),
                         visual_extractor=cfg.visual_extractor, position_encoding=cfg.position_encoding)
  out = {"sensors": sensors, "physics": None}
  if cfg.physics:
    out["physics"] = RobotConfig(odometry_noise=cfg.odometry_noise, control_dt=cfg.control_period_s,
                                 substeps=cfg.physics_substeps)
  elif cfg.control_period:  # the kinematic tier of an office scene: the Jackal's speeds over one control period
    robot = RobotConfig()
    out.update(v_max=robot.v_max * cfg.control_period, w_max=robot.w_max * cfg.control_period)
  return out


def _devices_text(cfg: TrainConfig) -> str:
  n = cfg.devices or jax.device_count()
  kind = jax.devices()[0].device_kind
  return kind if n == 1 else f"{n} x {kind} (shard {cfg.shard})"


def build_trainer(cfg: TrainConfig, encoder_sensors: bool = False):
  """The Trainer of `cfg`; its env also reads the encoder's sensors when `cfg.encoder` is online or
  `encoder_sensors` is set (to evaluate a ground-truth policy with an encoder drop-in).

  Raises EncoderCheckpointError for an `encoder_init` that does not fit this env.
  """
  from eden_jax.encoder.online import ARCHITECTURES, ENCODER_INPUTS, encoder_sizes
  from eden_jax.encoder.store import EncoderCheckpointError, load_encoder
  from eden_jax.envs import make_env
  from eden_jax.ppo.training import Trainer

  extra = ENCODER_INPUTS[cfg.encoder_input] if (cfg.encoder == "online" or encoder_sensors) else ()
  env = make_env(cfg.scene, modality=cfg.modality, lidar=cfg.lidar, max_steps=cfg.max_steps or None,
                 extra_sensors=extra, **env_options(cfg))
  params = None
  if cfg.encoder == "online" and cfg.encoder_init:
    module, params, _ = load_encoder(cfg.encoder_init, *encoder_sizes(env))
    if module.cfg != ARCHITECTURES[cfg.encoder_arch]:
      raise EncoderCheckpointError(f"encoder {cfg.encoder_init} has another architecture than encoder-arch "
                                   f"{cfg.encoder_arch!r} ({module.cfg})")
  return Trainer(env, cfg, params)


def parse_config(argv: list[str] | None) -> tuple[TrainConfig, bool]:
  """(config, resuming) from the command line; ConfigError for anything that cannot run."""
  p = argparse.ArgumentParser(prog="python -m eden_jax.train", description=__doc__,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
  p.add_argument("--resume", metavar="RUN_DIR", default=None, help="continue the run in RUN_DIR")
  config_cli.add_fields(p, TrainConfig)
  args = p.parse_args(argv)
  given = config_cli.given(args, TrainConfig)
  if args.resume:
    stored = load_run_config(Path(args.resume))
    cfg = check_resume(stored, given)
    cfg = dataclasses.replace(cfg, run_dir=str(Path(args.resume)))
  else:
    name = given.pop("preset", "fast")
    platform = "cpu" if jax.default_backend() == "cpu" else "gpu"
    cfg = preset(name, platform, **given)  # an unknown name raises ConfigError
    if not cfg.run_dir:
      stamp = time.strftime("%Y%m%d-%H%M%S")
      cfg = dataclasses.replace(cfg, run_dir=str(Path("runs") / f"{Path(cfg.scene).stem}-{cfg.modality}-{stamp}"))
  validate(cfg)
  return cfg, bool(args.resume)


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
  save_encoder(path, params, trainer.online.module.cfg, trainer.online.input_size, cfg.scene,
               trained_by="online", run_dir=str(cfg.run_dir), env_steps=step, seed=cfg.seed)


def train(cfg: TrainConfig, resuming: bool) -> int:
  from tqdm import tqdm

  from eden_jax import evaluate
  from eden_jax.ppo import checkpoint

  from eden_jax.encoder.store import EncoderCheckpointError

  try:
    trainer = build_trainer(cfg)
  except EncoderCheckpointError as e:
    print(f"error: {e}", file=sys.stderr)
    return 2
  run_dir = Path(cfg.run_dir)
  run_dir.mkdir(parents=True, exist_ok=True)
  (run_dir / CONFIG_FILE).write_text(cfg.to_json() + "\n")
  seeds = cfg.seeds
  mngr = checkpoint.manager(run_dir)
  start_step, state = 0, None
  if resuming:  # into a template of shapes: the fresh init is built only when there is nothing to restore
    start_step, state = checkpoint.restore(mngr, trainer.abstract_seeds(seeds))
    if state is None:
      print(f"note: {run_dir} has no checkpoint yet; starting from scratch", file=sys.stderr)
      start_step = 0
  if state is None:
    state = trainer.init_seeds(seeds)
  try:
    state = trainer.distribute(state, cfg.devices, cfg.shard)
  except DistributeError as e:
    print(f"error: {e}", file=sys.stderr)
    return 2
  log = MetricsLog(run_dir, start_step if resuming else None)

  batch = cfg.batch_size
  total_iters = cfg.total_iterations
  it = int(np.asarray(state.iteration)[0])
  online = f" + online encoder ({cfg.encoder_input})" if cfg.encoder == "online" else ""
  if cfg.encoder == "online" and cfg.encoder_explore_envs:
    online += f" + {cfg.encoder_explore_envs} random-agent envs for it"
  online += f", {cfg.policy} policy on MJX physics" if cfg.physics else ""
  print(f"run {run_dir}: {cfg.scene} / {cfg.modality}{' + lidar' if cfg.lidar else ''}{online}, preset {cfg.preset}, "
        f"{cfg.num_seeds} seed(s) x {cfg.num_envs} envs, {total_iters} iterations of {batch:,} steps, "
        f"on {_devices_text(cfg)}", flush=True)
  # disable=None: a bar on a terminal, none in logs.
  bar = tqdm(total=total_iters * batch, initial=it * batch, unit="step", unit_scale=True, dynamic_ncols=True,
             disable=None,
             desc="train", file=sys.stdout)
  if it < total_iters:
    note_devices(run_dir, cfg, it * batch)
  calls = 0
  last_saved = start_step if resuming else None
  eval_key = evaluate.eval_key(cfg.seed)
  stop = GracefulStop("training")
  program = min(cfg.iterations_per_call, total_iters)  # one program: a shorter last call runs in it too
  try:
    with stop:  # a signal ends the loop after the call in flight (eden_jax.interrupt)
      while it < total_iters and not stop.requested:
        k = min(cfg.iterations_per_call, total_iters - it)
        compile_s = trainer.compile(state, program)
        t0 = time.perf_counter()
        new_state, metrics = trainer.run(state, k, program)
        metrics = jax.device_get(metrics)
        elapsed = time.perf_counter() - t0
        loss = np.asarray(metrics["loss/total"])
        if not np.all(np.isfinite(loss)):
          bad_it, bad_seed = np.argwhere(~np.isfinite(loss))[0]
          bar.close()
          kept = f"the last good checkpoint (step {last_saved:,}) is kept" if last_saved is not None else \
              "no checkpoint had been written yet"
          print(f"error: non-finite loss at iteration {it + int(bad_it) + 1} (seed {seeds[int(bad_seed)]}); "
                f"stopping, {kept} in {run_dir / 'checkpoints'}", file=sys.stderr)
          return 3
        state = new_state
        it += k
        calls += 1
        step = it * batch
        row = _chunk_summary(metrics, cfg.num_seeds)
        row.update({"iteration": it, "perf/sps": k * batch * cfg.num_seeds / elapsed,
                    "perf/sps_per_seed": k * batch / elapsed})
        if compile_s:
          row["perf/compile_s"] = compile_s
        if cfg.eval_every and calls % cfg.eval_every == 0 and it < total_iters:
          summaries, _ = evaluate.evaluate_seeds(trainer, state, eval_key, cfg.eval_episodes)
          row["eval/success_rate"] = float(np.mean([s["success_rate"] for s in summaries]))
          row["eval/mean_reward"] = float(np.mean([s["mean_reward"]["mean"] for s in summaries]))
          row["eval/spl"] = float(np.mean([s["spl"]["mean"] for s in summaries]))
        log.write(step, row)
        bar.update(k * batch)
        if row["train/success_rate"] is not None:
          bar.set_postfix(sps=f"{row['perf/sps']:.3g}", ret=f"{row['train/episode_return']:+.2f}",
                          success=f"{row['train/success_rate']:.2f}")
        if calls % cfg.checkpoint_every == 0 or it >= total_iters:
          checkpoint.save(mngr, step, state, cfg)
          last_saved = step
  except KeyboardInterrupt:
    bar.close()
    where = f"step {last_saved:,}" if last_saved is not None else "nothing saved yet"
    print(f"\ninterrupted; last checkpoint: {where}. Continue with: python -m eden_jax.train --resume {run_dir}",
          file=sys.stderr)
    return 130
  bar.close()
  if last_saved != it * batch:
    checkpoint.save(mngr, it * batch, state, cfg)
  if stop.requested:
    done = "training is complete; the resume only evaluates" if it >= total_iters else f"of {total_iters * batch:,}"
    print(f"stopped by {stop.signal_name} at step {it * batch:,} ({done}), checkpointed. "
          f"Continue with: python -m eden_jax.train --resume {run_dir}", file=sys.stderr)
    return 130
  if trainer.online is not None:
    save_online_encoder(trainer, state, run_dir / "encoder", it * batch)

  try:
    summaries, raws = evaluate.evaluate_seeds(trainer, state, eval_key, cfg.eval_episodes)
  except KeyboardInterrupt:  # the training is safe in its checkpoint; only the test episodes are lost
    print(f"\ninterrupted in the test episodes; training is complete and checkpointed at step {it * batch:,}. "
          f"Evaluate with: python -m eden_jax.train --resume {run_dir}", file=sys.stderr)
    return 130
  record = evaluate.write_eval(run_dir, cfg, summaries, raws, it * batch, True)
  log.write(it * batch, {"eval/success_rate": record["success_rate_mean_over_seeds"],
                         "eval/mean_reward": float(np.mean([s["mean_reward"]["mean"] for s in summaries])),
                         "eval/spl": float(np.mean([s["spl"]["mean"] for s in summaries]))})
  print(evaluate.format_summary(record))
  print(f"wrote {run_dir}/eval.json, eval_trajectories.png, metrics.jsonl, checkpoints/")
  return 0


def main(argv: list[str] | None = None) -> int:
  try:
    cfg, resuming = parse_config(argv)
  except ConfigError as e:
    print(f"error: {e}", file=sys.stderr)
    return 2
  return train(cfg, resuming)


if __name__ == "__main__":
  sys.exit(main())
