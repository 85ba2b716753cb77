"""Zero-shot navigation: train on procedural floorplans and test on held-out ones; train on goals of the paper's
complex_room and test on held-out goals.

``python experiments/zero_shot.py`` trains each of ``--modalities`` (grid: the agent's and the goal's grid codes;
position: both positions; detector: the goal only when in sight, the paper's ideal detector; image: the camera,
the goal a blue cube in sight, the paper's CNN) on each of
``--floorplans`` with ``--num-seeds`` seeds in one program (fast preset):

* drawn: ``--scene procedural``, a new layout every episode; the test on the held-out stream of layouts (odd
  layout ids, never drawn in training: `eden_jax.scenes.procedural.draw_layout_id`), one layout per episode;
* a scene name (complex_room): that fixed floorplan with the start and the goal drawn per episode, training goals
  on the even cells of a 1 m checkerboard and the test's goals on the odd ones (``--layout-scene``).

Every seed is tested on ``--episodes`` episodes. It writes into ``--out``:

* ``zero_shot_<device>.json``: per floorplan and modality each seed's success (Wilson 95 % interval over its
  episodes), SPL and success by shortest-path band, the mean over seeds with a Student-t 95 % interval across
  seeds, the layout options, env steps and wall-clock seconds;
* ``zero_shot_<floorplan>_<modality>_<device>_trajectories.png``: sample test episodes, each drawn on its layout.

Runs live in ``--work`` and resume (``--resume``); other flags go to the training runs (e.g. ``--lidar``,
``--policy recurrent``: the runs' directories and the record's rows name them). A record already in ``--out`` keeps
its rows of the floorplans, modalities and variants not run this time. ``--smoke`` trains a few
iterations of one seed per run on the CPU, to check the script end to end.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from smoke_flags import compile_fast_if_smoke  # noqa: E402

compile_fast_if_smoke(__name__)  # before JAX starts

from common import device_tag, prepare_run, train_run  # noqa: E402
from fig_modalities import mean_ci  # noqa: E402

MODALITIES = ("grid", "position", "detector", "image")  # the layouts: LayoutOptions' defaults (8-14 m, 2-6 rooms, 1-1.6 m doors)


def row(floorplan: str, modality: str, run_dir: Path, seconds: float) -> dict:
  """The record's row of one floorplan and modality, from its run's eval.json."""
  ev = json.loads((run_dir / "eval.json").read_text())
  per = ev["per_seed"]
  cfg = json.loads((run_dir / "config.json").read_text())
  return {
      "floorplans": floorplan,
      "layout": cfg["layout"],
      "modality": modality,
      "lidar": cfg["env"]["lidar"],
      "policy": cfg["network"]["policy"],
      "progress_reward": cfg["env"].get("progress_reward", 0.0),
      "layouts": ev["layouts"],
      "env_steps_per_seed": ev["env_steps_per_seed"],
      "num_envs": cfg["ppo"]["num_envs"],
      "train_seconds": round(seconds, 1),
      "seeds": ev["seeds"],
      "success_over_seeds": mean_ci([s["success_rate"] for s in per], (0.0, 1.0)),
      "spl_over_seeds": mean_ci([s["spl"]["mean"] for s in per], (0.0, 1.0)),
      "per_seed": [{"success_rate": s["success_rate"], "success_rate_ci95": s["success_rate_ci95"],
                    "episodes": s["episodes"], "distinct_layouts": s["layouts"]["distinct"],
                    "spl": s["spl"]["mean"], "normalized_steps": s["normalized_steps"]["mean"],
                    "success_by_shortest_path": s["success_by_shortest_path"]} for s in per],
  }


def main(argv: list[str] | None = None) -> int:
  p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
  p.add_argument("--modalities", nargs="+", choices=MODALITIES, default=list(MODALITIES))
  p.add_argument("--floorplans", nargs="+", default=["drawn", "complex_room"],
                 help="drawn (procedural layouts) and/or fixed scenes whose goals are held out")
  p.add_argument("--steps", type=float, default=50e6, help="env steps per seed")
  p.add_argument("--num-seeds", type=int, default=5)
  p.add_argument("--episodes", type=int, default=1000, help="held-out test episodes per seed (one layout each)")
  p.add_argument("--out", type=Path, default=Path("experiments/results"))
  p.add_argument("--work", type=Path, default=Path("runs/zero_shot"))
  p.add_argument("--resume", action="store_true", help="continue the runs in --work")
  p.add_argument("--smoke", action="store_true", help="a few CPU iterations of one seed per modality")
  args, train_args = p.parse_known_args(argv)
  sizes = {}
  if args.smoke:
    args.steps, args.num_seeds, args.episodes = 2048, 1, 16
    sizes = dict(num_envs=16, rollout_length=16, minibatch_size=128, max_steps=40, layout_resolution=0.25)
  if args.num_seeds < 1 or args.steps <= 0 or args.episodes < 1:
    p.error("--num-seeds, --steps and --episodes must be positive")
  args.out.mkdir(parents=True, exist_ok=True)
  tag = device_tag()
  rows = []
  variant = "".join("-" + a.lstrip("-") for a in train_args)  # the pass-through flags name the runs' variant
  for plan in args.floorplans:
    for m in args.modalities:
      run_dir = args.work / f"{plan}-{m}{variant}"
      resume = prepare_run(run_dir, args.resume)
      scene = {} if plan == "drawn" else {"layout_scene": plan}
      t0 = time.perf_counter()
      rc = train_run(run_dir, resume, train_args, scene="procedural", modality=m, num_seeds=args.num_seeds,
                     total_steps=int(args.steps), eval_episodes=args.episodes, **scene, **sizes)
      if rc:
        return rc
      r = row(plan, m, run_dir, time.perf_counter() - t0)
      r["variant"] = variant.lstrip("-")  # the pass-through flags, as in the run directory's name
      r["trajectories_png"] = f"zero_shot_{plan}_{m}{variant.replace('-', '_')}_{tag}_trajectories.png"
      rows.append(r)
      shutil.copy(run_dir / "eval_trajectories.png", args.out / r["trajectories_png"])
  cfg = json.loads((args.work / f"{args.floorplans[0]}-{args.modalities[0]}{variant}" / "config.json").read_text())
  from eden_jax.machine import cpu_model

  record = {"experiment": "zero-shot navigation: held-out procedural layouts, held-out goals", "device": tag,
            "cpu_model": cpu_model() if tag.startswith("cpu") else None,
            "smoke": args.smoke, "max_steps": cfg["env"]["max_steps"] or 400, "preset": cfg["preset"],
            "num_envs": cfg["ppo"]["num_envs"], "rows": rows}
  out = args.out / f"zero_shot_{tag}.json"
  if out.exists():  # the rows of other floorplans and modalities stay (runs split over several calls)
    old = json.loads(out.read_text())
    if old.get("smoke") == args.smoke:
      key = lambda r: (r["floorplans"], r["modality"], r.get("variant", ""))
      done = {key(r) for r in rows}
      record["rows"] = [r for r in old["rows"] if key(r) not in done] + rows
  out.write_text(json.dumps(record, indent=1) + "\n")
  for r in rows:
    s, spl = r["success_over_seeds"], r["spl_over_seeds"]
    print(f"{r['floorplans']} / {r['modality']}{' + LiDAR' if r['lidar'] else ''} ({r['policy']}): held-out success {s['mean']:.1%} "
          f"[{s['ci95'][0]:.1%}, {s['ci95'][1]:.1%}] over "
          f"{s['n']} seed(s), SPL {spl['mean']:.3f}, {r['env_steps_per_seed']:,} env steps per seed")
  print(f"wrote {out}")
  return 0


if __name__ == "__main__":
  sys.exit(main())
