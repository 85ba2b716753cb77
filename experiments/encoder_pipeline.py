"""The grid-cell encoder results: the paper's sequential pipeline and the online mode, in one scene.

    python experiments/encoder_pipeline.py [--scene complex_room] [--smoke] [--work DIR]
    python experiments/encoder_pipeline.py --scene office_open --gt-run RUN_DIR --skip online   # the Gazebo tier

1. a policy trained on the ground-truth grid code (fast preset);
2. ``python -m eden_jax.encoder collect`` (half from that policy, half from a random agent),
   ``train`` (MSE on sub-sequences of varying length, the paper's h0), ``evaluate``
   (the policy fed the prediction, 1,000 episodes) and ``analyze`` (heatmaps,
   gridness, decoding, darkness);
3. ``python -m eden_jax.train --encoder online`` (seeds side by side in one
   program), evaluated reading its own prediction over 1,000 episodes, and analyzed.

Writes experiments/results/encoder_<scene>[<tag>]_<device>.json (every headline number,
parameter counts) and the figures beside it. ``--smoke`` runs every step at a
CPU size (about 60 s on a 2-core CPU, most of it compiling each stage's programs, which it asks XLA to do quickly:
`smoke_flags`; on a CPU the online stage, 2 seeds with their encoder, runs in a process of its own beside the other
stages; nothing written to results/). Every run ends by printing each stage's seconds.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from smoke_flags import compile_fast_if_smoke, fast_compile_env  # noqa: E402

compile_fast_if_smoke(__name__)  # before JAX starts

import jax  # noqa: E402
from common import device_tag, this_machine, train_run  # noqa: E402

import eden_jax  # noqa: E402
from eden_jax import config_cli, encoder_cli  # noqa: E402
from eden_jax.api import ConfigError, NonFiniteLoss, TrainingStopped  # noqa: E402
from eden_jax.ppo.config import load_run_config  # noqa: E402
from eden_jax.encoder.dataset import DatasetError  # noqa: E402
from eden_jax.encoder.store import EncoderCheckpointError  # noqa: E402
from eden_jax.ppo.build import build_trainer  # noqa: E402
from eden_jax.ppo.config import TrainConfig  # noqa: E402
from eden_jax.runs import training_devices  # noqa: E402
from eden_jax.ppo.config import scene_tier  # noqa: E402

RESULTS = Path(__file__).parent / "results"


def _check(rc: int, what: str) -> None:
  if rc != 0:
    raise SystemExit(f"{what} failed with exit code {rc}")


def main(argv=None) -> int:
  p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
  p.add_argument("--scene", default="complex_room")
  p.add_argument("--smoke", action="store_true")
  p.add_argument("--work", type=Path, default=Path("runs/encoder_pipeline"))
  p.add_argument("--gt-steps", type=int, default=60_000_000, help="env steps of the ground-truth policy")
  p.add_argument("--online-steps", type=int, default=120_000_000, help="env steps per seed of the online run")
  p.add_argument("--online-seeds", type=int, default=3)
  p.add_argument("--gt-run", type=Path, default=None,
                 help="an already trained ground-truth policy to use (its run directory); skips the gt stage")
  p.add_argument("--gt-args", default="", help="extra options for the gt stage's training, e.g. '--preset budget'")
  p.add_argument("--arch", default="", help="encoder architecture: miniworld | gazebo (default: the scene tier's, "
                 "gazebo in the offices, miniworld elsewhere)")
  p.add_argument("--collect-args", default="", help="extra options for `encoder collect`, e.g. '--length 400'")
  p.add_argument("--train-args", default="",
                 help="extra options for `encoder train`, e.g. '--steps 4000 --batch 64' (the CPU's defaults are small)")
  p.add_argument("--encoder-minutes", type=float, default=4.0, help="training-time cap of the supervised encoder")
  p.add_argument("--skip", nargs="*", default=[], choices=("gt", "collect", "train", "dropin", "online"),
                 help="stages not run (their outputs in --work, if any, are reused)")
  p.add_argument("--results", type=Path, default=RESULTS, help="where the JSON and figures go")
  p.add_argument("--tag", default="", help="suffix after the scene in the result names, e.g. _100M for a drop-in "
                 "under a 100 M-step policy (a record of another policy is not overwritten)")
  p.add_argument("--online-args", nargs=argparse.REMAINDER, default=[],
                 help="extra options for the online training run (put last)")
  args = p.parse_args(argv)
  work = args.work / ("smoke" if args.smoke else args.scene)
  work.mkdir(parents=True, exist_ok=True)
  scene = args.scene
  arch = args.arch or ("gazebo" if scene_tier(scene) == "gazebo" else "miniworld")
  if args.gt_run is not None:
    if args.gt_args:
      raise SystemExit("--gt-args are options of the gt stage's training, and --gt-run skips that stage: give one")
    if not (args.gt_run / "config.json").is_file():
      raise SystemExit(f"--gt-run {args.gt_run}: no config.json there (not a run directory)")
    gt_cfg = load_run_config(args.gt_run).flat()
    if (gt_cfg.get("scene"), gt_cfg.get("modality")) != (scene, "grid"):
      raise SystemExit(f"--gt-run {args.gt_run} is a {gt_cfg.get('scene')}/{gt_cfg.get('modality')} run; "
                       f"the pipeline needs a grid run of {scene}")
    args.skip.append("gt")
  if args.smoke:
    small = dict(num_envs=16, rollout_length=16, minibatch_size=128, eval_episodes=50)
    gt_opts = dict(total_steps=8192, **small)
    collect_opts = dict(windows=64, length=100, max_steps=100)
    train_opts = dict(steps=40, batch=8, steps_per_call=20)
    eval_opts = dict(episodes=50)
    analyze_opts = dict(windows=16, length=100, darkness_after=50)
    online_opts = dict(total_steps=8192, num_seeds=2, **small)
  else:
    gt_opts = dict(total_steps=args.gt_steps)
    collect_opts = {}
    train_opts = dict(max_minutes=args.encoder_minutes)
    eval_opts = {}
    analyze_opts = {}
    online_opts = dict(total_steps=args.online_steps, num_seeds=args.online_seeds)
  # The pass-through options, as the encoder CLI's flags: keyword arguments of the pipeline's functions.
  collect_opts.update(encoder_cli.kwargs_of("collect", args.collect_args.split()))
  train_opts.update(encoder_cli.kwargs_of("train", args.train_args.split()))
  timing = {}

  def stage(name, fn):
    t0 = time.perf_counter()
    if name in args.skip:
      print(f"== {name}: reusing {work}", flush=True)
      return
    print(f"== {name}", flush=True)
    fn()
    timing[name] = time.perf_counter() - t0

  gt, data, enc, online = args.gt_run or work / "gt", work / "data.npz", work / "encoder", work / "online"
  online_train = dict(scene=scene, modality="grid", encoder="online", encoder_arch=arch, **online_opts,
                      **config_cli.parse_fields(TrainConfig, args.online_args, "--online-args"))
  eden_jax.preset(run_dir=str(online), **online_train)  # a bad option stops here, before any stage runs (ConfigError)
  beside = None
  if args.smoke and "online" not in args.skip and jax.default_backend() == "cpu":
    # The smoke's online stage does not read the chain's outputs, and on a CPU both are mostly compiling (one
    # core each): it runs in a process of its own beside gt -> dropin (83 -> 68 s on a 2-core CPU, both cores then
    # busy), its training and analysis in one (a second process would import and start JAX again, ~5 s of a
    # core). On a GPU, and in full runs, the stages go one after the other: two processes would each take most of
    # the card's memory.
    beside = _Beside(online.parent / "online.log",
                     [[sys.executable, "-c", _ONLINE_STAGE, json.dumps({**online_train, "run_dir": str(online)}),
                       json.dumps(analyze_opts)]],
                     env=fast_compile_env(os.environ))  # -O0 there too, though JAX may have started here already

  def chain():
    stage("gt", lambda: _check(train_run(gt, False, args.gt_args.split(), scene=scene, modality="grid", **gt_opts),
                               "ground-truth policy"))
    stage("collect", lambda: eden_jax.collect_dataset(scene, data, policy=gt, **collect_opts))
    stage("train", lambda: eden_jax.train_encoder(data, enc, scene=scene, arch=arch, **train_opts))
    stage("dropin", lambda: (eden_jax.evaluate_dropin(gt, enc, **eval_opts),
                             eden_jax.analyze_encoder(enc, **analyze_opts)))

  try:
    chain()
  except (ConfigError, DatasetError, EncoderCheckpointError, NonFiniteLoss, TrainingStopped) as e:
    if beside is not None:
      beside.stop()
    raise SystemExit(f"error: {e}") from None
  except BaseException:  # a failed stage or ^C: the online processes beside it end too
    if beside is not None:
      beside.stop()
    raise
  if beside is not None:
    print(f"== online (beside the stages above; its output: {beside.log})", flush=True)
    _check(beside.wait(), "online training or analysis")
    timing["online"] = beside.seconds
  else:
    stage("online", lambda: (_check(train_run(online, False, **online_train), "online training"),
                             eden_jax.analyze_encoder(online / "encoder", **analyze_opts)))

  record = collate(scene, gt, enc, online, timing, args.smoke)
  device = _record_device(timing, _json(enc / "dropin_eval.json"))
  record["device"] = device["device"]
  print(json.dumps({k: record.get(k) for k in ("parameters_policy", "parameters_encoder", "dropin", "online")}, indent=1))
  print("stage seconds: " + ", ".join(f"{k} {v:.0f}" for k, v in timing.items()), flush=True)
  if args.smoke:
    print(f"smoke run: results left in {work}")
    return 0
  tag = f"encoder_{Path(scene).stem}{args.tag}_{device_tag(device)}"
  results = args.results
  results.mkdir(parents=True, exist_ok=True)
  path = results / f"{tag}.json"
  if path.exists():  # a partial run (--skip) keeps what an earlier one measured
    old = json.loads(path.read_text())
    record = {**old, **{k: v for k, v in record.items() if v is not None},
              "stage_seconds": {**old.get("stage_seconds", {}), **timing}}
  (results / f"{tag}.json").write_text(json.dumps(record, indent=1) + "\n")
  for src, name in ((enc / "analysis", "dropin"), (online / "encoder" / "analysis", "online")):
    for fig in ("heatmaps", "gridness", "decoding", "darkness"):
      if (src / f"{fig}.png").is_file():
        shutil.copy(src / f"{fig}.png", results / f"{tag}_{name}_{fig}.png")
  for src, name in ((enc / "dropin_eval_trajectories.png", "dropin_trajectories"),
                    (online / "eval_trajectories.png", "online_trajectories")):
    if src.is_file():
      shutil.copy(src, results / f"{tag}_{name}.png")
  print(f"wrote {path} and figures")
  return 0


# The online stage as one command: train, then analyze its encoder (argv: the config's fields and the analysis's
# keyword arguments, as JSON).
_ONLINE_STAGE = ("import json, sys\n"
                 "import eden_jax\n"
                 "from eden_jax import train\n"
                 "fields, analyze = map(json.loads, sys.argv[1:])\n"
                 "fields = {k: tuple(v) if isinstance(v, list) else v for k, v in fields.items()}\n"
                 "rc = train.train(eden_jax.preset(**fields), False)\n"
                 "rc or eden_jax.analyze_encoder(fields['run_dir'] + '/encoder', **analyze)\n"
                 "sys.exit(rc)\n")


class _Beside:
  """Commands run one after the other in a thread, beside the caller, their output into one log file (`env`: their
  environment; None: this process's)."""

  def __init__(self, log: Path, commands: list[list[str]], env: dict | None = None):
    import threading

    self.log, self.rc, self.seconds, self._proc, self._stopped, self._env = log, None, None, None, False, env
    self._lock = threading.Lock()
    self._thread = threading.Thread(target=self._run, args=(commands,), daemon=True)
    self._thread.start()

  def _run(self, commands):
    import subprocess

    t0 = time.perf_counter()
    with self.log.open("w") as f:
      for cmd in commands:
        with self._lock:
          if self._stopped:
            break
          self._proc = subprocess.Popen(cmd, stdout=f, stderr=subprocess.STDOUT, env=self._env)
        self.rc = self._proc.wait()
        if self.rc != 0:
          break
    self.seconds = time.perf_counter() - t0

  def stop(self) -> None:
    """Ends the command running now and starts no other (the caller failed; its exit should not leave them)."""
    with self._lock:
      self._stopped = True
      proc = self._proc
    if proc is not None and proc.poll() is None:
      proc.terminate()
      proc.wait()

  def wait(self) -> int:
    """Waits for the commands and prints their log; the first non-zero exit status, or 0."""
    self._thread.join()
    print(self.log.read_text() if self.log.is_file() else f"(no {self.log})", end="", flush=True)
    return self.rc


def _record_device(timing: dict, dropin: dict | None) -> dict:
  """The machine a record is named for (a `device_tag` row): this one, where a stage ran here; where none did (every
  stage --skip'ped: a record assembled here from stages run elsewhere, e.g. a GPU call cut by its time limit after
  the drop-in evaluation), the card that evaluated the drop-in, as its dropin_eval.json names it."""
  here = this_machine()
  if timing or dropin is None or dropin.get("device") in (None, here["device"]):
    return here
  if dropin["device"] == "cpu":  # a CPU elsewhere: its core count, part of the name, is not recorded
    raise SystemExit("the drop-in was evaluated on another machine's CPU: assemble its record there")
  return {"platform": "gpu", "device": dropin["device"]}


def _json(path: Path):
  return json.loads(path.read_text()) if path.is_file() else None


def _eval_part(ev: dict | None) -> dict | None:
  if ev is None:
    return None
  per = ev["per_seed"]
  return {"success_rate": [s["success_rate"] for s in per], "success_rate_ci95": [s["success_rate_ci95"] for s in per],
          "spl": [s["spl"]["mean"] for s in per], "mean_reward": [s["mean_reward"]["mean"] for s in per],
          "mean_steps": [s["mean_steps"]["mean"] for s in per], "code_mse": [s.get("code_mse") for s in per],
          "episodes": per[0]["episodes"], "env_steps_per_seed": ev["env_steps_per_seed"]}


def collate(scene: str, gt: Path, enc: Path, online: Path, timing: dict, smoke: bool) -> dict:
  """Every headline number of the stages that have run (None for those that have not)."""
  from eden_jax.encoder.store import load_encoder
  from eden_jax.networks.grid_encoder import count_params
  from eden_jax.ppo.config import load_run_config

  record = {"scene": scene, "smoke": smoke, "stage_seconds": timing}
  if (gt / "config.json").is_file():
    cfg = load_run_config(gt)
    # Counted from the parameters' shapes: a finished figure pair comes back without its checkpoints.
    shapes = jax.eval_shape(build_trainer(cfg).init, jax.random.PRNGKey(cfg.ppo.seed))
    record["parameters_policy"] = count_params(shapes.params)
    record["ground_truth_policy"] = _eval_part(_json(gt / "eval.json"))
    # A policy trained elsewhere (--gt-run, e.g. on a GPU) names its cards: every segment of its devices.jsonl.
    record["policy_trained_on"] = sorted({d["device"] for d in training_devices(gt)}) or None
  if (enc / "encoder.json").is_file():
    _, params, rec = load_encoder(enc)
    record["parameters_encoder"] = count_params(params)
    record["supervised_encoder"] = {k: rec.get(k) for k in (
        "steps", "planned_steps", "stopped_early", "batch", "seconds", "val_loss", "val_median_position_error_m",
        "val_median_heading_error_deg", "dataset_meta")}
  dropin = _json(enc / "dropin_eval.json")
  record["dropin"] = _eval_part(dropin)
  if dropin is not None:
    record["dropin"]["ground_truth_same_starts"] = dropin["ground_truth_same_starts"]
  record["dropin_analysis"] = _json(enc / "analysis" / "summary.json")
  record["online"] = _eval_part(_json(online / "eval.json"))
  if record["online"] is not None:
    record["online"]["config"] = load_run_config(online).flat()  # flat names, as the flags
    curve = [json.loads(l) for l in (online / "metrics.jsonl").read_text().splitlines() if l]
    record["online"]["curve"] = [{k: r.get(k) for k in ("step", "train/success_rate", "encoder/rollout_mse",
                                                          "encoder/mix", "perf/sps")} for r in curve if "iteration" in r]
  record["online_analysis"] = _json(online / "encoder" / "analysis" / "summary.json")
  return record


if __name__ == "__main__":
  sys.exit(main())
