"""The paper's modality comparison (its success/reward figure and sample trajectories), reproduced:

  python experiments/fig_modalities.py            # the full budgets, on a GPU
  python experiments/fig_modalities.py --smoke    # a CPU-sized check (about a minute)

For each scenario (open_room, complex_room: MiniWorld; office_open, office_complex: Gazebo, with the tier's
physics and LiDAR) and each modality (grid = EDEN on the ground-truth code, position, detector = the paper's
YOLO, image = raw pixels), one training program trains --seeds seeds side by side and evaluates each over
--episodes test episodes. Writes into --out:

- modalities_curves_<card>.png: mean episode reward and training success against env steps, mean over seeds
  with a 95 % band (Student t over seeds);
- modalities_bars_<card>.png: test success rate, distance-normalized steps and SPL, mean and 95 % interval;
- modalities_trajectories_<card>.png: sample test episodes of every modality in the complex scenes;
- modalities_<card>.json: every number behind them, and report/modalities_<card>.json, the lines of
  experiments/REPORT.md (``python experiments/report.py``) with the paper's findings beside ours.

Runs live in --work (``--resume`` continues runs cut by a time limit). The full budgets take longer than one GPU
command: run some (scenario, modality) pairs per call with ``--merge``, which adds them to the record of the same
card already in --out and draws the figures from all of them; each run's test trajectories are copied into
--out/modalities_runs/ so that the figure can be drawn again without the run folders.

``--merge-record FILE`` trains nothing and adds the pairs of another record of the same card (an earlier GPU call's,
not yet in --out) to the one in --out. Pairs run on different cards stay in records of their own; ``--combine``
trains nothing and draws one set of the three figures from every card's record in --out (modalities_*_all_cards.png,
each pair labelled with its card). It refuses a pair that two cards' records hold (one run again on another card):
``--drop RECORD SCENARIO:MODALITY`` removes it from the record not to show and draws that card's figures again.
"""

from __future__ import annotations

import argparse
import fcntl
import json
import math
import shutil
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from smoke_flags import compile_fast_if_smoke  # noqa: E402

compile_fast_if_smoke(__name__)  # before JAX starts

from common import (BUDGET, FIGURE_SEEDS, MODALITIES, MODALITY_FIGURE, SCENARIOS, device_tag,  # noqa: E402
                    paper_finding, prepare_run, train_run, training_failure)

SMALL_BUDGET = 1e7  # budgets up to this many env steps (the offices' 1 M) train with --preset budget
def _t95(n: int) -> float:
  from scipy import stats

  return float(stats.t.ppf(0.975, n - 1)) if n > 1 else 0.0


def mean_ci(values, bounds=(-math.inf, math.inf)) -> dict:
  """Mean and 95 % Student-t interval over seeds (None/NaN values left out), the interval clipped to `bounds`."""
  x = np.asarray([v for v in values if v is not None and np.isfinite(v)], np.float64)
  if x.size == 0:
    return {"mean": None, "ci95": [None, None], "n": 0}
  h = _t95(x.size) * x.std(ddof=1) / math.sqrt(x.size) if x.size > 1 else 0.0
  lo, hi = max(x.mean() - h, bounds[0]), min(x.mean() + h, bounds[1])
  return {"mean": float(x.mean()), "ci95": [float(lo), float(hi)], "n": int(x.size)}


def curves(run_dir: Path, seeds: int) -> dict:
  """{step: [...], reward: [[per seed] per log], success: [...]} from the run's metrics.jsonl."""
  out = {"step": [], "reward": [], "success": []}
  for line in (run_dir / "metrics.jsonl").read_text().splitlines():
    r = json.loads(line)
    per = r.get("per_seed", {})
    out["step"].append(r["step"])
    for key, name in (("reward", "train/episode_return"), ("success", "train/success_rate")):
      row = per.get(name) if seeds > 1 else [r.get(name)]
      out[key].append(row if row is not None else [None] * seeds)  # a log point where no episode ended
  return out


def _band(rows):
  arr = np.asarray([[np.nan if v is None else v for v in row] for row in rows], np.float64)
  n = np.sum(np.isfinite(arr), axis=1)
  with warnings.catch_warnings():  # a log point where no seed ended an episode: NaN, without numpy's warning
    warnings.simplefilter("ignore", RuntimeWarning)
    mean = np.nanmean(arr, axis=1)
    sd = np.nanstd(arr, axis=1, ddof=1) if arr.shape[1] > 1 else np.zeros_like(mean)
  h = np.array([_t95(k) for k in n]) * np.nan_to_num(sd) / np.sqrt(np.maximum(n, 1))
  return mean, mean - h, mean + h


FIGURES = ("curves", "bars", "trajectories")


def figure_path(out: Path, name: str, dev: str) -> Path:
  """Where `plot` draws figure `name` (one of FIGURES) of card `dev`."""
  return out / f"modalities_{name}_{dev}.png"


def plot(record: dict, out: Path, dev: str, title: str | None = None) -> list[Path]:
  """The three figures of `record` as out/modalities_{curves,bars,trajectories}_<dev>.png; `title` (default: the
  card) ends each figure's title. A run with a "card" key (a combined record) is labelled with it."""
  import matplotlib

  matplotlib.use("Agg")
  import matplotlib.pyplot as plt

  scen = [s for s in SCENARIOS if any(r["scene"] == s for r in record["runs"])]
  mods = [m for m in MODALITIES if any(r["modality"] == m for r in record["runs"])]
  colours = dict(zip(MODALITIES, ("tab:green", "tab:orange", "tab:purple", "tab:red")))
  title = title or dev
  combined = any("card" in r for r in record["runs"])

  def label(r):
    return f"{r['modality']} ({_short_card(r['card'])})" if combined else r["modality"]

  files = []
  fig, axes = plt.subplots(2, len(scen), figsize=(4.2 * len(scen), 6), squeeze=False)
  for j, s in enumerate(scen):
    for r in (r for r in record["runs"] if r["scene"] == s):
      steps = np.asarray(r["curves"]["step"])
      for i, key in enumerate(("reward", "success")):
        m, lo, hi = _band(r["curves"][key])
        if key == "success":
          lo, hi = np.clip(lo, 0, 1), np.clip(hi, 0, 1)
        axes[i, j].plot(steps, m, color=colours[r["modality"]], label=label(r))
        axes[i, j].fill_between(steps, lo, hi, color=colours[r["modality"]], alpha=0.2, lw=0)
    axes[0, j].set_title(s)
    axes[1, j].set_xlabel("env steps per seed")
  axes[0, 0].set_ylabel("mean episode reward")
  axes[1, 0].set_ylabel("training success rate")
  for ax in axes[0] if combined else axes[0, :1]:  # combined: a scenario's pairs may come from several cards
    ax.legend(fontsize=8)
  fig.suptitle(f"mean over {record['seeds']} seeds, 95 % band; {title}", fontsize=9)
  fig.tight_layout()
  files.append(figure_path(out, "curves", dev))
  fig.savefig(files[-1], dpi=110)
  plt.close(fig)

  fig, axes = plt.subplots(1, 3, figsize=(15, 3.8))
  width = 0.8 / max(len(mods), 1)
  for k, (key, label) in enumerate((("success_rate", "test success rate"), ("normalized_steps", "normalized steps"),
                                    ("spl", "SPL"))):
    ax = axes[k]
    for i, m in enumerate(mods):
      for j, s in enumerate(scen):
        r = next((r for r in record["runs"] if r["scene"] == s and r["modality"] == m), None)
        if r is None or r["test"][key]["mean"] is None:
          continue
        v = r["test"][key]
        ax.bar(j + (i - (len(mods) - 1) / 2) * width, v["mean"], width, color=colours[m],
               yerr=[[v["mean"] - v["ci95"][0]], [v["ci95"][1] - v["mean"]]], capsize=2,
               label=m if j == 0 else None)
    ax.set_xticks(range(len(scen)), scen, fontsize=8)
    ax.set_title(label)
  axes[0].legend(fontsize=8)
  fig.suptitle(f"{record['episodes']} test episodes per seed, mean over seeds and 95 % interval; {title}", fontsize=9)
  fig.tight_layout()
  files.append(figure_path(out, "bars", dev))
  fig.savefig(files[-1], dpi=110)
  plt.close(fig)

  complex_runs = [r for r in record["runs"] if "complex" in r["scene"]] or record["runs"]
  rows = sorted({r["scene"] for r in complex_runs}, key=SCENARIOS.index)
  fig, axes = plt.subplots(len(rows), len(mods), figsize=(3.6 * len(mods), 3.6 * len(rows)), squeeze=False)
  for i, s in enumerate(rows):
    for j, m in enumerate(mods):
      ax = axes[i, j]
      ax.axis("off")
      r = next((r for r in complex_runs if r["scene"] == s and r["modality"] == m), None)
      png = out / r["trajectories_png"] if r is not None else None
      if png is not None and png.is_file():
        ax.imshow(plt.imread(png))
        ax.set_title(f"{s} / {m}" + (f" ({_short_card(r['card'])})" if combined else ""), fontsize=8)
  fig.tight_layout()
  files.append(figure_path(out, "trajectories", dev))
  fig.savefig(files[-1], dpi=110)
  plt.close(fig)
  return files


def _short_card(card: str) -> str:
  """'NVIDIA_H100_80GB_HBM3' -> 'H100', 'NVIDIA_H200' -> 'H200'; other names as they are."""
  parts = card.split("_")
  return parts[1] if len(parts) > 1 and parts[0] == "NVIDIA" else card


COMBINED = "all_cards"


def merge_record(path: Path, out: Path) -> int:
  """Add the runs of another record of a card (`path`, e.g. the one an earlier call on a warm GPU machine left,
  which the committed record does not hold yet) to that card's record in `out`, the pairs in `path` replacing
  theirs, and draw the figures. A record of other seeds, episodes or smoke setting is refused."""
  other = json.loads(path.read_text())
  dev = other["device"]
  record = {k: other.get(k) for k in ("device", "seeds", "episodes", "smoke")}
  record["runs"] = merge_runs(_earlier_runs(out / f"modalities_{dev}.json", record, "--merge-record"), other["runs"])
  missing = [r["trajectories_png"] for r in record["runs"] if r.get("trajectories_png")
             and not (out / r["trajectories_png"]).is_file()]
  if missing:
    raise SystemExit(f"--merge-record: {', '.join(missing)} not in {out}: copy {path.parent}/modalities_runs there")
  _write_figures(record, out, dev)
  return 0


def drop(path: Path, pairs: list[str]) -> int:
  """Remove the (scenario, modality) pairs `pairs` ("scenario:modality") from the record at `path` (a card's
  modalities_<card>.json), and their trajectory copies, and draw that card's figures again: e.g. a pair run again
  on another card, whose run the report should show instead. The last pair gone, the card's record, figures and
  report lines go too. A pair the record does not hold is refused, and nothing is changed."""
  if not path.is_file():
    raise SystemExit(f"--drop: no record {path}")
  record = json.loads(path.read_text())
  out, dev = path.parent, record["device"]
  held = {f"{r['scene']}:{r['modality']}" for r in record["runs"]}
  unknown = [p for p in pairs if p not in held]
  if unknown or not pairs:
    raise SystemExit(f"--drop: {path.name} holds {', '.join(sorted(held)) or 'no pairs'}; "
                     f"not {', '.join(unknown) or 'a pair to drop (give SCENARIO:MODALITY after the record)'}")
  gone = [r for r in record["runs"] if f"{r['scene']}:{r['modality']}" in pairs]
  record["runs"] = [r for r in record["runs"] if r not in gone]
  for r in gone:
    if r.get("trajectories_png"):
      (out / r["trajectories_png"]).unlink(missing_ok=True)
  print(f"dropped {', '.join(pairs)} from {path}")
  if record["runs"]:
    _write_figures(record, out, dev)
    return 0
  for f in [path, out / "report" / f"modalities_{dev}.json",
            *(figure_path(out, name, dev) for name in FIGURES)]:
    f.unlink(missing_ok=True)
  print(f"{path.name} held no other pair: removed it, its figures and its report lines")
  return 0


def combine(out: Path) -> int:
  """Draw the three figures from every card's record in `out` together (modalities_*_all_cards.png). Records of
  other seeds, episodes or smoke setting are refused, and so is a pair recorded by two cards (say which to keep
  by removing it from the other's record): one figure, one experiment."""
  paths = sorted(out.glob("modalities_*.json"))
  if not paths:
    raise SystemExit(f"--combine: no modalities_<card>.json in {out}")
  records = [json.loads(p.read_text()) for p in paths]
  first = records[0]
  for path, rec in zip(paths[1:], records[1:]):
    differ = _settings_differ(first, rec)
    if differ:
      raise SystemExit(f"--combine: {path.name} was made with " + ", ".join(f"{k} {rec.get(k)}" for k in differ) +
                       f", {paths[0].name} with " + ", ".join(f"{k} {first.get(k)}" for k in differ) +
                       ": one figure must be one experiment")
  seen: dict[tuple, str] = {}
  runs = []
  for path, rec in zip(paths, records):
    for r in rec["runs"]:
      pair = (r["scene"], r["modality"])
      if pair in seen:
        raise SystemExit(f"--combine: {pair[0]} / {pair[1]} is in both {seen[pair]} and {path.name}; "
                         f"remove it from the one not to show (--drop RECORD {pair[0]}:{pair[1]})")
      seen[pair] = path.name
      runs.append({**r, "card": rec["device"]})
  runs = merge_runs([], runs)  # the figure's order
  cards = sorted({r["card"] for r in runs})
  counts = {c: sum(r["card"] == c for r in runs) for c in cards}
  title = "; ".join(f"{_short_card(c)}: {n} pair{'s' * (n != 1)}" for c, n in counts.items())
  combined = {"seeds": first["seeds"], "episodes": first["episodes"], "smoke": first.get("smoke"), "runs": runs}
  files = plot(combined, out, COMBINED, title)
  print(f"combined {len(runs)} pairs of {', '.join(cards)}: wrote {', '.join(str(f) for f in files)}")
  return 0


def _keep_trajectories(run_dir: Path, out: Path, scene: str, modality: str, dev: str) -> str:
  """Copy the run's test trajectories next to the figures (the run folder stays on the machine that trained it)
  and return the copy's path relative to `out`, which the trajectory figure reads."""
  src = run_dir / "eval_trajectories.png"
  rel = Path("modalities_runs") / f"{scene}-{modality}_trajectories_{dev}.png"
  if src.is_file():
    (out / rel.parent).mkdir(exist_ok=True)
    shutil.copyfile(src, out / rel)
  return str(rel)


def merge_runs(earlier: list[dict], now: list[dict]) -> list[dict]:
  """`now` and those of `earlier` whose (scenario, modality) was not run again, in the figure's order."""
  pairs = {(r["scene"], r["modality"]) for r in now}
  return sorted([r for r in earlier if (r["scene"], r["modality"]) not in pairs] + now,
                key=lambda r: (SCENARIOS.index(r["scene"]), MODALITIES.index(r["modality"])))


def _settings_differ(a: dict, b: dict) -> list[str]:
  """The settings two records differ in that make them two experiments (mean and band over 5 seeds beside 3)."""
  return [k for k in ("seeds", "episodes", "smoke") if a.get(k) != b.get(k)]


def _earlier_runs(path: Path, record: dict, option: str = "--merge") -> list[dict]:
  """The runs of an earlier call's record at `path` (none if there is none), refused when it was made with other
  seeds, episodes or smoke setting: mean and band over 5 seeds beside 3 would read as one experiment."""
  if not path.is_file():
    return []
  old = json.loads(path.read_text())
  differ = _settings_differ(old, record)
  if differ:
    raise SystemExit(f"{option}: {path} was made with " + ", ".join(f"{k} {old.get(k)}" for k in differ) +
                     "; this call has " + ", ".join(f"{k} {record[k]}" for k in differ) +
                     ". Use the same settings, or another --out.")
  return old["runs"]


def _write_figures(record: dict, out: Path, dev: str) -> None:
  """The figures, modalities_<card>.json and the report lines (report/modalities_<card>.json: one file a card,
  so that another card's pairs, merged into a record of their own, leave this card's lines in place)."""
  files = plot(record, out, dev)
  (out / f"modalities_{dev}.json").write_text(json.dumps(record, indent=1) + "\n")
  lines = []
  for r in record["runs"]:
    sr = r["test"]["success_rate"]
    paper = paper_finding(r["scene"], r["modality"])
    lines.append({"figure": MODALITY_FIGURE, "scenario": r["scene"], "method": r["modality"],
                  "ours": f"{sr['mean']:.1%} [{sr['ci95'][0]:.1%}, {sr['ci95'][1]:.1%}] test success, "
                          f"{r['env_steps_per_seed']:,} steps x {record['seeds']} seeds",
                  "paper": paper, "device": dev, "files": [f.name for f in files],
                  "env_steps_per_seed": r["env_steps_per_seed"], "seeds": record["seeds"]})
  (out / "report").mkdir(exist_ok=True)
  (out / "report" / f"modalities_{dev}.json").write_text(json.dumps({"smoke": record["smoke"], "lines": lines},
                                                                      indent=1))
  for line in lines:
    print(f"{line['scenario']} / {line['method']}: {line['ours']} (paper: {line['paper']})")
  print(f"wrote {', '.join(str(f) for f in files)} and {out / f'modalities_{dev}.json'}")


def _run_record(run_dir: Path, scene: str, modality: str, dev: str, args, wall_s, resume) -> dict:
  """One (scenario, modality)'s entry of the record, from its finished run folder."""
  ev = json.loads((run_dir / "eval.json").read_text())
  from eden_jax.ppo.config import load_run_config

  cfg = load_run_config(run_dir).flat()
  per = ev["per_seed"]
  if len(per) != args.seeds or per[0]["episodes"] != args.episodes:
    raise SystemExit(f"{run_dir}: {len(per)} seeds x {per[0]['episodes']} test episodes, not the {args.seeds} x "
                     f"{args.episodes} asked for (--seeds, --episodes)")
  reading = {"position_encoding": cfg.get("position_encoding", "heading")} if modality == "position" else {}
  return {
      "scene": scene, "modality": modality, "device": dev, "env_steps_per_seed": ev["env_steps_per_seed"],
      "physics": cfg["physics"], "lidar": cfg["lidar"], "policy": cfg["policy"], **reading,
      "wall_s": wall_s, "resumed": resume,
      "test": {"success_rate": mean_ci([s["success_rate"] for s in per], (0.0, 1.0)),
               "normalized_steps": mean_ci([s["normalized_steps"]["mean"] for s in per]),
               "spl": mean_ci([s["spl"]["mean"] for s in per], (0.0, 1.0)),
               "per_seed_success": [s["success_rate"] for s in per]},
      "curves": curves(run_dir, args.seeds),
      "trajectories_png": _keep_trajectories(run_dir, args.out, scene, modality, dev),
  }


def _trained_on(work: Path, scenarios, modalities) -> str:
  """The one card (device_tag) that trained every finished run folder asked for (--from-runs), else SystemExit."""
  tags = {}
  for scene in scenarios:
    for modality in modalities:
      run_dir = work / f"{scene}-{modality}"
      if not (run_dir / "eval.json").is_file() or not (run_dir / "devices.jsonl").is_file():
        raise SystemExit(f"--from-runs: {run_dir} is not a finished run (no eval.json or devices.jsonl there)")
      rows = [json.loads(l) for l in (run_dir / "devices.jsonl").read_text().splitlines() if l.strip()]
      tags[run_dir.name] = {device_tag(r) for r in rows}
  cards = set().union(*tags.values())
  if len(cards) != 1:
    raise SystemExit("--from-runs: the runs trained on more than one card, which one record cannot name: " +
                     "; ".join(f"{k}: {', '.join(sorted(v))}" for k, v in tags.items()))
  return cards.pop()


def main(argv=None) -> int:
  p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
  p.add_argument("--scenarios", nargs="+", default=list(SCENARIOS), choices=SCENARIOS)
  p.add_argument("--modalities", nargs="+", default=list(MODALITIES), choices=MODALITIES)
  p.add_argument("--seeds", type=int, default=FIGURE_SEEDS, help="seeds per program (the report asks for >= 5)")
  p.add_argument("--steps", nargs="*", default=[], help="env steps per seed, as scenario=N (default: BUDGET)")
  p.add_argument("--episodes", type=int, default=1000, help="test episodes per seed")
  p.add_argument("--out", type=Path, default=Path("experiments/results"))
  p.add_argument("--work", type=Path, default=Path("runs/fig_modalities"))
  p.add_argument("--resume", action="store_true", help="continue runs already in --work")
  p.add_argument("--smoke", action="store_true", help="CPU-sized: open_room, grid and detector, 2 seeds")
  p.add_argument("--merge", action="store_true",
                 help="add these runs to the record of this card already in --out (modalities_<card>.json): the "
                      "pairs run now replace theirs, the others stay, and the figures show them all (the full "
                      "figure takes several GPU calls)")
  p.add_argument("--from-runs", action="store_true",
                 help="train nothing: build the record from the finished run folders in --work (e.g. brought back "
                      "from a GPU without their checkpoints); the card is the one their devices.jsonl names")
  p.add_argument("--combine", action="store_true",
                 help="train nothing: draw the figures from every card's record in --out together "
                      "(modalities_*_all_cards.png)")
  p.add_argument("--merge-record", type=Path, default=None, metavar="FILE",
                 help="train nothing: add the runs of FILE, another modalities_<card>.json (e.g. an earlier GPU "
                      "call's), to that card's record in --out, FILE's pairs replacing theirs, and draw the figures")
  p.add_argument("--drop", nargs="+", default=None, metavar=("RECORD", "SCENARIO:MODALITY"),
                 help="train nothing: remove these pairs from RECORD (a modalities_<card>.json), with their "
                      "trajectory copies, and draw that card's figures again (e.g. a pair run again on another "
                      "card, which --combine would otherwise refuse as shown twice)")
  p.add_argument("--train-args", nargs=argparse.REMAINDER, default=[],
                 help="more training options (put last); a resumed run takes those a run may change "
                      "(e.g. --seed-loop) and refuses others with a message")
  args = p.parse_args(argv)
  run_options = args.from_runs or args.merge or args.resume or args.smoke or args.train_args or args.steps
  if args.drop is not None:
    if run_options or args.merge_record or args.combine:
      p.error("--drop only removes pairs from a record: give it alone")
    return drop(Path(args.drop[0]), args.drop[1:])
  if args.combine:
    if run_options or args.merge_record:
      p.error("--combine only draws the records already in --out: give it alone (with --out)")
    return combine(args.out)
  if args.merge_record is not None:
    if run_options:
      p.error("--merge-record only merges two records: give it alone (with --out)")
    return merge_record(args.merge_record, args.out)
  budget = dict(BUDGET)
  for item in args.steps:
    name, _, n = item.partition("=")
    if name not in SCENARIOS or not n:
      p.error(f"--steps takes scenario=N with a scenario of {', '.join(SCENARIOS)}, got {item!r}")
    budget[name] = float(n)
  if args.seeds < 1 or args.episodes < 1:
    p.error("--seeds and --episodes must be positive")
  if args.from_runs and (args.resume or args.train_args or args.steps):
    p.error("--from-runs trains nothing: --resume, --steps and --train-args do not apply to it")
  extra: dict = {}
  if args.smoke:
    args.scenarios, args.modalities, args.seeds, args.episodes = ["open_room"], ["grid", "detector"], 2, 50
    budget = {s: 16_384 for s in SCENARIOS}
    extra = {"num_envs": 16, "rollout_length": 16, "minibatch_size": 128, "iterations_per_call": 16}
  dev = _trained_on(args.work, args.scenarios, args.modalities) if args.from_runs else device_tag()
  args.out.mkdir(parents=True, exist_ok=True)
  record = {"device": dev, "seeds": args.seeds, "episodes": args.episodes, "smoke": args.smoke, "runs": []}
  if args.merge:  # refuse a record of other settings now, not after the training
    _earlier_runs(args.out / f"modalities_{dev}.json", record)
  for scene in args.scenarios:
    for modality in args.modalities:
      run_dir = args.work / f"{scene}-{modality}"
      if args.from_runs:
        record["runs"].append(_run_record(run_dir, scene, modality, dev, args, wall_s=None, resume=None))
        continue
      resume = prepare_run(run_dir, args.resume)
      t0 = time.perf_counter()
      sizes = {} if args.smoke or budget[scene] > SMALL_BUDGET else {"preset": "budget"}  # --train-args win
      rc = train_run(run_dir, resume, args.train_args, scene=scene, modality=modality, num_seeds=args.seeds,
                     total_steps=int(budget[scene]), eval_episodes=args.episodes, **extra, **sizes)
      if rc != 0:
        print(training_failure(scene, modality, rc), file=sys.stderr)
        return rc
      record["runs"].append(_run_record(run_dir, scene, modality, dev, args, time.perf_counter() - t0, resume))
  path = args.out / f"modalities_{dev}.json"
  if not args.merge:
    _write_figures(record, args.out, dev)
    return 0
  # Pairs trained side by side (tools/gpu/fig_gpu.sh with PARALLEL=1) merge into one record one at a time: the
  # record is read again under the lock, after the training, so that none overwrites another's runs.
  with open(args.out / ".modalities.lock", "w") as lock:
    fcntl.flock(lock, fcntl.LOCK_EX)
    record["runs"] = merge_runs(_earlier_runs(path, record), record["runs"])
    _write_figures(record, args.out, dev)
  return 0


if __name__ == "__main__":
  sys.exit(main())
