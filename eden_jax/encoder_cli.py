"""The paper's sequential encoder pipeline: ``python -m eden_jax.encoder collect|train|evaluate|analyze``.

1. ``collect``: windows of encoder inputs (landmark features + velocity) and
   ground-truth targets (grid code + heading) from a random agent and, with
   ``--policy RUN_DIR``, from a trained policy (half each). Default size: the
   paper's 20,000 windows x 400 steps on a GPU, 512 x 400 on a CPU.
2. ``train``: the encoder by MSE on sub-sequences of varying length, the carry
   starting from the paper's h0 (`eden_jax.encoder.supervised`); writes an
   encoder folder (encoder.json + params.npz), metrics.jsonl and checkpoints
   (``--resume`` continues from the last one).
3. ``evaluate``: a policy trained on the ground-truth code, fed the encoder's
   prediction instead (drop-in), over 1,000 episodes; the same starts with the
   ground truth beside it.
4. ``analyze``: heatmaps, gridness, position decoding and darkness
   (`eden_jax.analysis.encoder_report`) on fresh random-agent episodes.

Exit codes: 0 done, 2 bad input (a message names the file or option), 130 interrupted.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import jax
import numpy as np

from eden_jax.encoder.dataset import DatasetError
from eden_jax.encoder.store import EncoderCheckpointError


class UsageError(ValueError):
  pass


def _on_gpu() -> bool:
  return jax.default_backend() != "cpu"


def _load_policy_run(run_dir: Path, encoder_sensors: bool = False):
  """(cfg, trainer, env steps, stacked state) of a finished training run."""
  from eden_jax.runs import RunError, load_run

  try:  # with encoder_sensors the same policy in an env that also reads the encoder's sensors
    run = load_run(run_dir, encoder_sensors=encoder_sensors)
  except RunError as e:
    raise UsageError(str(e)) from None
  return run.cfg, run.trainer, run.step, run.state


# -- collect ------------------------------------------------------------------------------

def cmd_collect(args) -> int:
  from eden_jax.encoder.dataset import collect, save_dataset

  from eden_jax.ppo.config import preset
  from eden_jax.scenes import load_scene
  from eden_jax.ppo.build import env_options

  n = args.windows or (20_000 if _on_gpu() else 512)
  batch = args.batch or (2048 if _on_gpu() else 256)
  scene_steps = load_scene(args.scene).max_steps
  max_steps = args.max_steps or scene_steps
  length = args.length or max_steps
  key = jax.random.PRNGKey(args.seed)
  parts = {}
  t0 = time.perf_counter()
  if args.policy:
    cfg, trainer, step, state = _load_policy_run(Path(args.policy))
    if Path(cfg.scene).stem != Path(args.scene).stem:
      raise UsageError(f"policy {args.policy} was trained in {cfg.scene!r}, not in {args.scene!r}")
    params = jax.tree.map(lambda x: x[0], state.params)
    normalizer = jax.tree.map(lambda x: x[0], state.normalizer)
    options = env_options(cfg)
    if trainer.recurrent:
      policy = lambda c, obs, start, k: trainer.act(params, normalizer, c, obs, start, k)
      carry = trainer.initial_policy_carry
    else:
      policy, carry = (lambda obs, k: trainer.policy(params, normalizer, obs, k)), None
    n_pol = n // 2
    parts["policy"] = collect(args.scene, n_pol, length, jax.random.fold_in(key, 1), policy,
                              max_steps=max_steps, batch=batch, modality=cfg.modality, lidar=cfg.lidar,
                              policy_carry=carry, env_options=options)
    n -= n_pol
  else:
    print("note: no --policy given; every window comes from the random agent", file=sys.stderr)
    options = env_options(preset("fast", scene=args.scene))  # the scene tier's env (physics in the offices)
  # The random agent moves in the same env (physics tier or not) as the policy.
  parts["random"] = collect(args.scene, n, length, jax.random.fold_in(key, 2), max_steps=max_steps, batch=batch,
                            env_options={"physics": options["physics"]})
  path = save_dataset(args.out, parts, args.scene)
  total = sum(p["inputs"].shape[0] for p in parts.values())
  sources = ", ".join(f"{k} {v['inputs'].shape[0]:,}" for k, v in parts.items())
  print(f"wrote {path}: {total:,} windows x {length} steps ({sources}) in {time.perf_counter() - t0:.1f} s")
  return 0


# -- train --------------------------------------------------------------------------------

def cmd_train(args) -> int:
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

  out = Path(args.out)
  env = make_env(args.scene, extra_sensors=("landmarks", "velocity"))
  input_size, output_size = encoder_sizes(env)
  grid_cells = env.unwrapped.sensors.size("grid")
  arrays, meta = load_dataset(args.dataset, args.scene, input_size, output_size)
  t_win = arrays["inputs"].shape[1]
  cfg = SupervisedConfig(steps=args.steps or (20_000 if _on_gpu() else 300), batch=args.batch or
                         (256 if _on_gpu() else 32), min_length=args.min_length,
                         max_length=min(args.max_length or t_win, t_win), learning_rate=args.learning_rate,
                         steps_per_call=args.steps_per_call, darkness=args.darkness)
  if not 0.0 <= cfg.darkness <= 1.0:
    raise UsageError(f"--darkness is a fraction of sub-sequences, got {cfg.darkness}")
  if not 1 <= cfg.min_length <= cfg.max_length:
    raise UsageError(f"--min-length {cfg.min_length} must be between 1 and --max-length {cfg.max_length}")
  if args.arch not in ARCHITECTURES:
    raise UsageError(f"unknown --arch {args.arch!r}; choose {', '.join(ARCHITECTURES)}")
  n_val = max(1, int(round(arrays["inputs"].shape[0] * args.val_fraction)))
  if n_val >= arrays["inputs"].shape[0]:
    raise UsageError(f"dataset {args.dataset} has too few windows ({arrays['inputs'].shape[0]}) for a validation split")
  dev = jnp.asarray
  train_data = {k: dev(arrays[k][:-n_val]) for k in ("inputs", "targets", "starts")}
  val = {k: arrays[k][-n_val:][:256] for k in arrays}
  settings = {"dataset": str(args.dataset), "scene": args.scene, "arch": args.arch, "seed": args.seed,
              **dataclasses.asdict(cfg)}
  out.mkdir(parents=True, exist_ok=True)
  settings_path = out / "train_config.json"
  if args.resume:
    if not settings_path.is_file():
      raise UsageError(f"--resume: {out} holds no encoder training (no train_config.json)")
    stored = json.loads(settings_path.read_text())
    changed = {k: (stored.get(k), v) for k, v in settings.items() if k != "steps" and stored.get(k) != v}
    if changed:
      raise UsageError(f"--resume with other settings than the stored run: {changed}")
  settings_path.write_text(json.dumps(settings, indent=1) + "\n")

  module, params = init_encoder(jax.random.PRNGKey(args.seed), ARCHITECTURES[args.arch], input_size)
  tx = make_optimizer(cfg)
  state = SupervisedState(params, tx.init(params), jax.random.PRNGKey(args.seed + 1), jnp.zeros((), jnp.int32))
  mngr = checkpoint.manager(out)
  metrics_path = out / METRICS_FILE
  seconds_before = 0.0  # training seconds of the runs this one resumes (wall time is summed over them)
  if args.resume and mngr.latest_step() is not None:
    step0, state = checkpoint.restore(mngr, state)
    keep = truncate_log(metrics_path, step0)
    seconds_before = keep[-1]["seconds"] if keep else 0.0
    print(f"resuming {out} at step {step0:,}")
  elif metrics_path.exists():
    metrics_path.unlink()
  print(f"encoder ({args.arch}, {count_params(params):,} parameters) on {args.dataset}: "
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
      if args.max_minutes and time.perf_counter() - t0 > 60 * args.max_minutes:
        stopped_early = True
        print(f"stopping at step {step:,} of {cfg.steps:,}: --max-minutes {args.max_minutes} reached "
              "(the same command with --resume continues)")
        break
      k = min(program, cfg.steps - step)
      state, losses = train_steps(state, train_data, np.int32(k), encoder=module, cfg=cfg, tx=tx,
                                  grid_cells=grid_cells, num_steps=program)
      losses = np.asarray(jax.device_get(losses))[:k]
      if not np.all(np.isfinite(losses)):
        print(f"error: non-finite encoder loss at step {step + int(np.argmax(~np.isfinite(losses))) + 1}; "
              f"the last checkpoint in {out / 'checkpoints'} is kept", file=sys.stderr)
        return 3
      step += k
      row = {"step": step, "train_loss": float(losses.mean()), "val_loss": val_loss(state.params),
             "seconds": seconds_before + time.perf_counter() - t0}
      with metrics_path.open("a") as f:
        f.write(json.dumps(row) + "\n")
      if (step // cfg.steps_per_call) % 10 == 0 or step >= cfg.steps or (
          args.max_minutes and time.perf_counter() - t0 > 60 * args.max_minutes):
        print(f"  step {step:,}: train MSE {row['train_loss']:.4f}, held-out MSE {row['val_loss']:.4f}", flush=True)
        checkpoint.save(mngr, step, state)
  except KeyboardInterrupt:
    print(f"\ninterrupted; continue with the same command and --resume (last checkpoint: "
          f"{mngr.latest_step()})", file=sys.stderr)
    return 130
  if mngr.latest_step() != step:
    checkpoint.save(mngr, step, state)
  table = code_table(env.unwrapped.scene, env.unwrapped.sensors.cells, 0.05)
  _, pred = predict_windows(module, state.params, dev(val["inputs"]), dev(val["targets"]), dev(val["starts"]),
                            grid_cells=grid_cells)
  pos_err, hd_err = decoding_errors(np.asarray(pred), val["poses"], table, grid_cells)
  final = {"val_loss": val_loss(state.params), "val_median_position_error_m": float(np.median(pos_err)),
           "val_median_heading_error_deg": float(np.degrees(np.median(hd_err)))}
  save_encoder(out, state.params, module.cfg, input_size, args.scene, trained_by="supervised", steps=step,
               planned_steps=cfg.steps, stopped_early=stopped_early, dataset=str(args.dataset), dataset_meta=meta,
               batch=cfg.batch, seconds=seconds_before + time.perf_counter() - t0, **final)
  print(f"held-out MSE {final['val_loss']:.4f}, median position error {final['val_median_position_error_m']:.3f} m, "
        f"median heading error {final['val_median_heading_error_deg']:.1f} deg")
  print(f"wrote {out}/encoder.json, params.npz, metrics.jsonl, checkpoints/")
  return 0


# -- evaluate (drop-in) -------------------------------------------------------------------

def cmd_evaluate(args) -> int:
  from eden_jax import evaluation as evaluate
  from eden_jax.encoder.online import EncoderReader, encoder_sizes
  from eden_jax.encoder.store import load_encoder

  cfg, trainer, step, state = _load_policy_run(Path(args.run), encoder_sensors=True)
  if cfg.modality != "grid":
    raise UsageError(f"run {args.run} reads the {cfg.modality!r} modality; the encoder replaces the grid code")
  module, params, record = load_encoder(args.encoder, *encoder_sizes(trainer.env))
  if Path(record.get("scene", "")).stem != Path(cfg.scene).stem:
    raise UsageError(f"encoder {args.encoder} was trained in {record.get('scene')!r}, the policy in {cfg.scene!r}")
  reader = EncoderReader(trainer.env, module)
  key = jax.random.PRNGKey(args.seed)
  out = Path(args.out or args.encoder)
  summaries, raws = evaluate.evaluate_seeds(trainer, state, key, args.episodes, reader=reader,
                                            encoder_params=params)
  gt, _ = evaluate.evaluate_seeds(trainer, state, key, args.episodes)  # the same starts, ground-truth code
  rec = evaluate.write_eval(out, cfg, summaries, raws, step, True, name="dropin_eval",
                            encoder=f"encoder {args.encoder}")
  rec["policy_run"] = str(args.run)
  rec["ground_truth_same_starts"] = [{"success_rate": s["success_rate"], "spl": s["spl"]["mean"],
                                      "mean_reward": s["mean_reward"]["mean"]} for s in gt]
  (out / "dropin_eval.json").write_text(json.dumps(rec, indent=1) + "\n")
  print(evaluate.format_summary(rec))
  print("  same starts with the ground-truth code: " +
        ", ".join(f"success {s['success_rate']:.1%}" for s in rec["ground_truth_same_starts"]))
  print(f"wrote {out / 'dropin_eval.json'} and {out / 'dropin_eval_trajectories.png'}")
  return 0


# -- analyze ------------------------------------------------------------------------------

def cmd_analyze(args) -> int:
  from eden_jax.analysis.encoder_report import analyze_encoder
  from eden_jax.encoder.dataset import collect
  from eden_jax.encoder.online import encoder_sizes
  from eden_jax.encoder.store import load_encoder
  from eden_jax.envs import make_env

  enc_dir = Path(args.encoder)
  _, _, record = load_encoder(enc_dir)
  scene = args.scene or record.get("scene")
  env = make_env(scene, extra_sensors=("landmarks", "velocity")).unwrapped
  module, params, record = load_encoder(enc_dir, *encoder_sizes(env))
  n = args.windows or (2000 if _on_gpu() else 128)
  if not 0 < args.darkness_after < args.length:
    raise UsageError(f"--darkness-after {args.darkness_after} must lie inside the window of {args.length} steps")
  from eden_jax.ppo.config import preset
  from eden_jax.ppo.build import env_options

  physics = env_options(preset("fast", scene=scene))["physics"]  # the scene tier's motion (physics in the offices)
  data = collect(scene, n, args.length, jax.random.PRNGKey(args.seed), max_steps=args.length,
                 batch=2048 if _on_gpu() else 256, env_options={"physics": physics})
  out = Path(args.out or enc_dir / "analysis")
  summary = analyze_encoder(module, params, env.scene, env.sensors.cells, data, out, args.darkness_after,
                            label=f"{Path(scene).stem}: {_encoder_label(enc_dir)}")
  for k, v in summary.items():
    print(f"  {k}: {v:.4g}" if isinstance(v, float) else f"  {k}: {v}")
  print(f"wrote {out}/summary.json, heatmaps, gridness, decoding, darkness (.png + .json)")
  return 0


def _encoder_label(enc_dir: Path) -> str:
  """'online encoder of run R' for the encoder a `train --encoder online` run keeps, else 'encoder DIR'."""
  if (enc_dir.parent / "config.json").is_file():
    return f"online encoder of run {enc_dir.parent.name}"
  return f"encoder {enc_dir.parent.name}/{enc_dir.name}" if enc_dir.name == "encoder" else f"encoder {enc_dir.name}"


def parser() -> argparse.ArgumentParser:
  p = argparse.ArgumentParser(prog="python -m eden_jax.encoder", description=__doc__,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
  sub = p.add_subparsers(dest="command", required=True)
  c = sub.add_parser("collect", help="record encoder datasets")
  c.add_argument("--scene", default="complex_room")
  c.add_argument("--out", required=True, help="dataset file (.npz)")
  c.add_argument("--windows", type=int, default=0, help="windows (0: 20,000 on a GPU, 512 on a CPU)")
  c.add_argument("--length", type=int, default=0, help="steps per window (0: max-steps)")
  c.add_argument("--max-steps", type=int, default=0,
                 help="episode length before truncation (0: the scene's: 400 in MiniWorld, 1,000 in the offices)")
  c.add_argument("--policy", default="", help="run directory of a trained policy (half the windows)")
  c.add_argument("--batch", type=int, default=0, help="envs stepped side by side (0: 2,048 on a GPU, 256 on a CPU)")
  c.add_argument("--seed", type=int, default=0)
  t = sub.add_parser("train", help="train an encoder on a dataset")
  t.add_argument("--dataset", required=True)
  t.add_argument("--scene", default="complex_room")
  t.add_argument("--out", required=True, help="encoder folder")
  t.add_argument("--arch", default="miniworld", help="miniworld | gazebo")
  t.add_argument("--steps", type=int, default=0, help="gradient steps (0: 20,000 on a GPU, 300 on a CPU)")
  t.add_argument("--batch", type=int, default=0, help="sub-sequences per step (0: 256 on a GPU, 32 on a CPU)")
  t.add_argument("--min-length", type=int, default=20)
  t.add_argument("--max-length", type=int, default=0, help="0: the window length")
  t.add_argument("--learning-rate", type=float, default=1e-3)
  t.add_argument("--steps-per-call", type=int, default=50)
  t.add_argument("--val-fraction", type=float, default=0.1)
  t.add_argument("--darkness", type=float, default=0.0,
                 help="fraction of sub-sequences trained with landmarks zeroed from a random step on")
  t.add_argument("--seed", type=int, default=0)
  t.add_argument("--resume", action="store_true", help="continue the training in --out")
  t.add_argument("--max-minutes", type=float, default=0.0,
                 help="stop (and write the encoder) after this much training time; --resume continues")
  e = sub.add_parser("evaluate", help="a ground-truth policy fed the encoder's prediction")
  e.add_argument("--run", required=True, help="run directory of a policy trained on the ground-truth grid code")
  e.add_argument("--encoder", required=True, help="encoder folder")
  e.add_argument("--episodes", type=int, default=1000)
  e.add_argument("--seed", type=int, default=12345)
  e.add_argument("--out", default="", help="folder for dropin_eval.json (default: the encoder folder)")
  a = sub.add_parser("analyze", help="heatmaps, gridness, decoding, darkness")
  a.add_argument("--encoder", required=True)
  a.add_argument("--scene", default="", help="default: the encoder's")
  a.add_argument("--windows", type=int, default=0, help="random-agent episodes (0: 2,000 on a GPU, 128 on a CPU)")
  a.add_argument("--length", type=int, default=400)
  a.add_argument("--darkness-after", type=int, default=100)
  a.add_argument("--seed", type=int, default=777)
  a.add_argument("--out", default="", help="default: ENCODER/analysis")
  return p


def main(argv: list[str] | None = None) -> int:
  from eden_jax.ppo.config import ConfigError
  from eden_jax.scenes import SceneError

  args = parser().parse_args(argv)
  cmd = {"collect": cmd_collect, "train": cmd_train, "evaluate": cmd_evaluate, "analyze": cmd_analyze}
  try:
    # 0 means "the default" for these, except where no default exists (collect's --length 0 is max-steps)
    must_be_positive = ("episodes",) if args.command == "collect" else ("episodes", "length")
    for name in ("windows", "episodes", "length", "steps", "batch"):
      if getattr(args, name, 0) < 0 or (name in must_be_positive and getattr(args, name, 1) == 0):
        raise UsageError(f"--{name} must be positive, got {getattr(args, name)}")
    return cmd[args.command](args)
  except (UsageError, DatasetError, EncoderCheckpointError, ConfigError, SceneError) as e:
    print(f"error: {e}", file=sys.stderr)
    return 2


if __name__ == "__main__":
  sys.exit(main())
