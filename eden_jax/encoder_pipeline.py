"""The paper's sequential encoder pipeline as functions: collect a dataset, train the encoder on it, drop it in
front of a ground-truth policy, analyze its code (``python -m eden_jax.encoder`` is a shell over these).

    import eden_jax
    data = eden_jax.collect_dataset("complex_room", "runs/enc/data.npz", policy="runs/complex_room-grid")
    eden_jax.train_encoder(data, "runs/enc/encoder", scene="complex_room", max_minutes=4)
    record = eden_jax.evaluate_dropin("runs/complex_room-grid", "runs/enc/encoder", episodes=1000)
    summary = eden_jax.analyze_encoder("runs/enc/encoder")

1. `collect_dataset`: windows of encoder inputs (landmark features + velocity) and ground-truth targets (grid
   code + heading) from a random agent and, with a policy run, from that policy (half each). Default size: the
   paper's 20,000 windows x 400 steps on a GPU, 512 x 400 on a CPU.
2. `train_encoder`: the encoder by MSE on sub-sequences of varying length, the carry starting from the paper's h0
   (`eden_jax.encoder.supervised`); an encoder folder (encoder.json + params.npz), metrics.jsonl and checkpoints
   (`resume=True` continues from the last one).
3. `evaluate_dropin`: a policy trained on the ground-truth code, fed the encoder's prediction instead, over
   1,000 episodes; the same starts with the ground truth beside it.
4. `analyze_encoder`: heatmaps, gridness, position decoding and darkness (`eden_jax.analysis.encoder_report`) on
   fresh random-agent episodes.

Bad input raises PipelineError (a ConfigError; also DatasetError, EncoderCheckpointError, SceneError), naming
the file or option.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from pathlib import Path

import jax
import numpy as np

from eden_jax.api import NonFiniteLoss, TrainingStopped
from eden_jax.ppo.config import ConfigError


class PipelineError(ConfigError):
  """Input the encoder pipeline cannot use (a policy of another scene, a dataset too small to split, ...)."""


def _check_counts(positive: tuple[str, ...] = (), **counts) -> None:
  """Counts are >= 0 (0: the default), those named in `positive` > 0."""
  for name, value in counts.items():
    if value < 0 or (name in positive and value == 0):
      raise PipelineError(f"{name} must be positive, got {value}")


def _on_gpu() -> bool:
  return jax.default_backend() != "cpu"


def _load_policy_run(run_dir: Path, encoder_sensors: bool = False):
  """(cfg, trainer, env steps, stacked state) of a finished training run."""
  from eden_jax.runs import RunError, load_run

  try:  # with encoder_sensors the same policy in an env that also reads the encoder's sensors
    run = load_run(run_dir, encoder_sensors=encoder_sensors)
  except RunError as e:
    raise PipelineError(str(e)) from None
  return run.cfg, run.trainer, run.step, run.state


def collect_dataset(scene: str, out: str | Path, *, windows: int = 0, length: int = 0, max_steps: int = 0,
                    policy: str | Path | None = None, batch: int = 0, seed: int = 0) -> Path:
  """Windows of encoder inputs and targets from the random agent and, with `policy` (a run directory), from that
  policy (half each), saved as the dataset `out` (.npz); its path. `windows` 0: 20,000 on a GPU, 512 on a CPU;
  `length` 0: `max_steps`, 0: the scene's; `batch` 0: 2,048 envs on a GPU, 256 on a CPU."""
  from eden_jax.encoder.dataset import collect, save_dataset

  from eden_jax.ppo.config import preset
  from eden_jax.scenes import load_scene
  from eden_jax.ppo.build import env_options

  _check_counts(windows=windows, length=length, max_steps=max_steps, batch=batch)
  n = windows or (20_000 if _on_gpu() else 512)
  batch = batch or (2048 if _on_gpu() else 256)
  scene_steps = load_scene(scene).max_steps
  max_steps = max_steps or scene_steps
  length = length or max_steps
  key = jax.random.PRNGKey(seed)
  parts = {}
  t0 = time.perf_counter()
  if policy:
    cfg, trainer, step, state = _load_policy_run(Path(policy))
    if Path(cfg.env.scene).stem != Path(scene).stem:
      raise PipelineError(f"policy {policy} was trained in {cfg.env.scene!r}, not in {scene!r}")
    params = jax.tree.map(lambda x: x[0], state.params)
    normalizer = jax.tree.map(lambda x: x[0], state.normalizer)
    options = env_options(cfg)
    if trainer.recurrent:
      act = lambda c, obs, start, k: trainer.act(params, normalizer, c, obs, start, k)
      carry = trainer.initial_policy_carry
    else:
      act, carry = (lambda obs, k: trainer.policy(params, normalizer, obs, k)), None
    n_pol = n // 2
    parts["policy"] = collect(scene, n_pol, length, jax.random.fold_in(key, 1), act,
                              max_steps=max_steps, batch=batch, modality=cfg.env.modality, lidar=cfg.env.lidar,
                              policy_carry=carry, env_options=options)
    n -= n_pol
  else:
    print("note: no policy given; every window comes from the random agent", file=sys.stderr)
    options = env_options(preset("fast", scene=scene))  # the scene tier's env (physics in the offices)
  # The random agent moves in the same env (physics tier or not) as the policy.
  parts["random"] = collect(scene, n, length, jax.random.fold_in(key, 2), max_steps=max_steps, batch=batch,
                            env_options={"physics": options["physics"]})
  path = save_dataset(out, parts, scene)
  total = sum(p["inputs"].shape[0] for p in parts.values())
  sources = ", ".join(f"{k} {v['inputs'].shape[0]:,}" for k, v in parts.items())
  print(f"wrote {path}: {total:,} windows x {length} steps ({sources}) in {time.perf_counter() - t0:.1f} s")
  return path


def train_encoder(dataset: str | Path, out: str | Path, *, scene: str = "complex_room", arch: str = "miniworld",
                  steps: int = 0, batch: int = 0, min_length: int = 20, max_length: int = 0,
                  learning_rate: float = 1e-3, steps_per_call: int = 50, val_fraction: float = 0.1,
                  darkness: float = 0.0, seed: int = 0, resume: bool = False, max_minutes: float = 0.0) -> dict:
  """The encoder `arch` trained by MSE on sub-sequences of `dataset`'s windows (`eden_jax.encoder.supervised`),
  into the encoder folder `out` (encoder.json, params.npz, metrics.jsonl, checkpoints/; `resume` continues there);
  the held-out errors. `steps` 0: 20,000 on a GPU, 300 on a CPU; `batch` 0: 256 / 32; `max_minutes`: stop (and
  write the encoder) after this much training time. Raises EncoderTrainingError for a non-finite loss and
  TrainingStopped on Ctrl-C (the last checkpoint is kept)."""
  import jax.numpy as jnp
  from eden_jax.ppo import checkpoint
  from eden_jax.runs import METRICS_FILE, truncate_log

  from eden_jax.analysis.decoding import code_table
  from eden_jax.analysis.encoder_report import decoding_errors
  from eden_jax.encoder.dataset import load_dataset
  from eden_jax.encoder.online import ARCHITECTURES, encoder_sizes
  from eden_jax.encoder.store import save_encoder
  from eden_jax.encoder.supervised import (SupervisedConfig, SupervisedState, make_optimizer, predict_windows,
                                           train_steps)
  from eden_jax.envs import make_env
  from eden_jax.networks.grid_encoder import count_params, init_encoder

  _check_counts(steps=steps, batch=batch)
  out = Path(out)
  env = make_env(scene, extra_sensors=("landmarks", "velocity"))
  input_size, output_size = encoder_sizes(env)
  grid_cells = env.unwrapped.sensors.size("grid")
  arrays, meta = load_dataset(dataset, scene, input_size, output_size)
  t_win = arrays["inputs"].shape[1]
  cfg = SupervisedConfig(steps=steps or (20_000 if _on_gpu() else 300), batch=batch or
                         (256 if _on_gpu() else 32), min_length=min_length,
                         max_length=min(max_length or t_win, t_win), learning_rate=learning_rate,
                         steps_per_call=steps_per_call, darkness=darkness)
  if not 0.0 <= cfg.darkness <= 1.0:
    raise PipelineError(f"--darkness is a fraction of sub-sequences, got {cfg.darkness}")
  if not 1 <= cfg.min_length <= cfg.max_length:
    raise PipelineError(f"--min-length {cfg.min_length} must be between 1 and --max-length {cfg.max_length}")
  if arch not in ARCHITECTURES:
    raise PipelineError(f"unknown --arch {arch!r}; choose {', '.join(ARCHITECTURES)}")
  n_val = max(1, int(round(arrays["inputs"].shape[0] * val_fraction)))
  if n_val >= arrays["inputs"].shape[0]:
    raise PipelineError(f"dataset {dataset} has too few windows ({arrays['inputs'].shape[0]}) for a validation split")
  dev = jnp.asarray
  train_data = {k: dev(arrays[k][:-n_val]) for k in ("inputs", "targets", "starts")}
  val = {k: arrays[k][-n_val:][:256] for k in arrays}
  settings = {"dataset": str(dataset), "scene": scene, "arch": arch, "seed": seed,
              **dataclasses.asdict(cfg)}
  out.mkdir(parents=True, exist_ok=True)
  settings_path = out / "train_config.json"
  if resume:
    if not settings_path.is_file():
      raise PipelineError(f"--resume: {out} holds no encoder training (no train_config.json)")
    stored = json.loads(settings_path.read_text())
    changed = {k: (stored.get(k), v) for k, v in settings.items() if k != "steps" and stored.get(k) != v}
    if changed:
      raise PipelineError(f"--resume with other settings than the stored run: {changed}")
  settings_path.write_text(json.dumps(settings, indent=1) + "\n")

  module, params = init_encoder(jax.random.PRNGKey(seed), ARCHITECTURES[arch], input_size)
  tx = make_optimizer(cfg)
  state = SupervisedState(params, tx.init(params), jax.random.PRNGKey(seed + 1), jnp.zeros((), jnp.int32))
  mngr = checkpoint.manager(out)
  metrics_path = out / METRICS_FILE
  seconds_before = 0.0  # training seconds of the runs this one resumes (wall time is summed over them)
  if resume and mngr.latest_step() is not None:
    step0, state = checkpoint.restore(mngr, state)
    keep = truncate_log(metrics_path, step0)
    seconds_before = keep[-1]["seconds"] if keep else 0.0
    print(f"resuming {out} at step {step0:,}")
  elif metrics_path.exists():
    metrics_path.unlink()
  print(f"encoder ({arch}, {count_params(params):,} parameters) on {dataset}: "
        f"{train_data['inputs'].shape[0]:,} windows for training, {n_val:,} held out; {cfg.steps:,} steps of "
        f"{cfg.batch} sub-sequences of {cfg.min_length}-{cfg.max_length} steps, on {jax.devices()[0].device_kind}",
        flush=True)
  val_loss = lambda p: float(predict_windows(module, p, dev(val["inputs"]), dev(val["targets"]),
                                             dev(val["starts"]), grid_cells=grid_cells)[0])
  step = int(state.step)
  program = min(cfg.steps_per_call, cfg.steps)  # one compiled length for every call, the last one included
  t0 = time.perf_counter()
  stopped_early = False
  try:
    while step < cfg.steps:
      if max_minutes and time.perf_counter() - t0 > 60 * max_minutes:
        stopped_early = True
        print(f"stopping at step {step:,} of {cfg.steps:,}: --max-minutes {max_minutes} reached "
              "(the same command with --resume continues)")
        break
      k = min(program, cfg.steps - step)
      state, losses = train_steps(state, train_data, np.int32(k), encoder=module, cfg=cfg, tx=tx,
                                  grid_cells=grid_cells, num_steps=program)
      losses = np.asarray(jax.device_get(losses))[:k]
      if not np.all(np.isfinite(losses)):
        raise NonFiniteLoss(f"non-finite encoder loss at step {step + int(np.argmax(~np.isfinite(losses))) + 1}; "
                            f"the last checkpoint in {out / 'checkpoints'} is kept")
      step += k
      row = {"step": step, "train_loss": float(losses.mean()), "val_loss": val_loss(state.params),
             "seconds": seconds_before + time.perf_counter() - t0}
      with metrics_path.open("a") as f:
        f.write(json.dumps(row) + "\n")
      if (step // cfg.steps_per_call) % 10 == 0 or step >= cfg.steps or (
          max_minutes and time.perf_counter() - t0 > 60 * max_minutes):
        print(f"  step {step:,}: train MSE {row['train_loss']:.4f}, held-out MSE {row['val_loss']:.4f}", flush=True)
        checkpoint.save(mngr, step, state)
  except KeyboardInterrupt:
    raise TrainingStopped(f"interrupted; continue with the same command and --resume (last checkpoint: "
                          f"{mngr.latest_step()})", mngr.latest_step()) from None
  if mngr.latest_step() != step:
    checkpoint.save(mngr, step, state)
  table = code_table(env.unwrapped.scene, env.unwrapped.sensors.cells, 0.05)
  _, pred = predict_windows(module, state.params, dev(val["inputs"]), dev(val["targets"]), dev(val["starts"]),
                            grid_cells=grid_cells)
  pos_err, hd_err = decoding_errors(np.asarray(pred), val["poses"], table, grid_cells)
  final = {"val_loss": val_loss(state.params), "val_median_position_error_m": float(np.median(pos_err)),
           "val_median_heading_error_deg": float(np.degrees(np.median(hd_err)))}
  save_encoder(out, state.params, module.cfg, input_size, scene, trained_by="supervised", steps=step,
               planned_steps=cfg.steps, stopped_early=stopped_early, dataset=str(dataset), dataset_meta=meta,
               batch=cfg.batch, seconds=seconds_before + time.perf_counter() - t0, **final)
  print(f"held-out MSE {final['val_loss']:.4f}, median position error {final['val_median_position_error_m']:.3f} m, "
        f"median heading error {final['val_median_heading_error_deg']:.1f} deg")
  print(f"wrote {out}/encoder.json, params.npz, metrics.jsonl, checkpoints/")
  return {"steps": step, "stopped_early": stopped_early, **final}



def evaluate_dropin(run: str | Path, encoder: str | Path, *, episodes: int = 1000, seed: int = 12345,
                    out: str | Path | None = None) -> dict:
  """The policy of `run` (trained on the ground-truth grid code) fed the prediction of the encoder folder `encoder`
  instead, over `episodes` test episodes from the starts of `seed`, with the ground truth on the same starts
  beside it; writes dropin_eval.json and its trajectories into `out` (default: the encoder folder) and returns
  the record."""
  from eden_jax import evaluation as evaluate
  from eden_jax.encoder.online import EncoderReader, encoder_sizes
  from eden_jax.encoder.store import load_encoder

  _check_counts(("episodes",), episodes=episodes)
  cfg, trainer, step, state = _load_policy_run(Path(run), encoder_sensors=True)
  if cfg.env.modality != "grid":
    raise PipelineError(f"run {run} reads the {cfg.env.modality!r} modality; the encoder replaces the grid code")
  module, params, record = load_encoder(encoder, *encoder_sizes(trainer.env))
  if Path(record.get("scene", "")).stem != Path(cfg.env.scene).stem:
    raise PipelineError(f"encoder {encoder} was trained in {record.get('scene')!r}, the policy in {cfg.env.scene!r}")
  reader = EncoderReader(trainer.env, module)
  key = jax.random.PRNGKey(seed)
  out = Path(out or encoder)
  summaries, raws = evaluate.evaluate_seeds(trainer, state, key, episodes, reader=reader,
                                            encoder_params=params)
  gt, _ = evaluate.evaluate_seeds(trainer, state, key, episodes)  # the same starts, ground-truth code
  rec = evaluate.write_eval(out, cfg, summaries, raws, step, True, name="dropin_eval",
                            encoder=f"encoder {encoder}")
  rec["policy_run"] = str(run)
  rec["ground_truth_same_starts"] = [{"success_rate": s["success_rate"], "spl": s["spl"]["mean"],
                                      "mean_reward": s["mean_reward"]["mean"]} for s in gt]
  (out / "dropin_eval.json").write_text(json.dumps(rec, indent=1) + "\n")
  print(evaluate.format_summary(rec))
  print("  same starts with the ground-truth code: " +
        ", ".join(f"success {s['success_rate']:.1%}" for s in rec["ground_truth_same_starts"]))
  print(f"wrote {out / 'dropin_eval.json'} and {out / 'dropin_eval_trajectories.png'}")
  return rec



def analyze_encoder(encoder: str | Path, *, scene: str = "", windows: int = 0, length: int = 400,
                    darkness_after: int = 100, seed: int = 777, out: str | Path | None = None) -> dict:
  """Heatmaps, gridness, position decoding and darkness of the encoder folder `encoder` on fresh random-agent
  episodes (`eden_jax.analysis.encoder_report`), into `out` (default: ENCODER/analysis); the summary.
  `scene` default: the encoder's; `windows` 0: 2,000 on a GPU, 128 on a CPU."""
  from eden_jax.analysis.encoder_report import analyze_encoder
  from eden_jax.encoder.dataset import collect
  from eden_jax.encoder.online import encoder_sizes
  from eden_jax.encoder.store import load_encoder
  from eden_jax.envs import make_env

  _check_counts(("length",), windows=windows, length=length)
  enc_dir = Path(encoder)
  _, _, record = load_encoder(enc_dir)
  scene = scene or record.get("scene")
  env = make_env(scene, extra_sensors=("landmarks", "velocity")).unwrapped
  module, params, record = load_encoder(enc_dir, *encoder_sizes(env))
  n = windows or (2000 if _on_gpu() else 128)
  if not 0 < darkness_after < length:
    raise PipelineError(f"--darkness-after {darkness_after} must lie inside the window of {length} steps")
  from eden_jax.ppo.config import preset
  from eden_jax.ppo.build import env_options

  physics = env_options(preset("fast", scene=scene))["physics"]  # the scene tier's motion (physics in the offices)
  data = collect(scene, n, length, jax.random.PRNGKey(seed), max_steps=length,
                 batch=2048 if _on_gpu() else 256, env_options={"physics": physics})
  out = Path(out or enc_dir / "analysis")
  summary = analyze_encoder(module, params, env.scene, env.sensors.cells, data, out, darkness_after,
                            label=f"{Path(scene).stem}: {_encoder_label(enc_dir)}")
  for k, v in summary.items():
    print(f"  {k}: {v:.4g}" if isinstance(v, float) else f"  {k}: {v}")
  print(f"wrote {out}/summary.json, heatmaps, gridness, decoding, darkness (.png + .json)")
  return summary


def _encoder_label(enc_dir: Path) -> str:
  """'online encoder of run R' for the encoder a `train --encoder online` run keeps, else 'encoder DIR'."""
  if (enc_dir.parent / "config.json").is_file():
    return f"online encoder of run {enc_dir.parent.name}"
  return f"encoder {enc_dir.parent.name}/{enc_dir.name}" if enc_dir.name == "encoder" else f"encoder {enc_dir.name}"
