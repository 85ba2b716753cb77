"""PPO on the ground-truth grid code and on the baselines (position, detector, image), in both MiniWorld rooms.

``python experiments/ppo_ground_truth.py`` trains every (scene, modality) with
``--num-seeds`` seeds in one program each (fast preset), evaluates each seed
over 1,000 episodes, and writes into ``--out``:

* ``ppo_<scene>_<modality>_<device>.json``: eval.json of all seeds plus the
  env steps, wall-clock seconds and config of the run;
* ``ppo_<scene>_<modality>_<device>_curve.png``: training success rate and
  episode return against env steps, one line per seed;
* ``ppo_<scene>_<modality>_<device>_trajectories.png``: evaluation episodes;
* with ``--also-stochastic``, ``ppo_<scene>_<modality>_<device>_stochastic.json``
  and ``..._stochastic_trajectories.png``: the same checkpoint and test starts with
  sampled actions (a deterministic test can fall far below the training success
  when the mean action stalls: office_open image at 1 M, 57.8 % against 98.8 %).

``--smoke`` runs a few iterations on the CPU to check the script end to end: one pair (open_room, grid, one seed)
unless ``--scenes``, ``--modalities`` or ``--num-seeds`` say otherwise; ~30 s on a 2-core CPU.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from smoke_flags import compile_fast_if_smoke  # noqa: E402

compile_fast_if_smoke(__name__)  # before JAX starts

from common import device_tag, prepare_run, train_run, training_failure  # noqa: E402

import eden_jax  # noqa: E402
from eden_jax.ppo.config import load_run_config  # noqa: E402
from eden_jax.runs import training_devices  # noqa: E402


def _floats(xs):
  return [float("nan") if x is None else x for x in xs]


def learning_curve(metrics_path: Path, out: Path, title: str) -> None:
  rows = [json.loads(l) for l in metrics_path.read_text().splitlines() if l]
  rows = [r for r in rows if "train/success_rate" in r]
  steps = [r["step"] for r in rows]
  fig, axes = plt.subplots(1, 2, figsize=(9, 3.2), dpi=120)
  for ax, key, label in ((axes[0], "train/success_rate", "training success rate"),
                         (axes[1], "train/episode_return", "training episode return")):
    if rows and "per_seed" in rows[0]:
      per = list(zip(*[r["per_seed"][key] for r in rows]))
      for i, ys in enumerate(per):
        ax.plot(steps, _floats(ys), lw=1, label=f"seed {i}")
    else:
      ax.plot(steps, _floats([r[key] for r in rows]), lw=1, label="seed 0")
    ax.set_xlabel("env steps per seed")
    ax.set_ylabel(label)
    ax.grid(alpha=0.3)
  axes[0].legend(fontsize=7)
  fig.suptitle(title, fontsize=9)
  fig.tight_layout()
  fig.savefig(out)
  plt.close(fig)


def _median(xs):
  return sorted(xs)[len(xs) // 2] if xs else None


def train_speed(run_dir: Path) -> tuple[float | None, list[dict]]:
  """The median env steps/s over the run's log points, and per training segment (`eden_jax.train`'s
  devices.jsonl: a resumed run's segments may have run on other cards, or side by side with other runs)."""
  rows = [json.loads(l) for l in (run_dir / "metrics.jsonl").read_text().splitlines() if l.strip()]
  rows = [r for r in rows if r.get("perf/sps")]
  segments = training_devices(run_dir)
  ends = [s["from_step"] for s in segments[1:]] + [float("inf")]
  out = [{**seg, "median_train_sps": _median([r["perf/sps"] for r in rows if seg["from_step"] < r["step"] <= end])}
         for seg, end in zip(segments, ends)]
  return _median([r["perf/sps"] for r in rows]), out


def main(argv=None) -> int:
  p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
  p.add_argument("--scenes", nargs="+", default=None, help="default: open_room complex_room (--smoke: open_room)")
  p.add_argument("--modalities", nargs="+", default=None, help="default: grid position (--smoke: grid)")
  p.add_argument("--num-seeds", type=int, default=None, help="default: 3 (--smoke: 1)")
  p.add_argument("--steps", nargs="+", default=["open_room=30e6", "complex_room=300e6"],
                 help="env steps per seed, as scene=N")
  p.add_argument("--out", type=Path, default=Path("experiments/results"))
  p.add_argument("--work", type=Path, default=Path("runs/experiments"))
  p.add_argument("--smoke", action="store_true", help="tiny CPU-sized runs")
  p.add_argument("--tag", default="", help="appended to the results' file names (e.g. _1M for a 1 M-step budget)")
  p.add_argument("--resume", action="store_true",
                 help="continue a run already in --work (one cut by a time limit) instead of starting it again")
  p.add_argument("--side-by-side", type=int, default=1,
                 help="training processes sharing the device with this one, itself included (recorded: the wall "
                 "time and env steps/s of such a run are a share of the card's)")
  p.add_argument("--also-stochastic", action="store_true",
                 help="evaluate each run a second time with sampled actions (same starts), into ..._stochastic.json")
  p.add_argument("--train-args", nargs=argparse.REMAINDER, default=[],
                 help="extra options for every training run, e.g. --cnn-dtype bfloat16 (put last)")
  args = p.parse_args(argv)
  # A smoke run checks the script end to end with one pair: each pair compiles programs of its own (~25 s on a
  # 2-core CPU), so the four of a full run would take ~2 minutes.
  if args.scenes is None:
    args.scenes = ["open_room"] if args.smoke else ["open_room", "complex_room"]
  if args.modalities is None:
    args.modalities = ["grid"] if args.smoke else ["grid", "position"]
  if args.num_seeds is None:
    args.num_seeds = 1 if args.smoke else 3
  budget = {k: int(float(v)) for k, v in (s.split("=") for s in args.steps)}
  args.out.mkdir(parents=True, exist_ok=True)
  dev = device_tag()
  for scene in args.scenes:
    for modality in args.modalities:
      run_dir = args.work / f"{scene}-{modality}{args.tag}"
      resume = prepare_run(run_dir, args.resume)
      steps = 20_000 if args.smoke else budget[scene]
      extra = dict(num_envs=16, rollout_length=16, minibatch_size=128, eval_episodes=50,
                   iterations_per_call=5) if args.smoke else {}
      if args.smoke and modality == "image":
        extra["image_size"] = 36  # the smallest the CNN takes: a CPU-sized check
      t0 = time.perf_counter()
      if resume:
        print(f"{scene}/{modality}: resuming {run_dir}", flush=True)
      rc = train_run(run_dir, resume, () if resume else args.train_args, scene=scene, modality=modality,
                     num_seeds=args.num_seeds, total_steps=steps, **extra)
      wall = time.perf_counter() - t0
      if rc != 0:
        print(training_failure(scene, modality, rc), file=sys.stderr)
        return rc
      record = json.loads((run_dir / "eval.json").read_text())
      cfg = load_run_config(run_dir).flat()
      median_sps, segments = train_speed(run_dir)
      record.update({"resumed": resume, "wall_s_incl_compile_and_eval": wall,  # a resumed run: this part only
                     "env_steps_total": record["env_steps_per_seed"] * args.num_seeds,
                     "median_train_sps_all_seeds": median_sps, "train_segments": segments or None,
                     "processes_side_by_side": args.side_by_side,  # of this invocation's segment
                     "config": cfg})
      # A run trained on one card and evaluated on another (a GPU run whose evaluation was cut by the time
      # limit, finished on a CPU) is named for the card it was trained on, and says where it was evaluated.
      cards = sorted({device_tag(d) for d in segments})
      record["trained_on"] = sorted({d["device"] for d in segments}) or None
      stem = f"ppo_{scene}_{modality}{args.tag}_{cards[0]}_eval_{dev}" if len(cards) == 1 and cards[0] != dev \
          else f"ppo_{scene}_{modality}{args.tag}_{dev}"
      (args.out / f"{stem}.json").write_text(json.dumps(record, indent=1) + "\n")
      learning_curve(run_dir / "metrics.jsonl", args.out / f"{stem}_curve.png",
                     f"{scene}, {modality}: {args.num_seeds} seeds, {cards[0] if len(cards) == 1 else dev}")
      shutil.copy(run_dir / "eval_trajectories.png", args.out / f"{stem}_trajectories.png")
      print(f"{stem}: success per seed {[round(s['success_rate'], 4) for s in record['per_seed']]}, "
            f"{record['env_steps_per_seed']:,} steps/seed, {wall:.0f} s", flush=True)
      if args.also_stochastic:
        sampled = eden_jax.evaluate(eden_jax.load_run(run_dir), stochastic=True, name="eval_stochastic")
        drop = ("resumed", "wall_s_incl_compile_and_eval")  # of the training call, not of this evaluation
        record = {**{k: v for k, v in record.items() if k not in drop}, **sampled,
                  "evaluation": f"sampled actions; the checkpoint and test starts of {stem}.json"}
        (args.out / f"{stem}_stochastic.json").write_text(json.dumps(record, indent=1) + "\n")
        shutil.copy(run_dir / "eval_stochastic_trajectories.png", args.out / f"{stem}_stochastic_trajectories.png")
  return 0


if __name__ == "__main__":
  sys.exit(main())
