"""The paper's Fig. 3 at the paper's own setting: ``python experiments/paper_budget.py [--rows ...]``.

Every row is one training program of --seeds seeds (default 5) at ``--preset paper`` (SB3's numbers: 10 envs,
rollout 1024, minibatch 128, 10 epochs; in the offices the paper's recurrent policy, 6 envs, rollout 512, on the
physics tier with LiDAR) for 1 M env steps per seed, then --episodes test episodes per seed (deterministic policy).
The rows: every scene x modality (grid, position, detector, image) at the project's default readings (position:
appendix, offices: 0.05 s a step, the reading the project began with), plus the other readings of the paper's two
ambiguous definitions:

- ``<scene>-position-heading``: the position baseline as its Baselines section defines it ([x, y, sin, cos of
  the heading]);
- ``<office>-<modality>-1s``: the office scenes at one simulated second per step (the movement-scheme appendix),
  physics timestep 0.05 s (20 substeps; ``python -m eden_jax.bench control-period`` measures its stability): the
  paper preset's default since the kinematic rows chose it (the other rows name 0.05 s explicitly);
- ``<office>-grid-kinematic`` and ``<office>-grid-kinematic-1s``: both periods on the kinematic tier (the
  same recurrent PPO and LiDAR, no physics), the question at a CPU's cost;
- ``<office>-{position,detector,image,position-heading}-kinematic-1s``: the other inputs on the kinematic tier at
  1 s a step, the offices' modality comparison at a GPU session's cost (the physics rows are hours each).

Each finished row writes ``--out/paper_budget_rows/<card>/<row>.json`` (test success per seed, the mean over seeds
with a Student-t interval across seeds, normalized steps, SPL, success by shortest-path band pooled over seeds,
env steps to 95 % training success per seed, reward and success curves); rows run in several processes side by
side (``--rows`` picks which) and a later call with ``--resume`` continues rows cut by a time limit. ``--collect``
trains nothing and builds, for each card with rows, ``--out/paper_budget_<card>.json`` and its figures (``paper_budget_bars_<card>.png``,
``paper_budget_curves_<card>.png``: training success against env steps, log x;
``paper_budget_sample_efficiency_<card>.png``: the same beside the full-budget runs of fig_modalities.py) from
the rows there.
``--smoke``: two tiny rows on the CPU (open_room position, both readings; about half a minute).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from smoke_flags import compile_fast_if_smoke  # noqa: E402

compile_fast_if_smoke(__name__)  # before JAX starts

from common import MODALITIES, SCENARIOS, device_tag, paper_finding, prepare_run  # noqa: E402
from fig_modalities import curves, mean_ci  # noqa: E402

PAPER_STEPS = 1_000_000
OFFICES = ("office_open", "office_complex")
ONE_SECOND = {"control_period": 1.0, "physics_timestep": 0.05}
FIVE_HUNDREDTHS = {"control_period": 0.05}  # the rows without -1s: the project's first reading, named explicitly
SUCCESS_THRESHOLD = 0.95
MIN_EPISODES = 20  # ended episodes a log point needs before its training success counts for SUCCESS_THRESHOLD


# The offices' image rows: the paper's recurrent policy is for its vector inputs ("YOLO ... augmented with a
# recurrent policy and LiDAR"); raw pixels go through the CNN policy (SB3's CnnPolicy), at Gazebo's rollout of 512.
OFFICE_IMAGE = {"policy": "mlp", "rollout_length": 512}


def all_rows() -> dict[str, dict]:
  """{row id: TrainConfig overrides} of every row, in the record's order."""
  rows = {}
  for scene in SCENARIOS:
    image = OFFICE_IMAGE if scene in OFFICES else {}
    period = FIVE_HUNDREDTHS if scene in OFFICES else {}
    for modality in MODALITIES:
      rows[f"{scene}-{modality}"] = {"scene": scene, "modality": modality, **period,
                                     **(image if modality == "image" else {})}
    rows[f"{scene}-position-heading"] = {"scene": scene, "modality": "position", "position_encoding": "heading",
                                         **period}
    if scene in OFFICES:
      for modality in MODALITIES:
        rows[f"{scene}-{modality}-1s"] = {"scene": scene, "modality": modality, **ONE_SECOND,
                                          **(image if modality == "image" else {})}
      # The control period's two readings on the kinematic tier: the same question at a CPU's cost.
      rows[f"{scene}-grid-kinematic"] = {"scene": scene, "modality": "grid", "physics": False, **FIVE_HUNDREDTHS}
      rows[f"{scene}-grid-kinematic-1s"] = {"scene": scene, "modality": "grid", "physics": False,
                                            "control_period": 1.0}
      # The other inputs on the kinematic tier at the paper preset's 1 s a step: the offices' comparison at a cost
      # a GPU session affords (a physics row at the paper's 6 envs a seed is hours of sequential MJX steps).
      for modality in ("position", "detector", "image"):
        rows[f"{scene}-{modality}-kinematic-1s"] = {"scene": scene, "modality": modality, "physics": False,
                                                    "control_period": 1.0,
                                                    **(OFFICE_IMAGE if modality == "image" else {})}
      rows[f"{scene}-position-heading-kinematic-1s"] = {"scene": scene, "modality": "position",
                                                        "position_encoding": "heading", "physics": False,
                                                        "control_period": 1.0}
  return rows


def row_config(row: dict, seeds: int, steps: int, episodes: int, run_dir: Path, smoke: bool,
               seed_loop: str | None = None):
  """The row's TrainConfig. `seed_loop` (vmap | map; default: the preset's) changes how the program computes the
  seeds, not what: the same random streams and algorithm, with float rounding that differs between the two
  (tests/test_image_modality.py checks a short run within tolerance); over a long run the difference grows, so
  the two agree as runs of the same seeds on two machines do, not bit for bit."""
  import eden_jax

  extra = dict(num_envs=8, rollout_length=64, minibatch_size=128, epochs=2, iterations_per_call=4) if smoke else {}
  if seed_loop is not None:
    extra["seed_loop"] = seed_loop
  return eden_jax.preset("paper", **row, num_seeds=seeds, total_steps=steps, eval_episodes=episodes,
                         run_dir=str(run_dir), **extra)


def steps_to_threshold(run_dir: Path, seeds: int, threshold: float = SUCCESS_THRESHOLD,
                       min_episodes: int = MIN_EPISODES) -> list[int | None]:
  """Per seed, the env steps of the first log point whose training success reached `threshold` over at least
  `min_episodes` ended episodes (None: never). Early log points hold only the episodes short enough to end
  within the first rollouts, successes by construction, hence the minimum."""
  out: list[int | None] = [None] * seeds
  prev_it = 0
  for line in (run_dir / "metrics.jsonl").read_text().splitlines():
    r = json.loads(line)
    if "iteration" not in r:  # an evaluation's row
      continue
    per = r.get("per_seed", {})
    success = per.get("train/success_rate") if seeds > 1 else [r.get("train/success_rate")]
    episodes = per.get("train/episodes") if seeds > 1 else [r.get("train/episodes")]
    for k in range(seeds):
      n = (episodes[k] or 0.0) * (r["iteration"] - prev_it)  # train/episodes is a mean over the log's iterations
      if out[k] is None and success[k] is not None and success[k] >= threshold and n >= min_episodes:
        out[k] = r["step"]
    prev_it = r["iteration"]
  return out


def median_steps(per_seed: list[int | None]) -> float | None:
  """Median over seeds, a seed that never reached the threshold counted as later than any that did (None when
  half or more never did)."""
  x = sorted(math.inf if v is None else v for v in per_seed)
  n = len(x)
  m = x[n // 2] if n % 2 else 0.5 * (x[n // 2 - 1] + x[n // 2])
  return None if not math.isfinite(m) else float(m)


def pooled_bands(per_seed: list[dict]) -> list[dict]:
  """Success by shortest-path band, the episodes of every seed pooled."""
  out = []
  for i, band in enumerate(per_seed[0]["success_by_shortest_path"]):
    n = sum(s["success_by_shortest_path"][i]["episodes"] for s in per_seed)
    k = sum(round((s["success_by_shortest_path"][i]["success_rate"] or 0.0) * s["success_by_shortest_path"][i]["episodes"])
            for s in per_seed)
    out.append({"shortest_path_m": band["shortest_path_m"], "episodes": n, "success_rate": k / n if n else None})
  return out


def row_record(row_id: str, row: dict, run_dir: Path, wall_s: float | None) -> dict:
  from eden_jax.evaluate import readings
  from eden_jax.ppo.config import load_run_config

  cfg = load_run_config(run_dir)
  ev = json.loads((run_dir / "eval.json").read_text())
  per = ev["per_seed"]
  c = curves(run_dir, cfg.ppo.num_seeds)
  to95 = steps_to_threshold(run_dir, cfg.ppo.num_seeds)
  devices = [json.loads(l) for l in (run_dir / "devices.jsonl").read_text().splitlines() if l.strip()]
  return {
      "row": row_id, "scene": cfg.env.scene, "modality": cfg.env.modality, **readings(cfg),
      "preset": cfg.preset, "policy": cfg.network.policy, "physics": cfg.env.physics, "lidar": cfg.env.lidar,
      "num_envs": cfg.ppo.num_envs, "rollout_length": cfg.ppo.rollout_length, "minibatch_size": cfg.ppo.minibatch_size,
      "epochs": cfg.ppo.epochs, "gamma": cfg.ppo.gamma, "max_steps": cfg.env.max_steps or None,
      "seed_loop": cfg.run.seed_loop,
      "seeds": cfg.ppo.seeds, "episodes_per_seed": per[0]["episodes"], "env_steps_per_seed": ev["env_steps_per_seed"],
      "cards": sorted({device_tag(d) for d in devices}), "wall_s": wall_s,
      "test": {"success_rate": mean_ci([s["success_rate"] for s in per], (0.0, 1.0)),
               "per_seed_success": [s["success_rate"] for s in per],
               "normalized_steps": mean_ci([s["normalized_steps"]["mean"] for s in per]),
               "spl": mean_ci([s["spl"]["mean"] for s in per], (0.0, 1.0)),
               "mean_reward": mean_ci([s["mean_reward"]["mean"] for s in per]),
               "success_by_shortest_path": pooled_bands(per)},
      "steps_to_95_train_success": {"per_seed": to95, "median": median_steps(to95)},
      "paper": paper_finding(cfg.env.scene, cfg.env.modality),
      "curves": c,
  }


def progress_record(folder: Path, note: str, seeds: int = 5, steps: int = PAPER_STEPS, every: int = 20) -> dict:
  """The record of rows a GPU session's time cut, from the copies of their metrics.jsonl and devices.jsonl in
  `folder`/<row>/ (paper_budget_gpu.sh's progress/): env steps reached against the row's whole budget, the median
  training rate of the last 10 log points, and the training success (mean over seeds) every `every` log points.
  `note`: how they ran ("4 processes sharing the card"), kept in each row's "ran". Every number is read from the
  logs."""
  rows, cards = {}, set()
  for d in sorted(p for p in folder.iterdir() if (p / "metrics.jsonl").is_file()):
    if d.name not in all_rows():
      raise SystemExit(f"--progress: {d.name} is not a row (see --list)")
    cfg = row_config(all_rows()[d.name], seeds, steps, 1, d, False)
    logs = [json.loads(l) for l in (d / "metrics.jsonl").read_text().splitlines() if l.strip()]
    logs = [r for r in logs if "iteration" in r]
    cards |= {device_tag(json.loads(l)) for l in (d / "devices.jsonl").read_text().splitlines() if l.strip()}
    c = curves(d, cfg.ppo.num_seeds)
    success = [_mean_or_none(s) for s in c["success"]]
    idx = sorted(set(range(0, len(success), every)) | {len(success) - 1})
    rows[d.name] = {
        "steps_reached_per_seed": logs[-1]["step"], "of": cfg.ppo.total_iterations * cfg.ppo.batch_size,
        "env_steps_per_s_per_seed": float(np.median([r["perf/sps_per_seed"] for r in logs[-10:]])),
        "train_success_rate_at_last_point": success[-1], "ran": note,
        "train_success_curve": [{"step": c["step"][i], "success_rate": success[i]} for i in idx]}
  if len(cards) != 1:
    raise SystemExit(f"--progress: the rows in {folder} ran on {sorted(cards) or 'no recorded card'}, not one card")
  return {"what": "rows of experiments/paper_budget.py cut by the GPU session's 30 minutes: env steps reached and "
                  "the median training rate of the last 10 log points, from their metrics.jsonl",
          "device": cards.pop(), "rows": rows}


def merge_progress(old: dict, new: dict) -> dict:
  """`new`'s rows over `old`'s, for one card (its tag, as the rows' records name it): a later session's figures
  replace a row's earlier ones, rows it did not run keep theirs. An older record without per-row notes gives its
  rows the note of its "what" (after "; ")."""
  if old["device"] != new["device"]:
    raise SystemExit(f"--progress: the record holds {old['device']}, these rows ran on {new['device']}")
  legacy = old["what"].split("; ", 1)[1] if "; " in old["what"] else "how they ran is not recorded"
  rows = {k: {"ran": legacy, **v} for k, v in old["rows"].items()}
  return {**new, "rows": {**rows, **new["rows"]}}


def _mean_or_none(xs) -> float | None:
  xs = [x for x in xs if x is not None]
  return float(np.mean(xs)) if xs else None


def verdict(r: dict) -> str:
  """Plain words: does this row reproduce the paper's finding for its cell? Where the paper says the method fails
  (complex_room position and detector, office_complex position): reproduces below 20 % mean test success (a
  policy that never finds the way round a wall still reaches the goal from starts in its room), partly below
  50 %. Elsewhere the paper's success (99 % in the open scenes, > 94 % in the complex ones): reproduces at a mean
  there or above, partly when the interval across seeds reaches it or the mean is over 50 %."""
  m = r["test"]["success_rate"]["mean"]
  lo, hi = r["test"]["success_rate"]["ci95"]
  scene, mod = r["scene"], r["modality"]
  fails = (scene == "complex_room" and mod in ("position", "detector")) or (scene == "office_complex" and mod == "position")
  if fails:
    return "reproduces" if m < 0.2 else ("partly" if m < 0.5 else "does not")
  want = 0.99 if scene in ("open_room", "office_open") else 0.94
  return "reproduces" if m >= want else ("partly" if hi >= want or m >= 0.5 else "does not")


def collect(out: Path, dev: str) -> Path:
  rows_dir = out / "paper_budget_rows" / dev
  order = list(all_rows())
  rows = sorted((json.loads(p.read_text()) for p in rows_dir.glob("*.json")),
                key=lambda r: order.index(r["row"]) if r["row"] in order else len(order))
  if not rows:
    raise SystemExit(f"no rows in {rows_dir}")
  for r in rows:
    r["verdict"] = verdict(r)
  record = {"device": dev, "what": "the paper's Fig. 3 at --preset paper, 1 M env steps per seed",
            "interval": "95 % Student t across seeds (clipped to [0, 1])", "rows": rows,
            "missing": [k for k in order if k not in {r["row"] for r in rows}], "order": order}
  path = out / f"paper_budget_{dev}.json"
  path.write_text(json.dumps(record, indent=1) + "\n")
  plot(record, out, dev)
  plot_with_full_budget(record, out, dev)
  return path


def _mean_curve(success_rows) -> np.ndarray:
  arr = np.asarray([[np.nan if v is None else v for v in row] for row in success_rows], np.float64)
  with warnings.catch_warnings():  # a log point where no seed ended an episode: NaN
    warnings.simplefilter("ignore", RuntimeWarning)
    return np.nanmean(arr, axis=1) if arr.size else arr


def plot_with_full_budget(record: dict, out: Path, dev: str) -> Path:
  """Training success against env steps (log x) per scene x modality: the paper-budget row (solid) and the
  full-budget run of the modality figure (dashed; fig_modalities.py's records in `out`, any card)."""
  import matplotlib

  matplotlib.use("Agg")
  import matplotlib.pyplot as plt

  full = {}
  for p in sorted(out.glob("modalities_*.json")):
    rec = json.loads(p.read_text())
    if rec.get("smoke") or "runs" not in rec:
      continue
    for r in rec["runs"]:
      full[(r["scene"], r["modality"])] = (r["curves"], rec["device"])
  colours = dict(zip(MODALITIES, ("tab:green", "tab:orange", "tab:purple", "tab:red")))
  fig, axes = plt.subplots(1, len(SCENARIOS), figsize=(4.4 * len(SCENARIOS), 3.6), squeeze=False)
  for ax, scene in zip(axes[0], SCENARIOS):
    for m in MODALITIES:
      mine = next((r for r in record["rows"] if r["row"] == f"{scene}-{m}"), None)
      if mine:
        ax.plot(mine["curves"]["step"], _mean_curve(mine["curves"]["success"]), color=colours[m], label=f"{m}, paper preset")
      if (scene, m) in full:
        c, card = full[(scene, m)]
        ax.plot(c["step"], _mean_curve(c["success"]), color=colours[m], ls="--", label=f"{m}, full budget")
    ax.axhline(SUCCESS_THRESHOLD, color="grey", lw=0.6, ls=":")
    ax.set_xscale("log")
    ax.set_title(scene)
    ax.set_xlabel("env steps per seed")
    if ax.get_legend_handles_labels()[0]:
      ax.legend(fontsize=6)
  axes[0, 0].set_ylabel("training success (mean over seeds)")
  fig.suptitle(f"solid: --preset paper ({dev}); dashed: the full-budget fast preset (its record's card)", fontsize=9)
  fig.tight_layout()
  path = out / f"paper_budget_sample_efficiency_{dev}.png"
  fig.savefig(path, dpi=110)
  plt.close(fig)
  return path


def plot(record: dict, out: Path, dev: str) -> None:
  import matplotlib

  matplotlib.use("Agg")
  import matplotlib.pyplot as plt

  rows = record["rows"]
  scenes = [s for s in SCENARIOS if any(r["scene"] == s for r in rows)]
  fig, axes = plt.subplots(1, len(scenes), figsize=(4.4 * len(scenes), 3.6), squeeze=False)
  for ax, s in zip(axes[0], scenes):
    mine = [r for r in rows if r["scene"] == s]
    m = [r["test"]["success_rate"]["mean"] for r in mine]
    lo = [m_ - r["test"]["success_rate"]["ci95"][0] for m_, r in zip(m, mine)]
    hi = [r["test"]["success_rate"]["ci95"][1] - m_ for m_, r in zip(m, mine)]
    ax.bar(range(len(mine)), m, yerr=[lo, hi], color="tab:blue", capsize=3)
    ax.set_xticks(range(len(mine)), [r["row"][len(s) + 1:] for r in mine], rotation=45, ha="right", fontsize=8)
    ax.set_ylim(0, 1.05)
    ax.set_title(s)
  axes[0, 0].set_ylabel("test success (mean over seeds)")
  fig.suptitle(f"--preset paper, 1 M env steps a seed, 95 % t interval across seeds; {dev}", fontsize=9)
  fig.tight_layout()
  fig.savefig(out / f"paper_budget_bars_{dev}.png", dpi=110)
  plt.close(fig)
  fig, axes = plt.subplots(1, len(scenes), figsize=(4.4 * len(scenes), 3.4), squeeze=False)
  for ax, s in zip(axes[0], scenes):
    for r in (r for r in rows if r["scene"] == s):
      arr = np.asarray([[np.nan if v is None else v for v in row] for row in r["curves"]["success"]], np.float64)
      with warnings.catch_warnings():  # a log point where no seed ended an episode: NaN
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(arr, axis=1) if arr.size else arr
      ax.plot(r["curves"]["step"], mean, label=r["row"][len(s) + 1:])
    ax.axhline(SUCCESS_THRESHOLD, color="grey", lw=0.6, ls="--")
    ax.set_xscale("log")
    ax.set_title(s)
    ax.set_xlabel("env steps per seed")
    ax.legend(fontsize=6)
  axes[0, 0].set_ylabel("training success (mean over seeds)")
  fig.tight_layout()
  fig.savefig(out / f"paper_budget_curves_{dev}.png", dpi=110)
  plt.close(fig)


def main(argv=None) -> int:
  p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
  p.add_argument("--rows", nargs="+", default=None, help="row ids to train (default: all; see --list)")
  p.add_argument("--list", action="store_true", help="print the row ids and stop")
  p.add_argument("--seeds", type=int, default=5)
  p.add_argument("--steps", type=int, default=PAPER_STEPS, help="env steps per seed")
  p.add_argument("--episodes", type=int, default=1000, help="test episodes per seed")
  p.add_argument("--out", type=Path, default=Path("experiments/results"))
  p.add_argument("--work", type=Path, default=Path("runs/paper_budget"))
  p.add_argument("--resume", action="store_true", help="continue rows already in --work")
  p.add_argument("--seed-loop", choices=("vmap", "map"), default=None,
                 help="how each row's program computes its seeds: vmap (batched) or map (in turn); the same "
                      "computation with different float rounding, chosen for speed (default: the preset's; a "
                      "resumed row may change it)")
  p.add_argument("--collect", action="store_true", help="train nothing: build the record and figures from the rows")
  p.add_argument("--smoke", action="store_true", help="two tiny rows (open_room position, both encodings)")
  p.add_argument("--progress", type=Path, default=None, metavar="DIR",
                 help="train nothing: write --out/progress_paper_budget_<card>.json for the rows a time limit cut, "
                      "from DIR/<row>/metrics.jsonl and devices.jsonl (paper_budget_gpu.sh's progress/); rows "
                      "already in that record and not in DIR keep their figures")
  p.add_argument("--progress-note", default="", help="with --progress: how the rows ran (processes sharing the card)")
  args = p.parse_args(argv)
  rows = all_rows()
  if args.list:
    print("\n".join(rows))
    return 0
  dev = device_tag()
  if args.progress is not None:
    rec = progress_record(args.progress, args.progress_note or "how they ran is not recorded", args.seeds, args.steps)
    path = args.out / f"progress_paper_budget_{rec['device']}.json"
    if path.is_file():
      rec = merge_progress(json.loads(path.read_text()), rec)
    path.write_text(json.dumps(rec, indent=1) + "\n")
    print(f"wrote {path}")
    return 0
  if args.collect:  # one record per card whose rows are in --out (rows of this machine's card need not exist)
    cards = sorted(d.name for d in (args.out / "paper_budget_rows").iterdir() if d.is_dir()) \
      if (args.out / "paper_budget_rows").is_dir() else []
    if not cards:
      p.error(f"no rows in {args.out / 'paper_budget_rows'} to collect")
    for card in cards:
      print(f"wrote {collect(args.out, card)}")
    return 0
  if args.smoke:
    args.rows, args.seeds, args.steps, args.episodes = ["open_room-position", "open_room-position-heading"], 2, 2048, 20
  chosen = args.rows or list(rows)
  unknown = [r for r in chosen if r not in rows]
  if unknown or args.seeds < 1 or args.steps < 1 or args.episodes < 1:
    p.error(f"unknown row(s) {unknown} (see --list)" if unknown else "--seeds, --steps and --episodes must be positive")
  from eden_jax.ppo.config import ConfigError
  from eden_jax import api, train

  configs = {}
  try:  # every row's config checked before the first one trains
    for r in chosen:
      configs[r] = row_config(rows[r], args.seeds, args.steps, args.episodes, args.work / r, args.smoke,
                              args.seed_loop)
  except ConfigError as e:
    p.error(str(e))
  rows_dir = args.out / "paper_budget_rows" / dev
  rows_dir.mkdir(parents=True, exist_ok=True)
  for r in chosen:
    run_dir = args.work / r
    if args.resume and (rows_dir / f"{r}.json").is_file() and (run_dir / "eval.json").is_file():
      print(f"== {r}: done already", flush=True)
      continue
    resume = prepare_run(run_dir, args.resume)
    t0 = time.perf_counter()
    cfg = configs[r]
    if resume:
      cfg = api.resume_config(run_dir, **({"seed_loop": args.seed_loop} if args.seed_loop else {}))
    print(f"== {r}", flush=True)
    rc = train.train(cfg, resume)
    if rc != 0:
      print(f"{r}: training stopped with exit code {rc}" + (" (run again with --resume)" if rc == 130 else ""),
            file=sys.stderr)
      return rc
    rec = row_record(r, rows[r], run_dir, time.perf_counter() - t0)
    (rows_dir / f"{r}.json").write_text(json.dumps(rec, indent=1) + "\n")
    s = rec["test"]["success_rate"]
    print(f"{r}: test success {s['mean']:.1%} [{s['ci95'][0]:.1%}, {s['ci95'][1]:.1%}] over {len(rec['seeds'])} "
          f"seeds; steps to 95 % training success, median {rec['steps_to_95_train_success']['median']}", flush=True)
  return 0


if __name__ == "__main__":
  sys.exit(main())
