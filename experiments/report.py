"""Writes experiments/REPORT.md: our numbers beside the paper's, from the committed results.

  python experiments/report.py            # reads experiments/results, writes experiments/REPORT.md
  python experiments/report.py --smoke    # the same from a scratch results folder (CI), into --out

Sources, each section saying which files it read and on which card they ran:
- report/*.json: the lines the figure scripts wrote (experiments/fig_modalities.py); lines from --smoke runs
  are never reported;
- ppo_<scene>_<modality>_<card>.json: the ground-truth and baseline training runs (experiments/ppo_ground_truth.py);
- encoder_<scene>_<card>.json: the grid-cell encoder (experiments/encoder_pipeline.py);
- model_sizes.json: the paper's Table I (python -m eden_jax.analysis.model_sizes);
- bench_*.json: throughput.
A result that was not run is listed as such, never filled in.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import BUDGET, FIGURE_SEEDS, MODALITIES, MODALITY_FIGURE, SCENARIOS, paper_finding  # noqa: E402

def _pct(x) -> str:
  return "n/a" if x is None else f"{100 * x:.1f} %"


def _card(name: str, cpu_model: str | None = None) -> str:
  """The machine a file's name ends with, in words: the card (NVIDIA H100 80GB HBM3), or a CPU's cores and, where
  the record names it, its model (2-core CPU, AMD EPYC)."""
  m = re.search(r"_(cpu-\d+core|NVIDIA_[A-Za-z0-9_]+?)"
                r"(?:_(?:curve|trajectories|dropin|online|first_pass|eval|stochastic).*)?\.json$", name)
  return _machine(m.group(1), cpu_model) if m else "?"


def _machine(tag: str, cpu_model: str | None = None) -> str:
  """A device tag (cpu-2core, NVIDIA_H200) in words."""
  m = re.fullmatch(r"cpu-(\d+)core", tag)
  if m:
    # Records from before the model was recorded: the VM behind the name has been an Intel Xeon and an AMD EPYC.
    return f"{m.group(1)}-core CPU, " + (cpu_model if cpu_model else "model not recorded")
  return tag.replace("_", " ")


def _record_machine(r: dict) -> str:
  """The machine a bench record ran on, in words: the CPU with its core count and model, else the device's name."""
  if r.get("platform") == "cpu" or r.get("device") == "cpu":
    return _machine(f"cpu-{r.get('cpu_count')}core", r.get("cpu_model"))
  return r.get("device")


def _device(rec: dict, path: Path) -> str:
  """The card of a record; for a CPU one the file name's tag, which counts the cores (cpu-2core); for a run
  trained on one card and evaluated on another (`ppo_..._<card>_eval_<card>.json`), both (the training cards
  from the record's `trained_on` where it has one)."""
  m = re.search(r"_eval_(cpu-\d+core|NVIDIA_[A-Za-z0-9_]+)\.json$", path.name)
  if m:
    # The record's trained_on (every card of the run's devices.jsonl) over the file name, which has room for one.
    trained = " + ".join(rec.get("trained_on") or []) or _card(path.name)
    return f"{trained} (evaluated on {_machine(m.group(1), rec.get('cpu_model'))})"
  d = rec.get("device")
  if not d or d == "cpu":
    return _card(path.name, rec.get("cpu_model"))
  return _machine(d, rec.get("cpu_model"))


def _preset_value(name: str | None, field: str, scene: str | None = None):
  """A field's default in the named preset for the scene (its tier may change it; TrainConfig's own for a
  record without a preset)."""
  from eden_jax.ppo.config import PRESETS, TrainConfig, preset

  if name not in PRESETS:
    return TrainConfig().flat()[field]
  return preset(name, scene=scene or TrainConfig().env.scene).flat()[field]


def _recorded(line: dict) -> bool:
  return line.get("env_steps_per_seed") is not None and line.get("seeds") is not None


def _full_budget(line: dict) -> bool:
  return _recorded(line) and line["env_steps_per_seed"] >= BUDGET[line["scenario"]] and line["seeds"] >= FIGURE_SEEDS


def _modality_gaps(lines: list[dict]) -> list[str]:
  """What the modality figure still lacks: pairs with no line at the full budget (paper steps, >= 5 seeds) on
  any card, and the lines below it."""
  full = {(l["scenario"], l["method"]) for l in lines if _full_budget(l)}
  missing = [f"{s} / {m}" for s in SCENARIOS for m in MODALITIES if (s, m) not in full]
  short = [f"{l['scenario']} / {l['method']} ({l['device']}: "
           + (f"{l['env_steps_per_seed']:,} steps x {l['seeds']} seeds" if _recorded(l) else "steps not recorded")
           + ")" for l in lines if not _full_budget(l)]
  out = []
  if missing:
    budgets = ", ".join(f"{s} {BUDGET[s]:,.0f}" for s in SCENARIOS)
    out.append(f"Not yet run at the full budget ({FIGURE_SEEDS} seeds; env steps per seed: {budgets}): "
               f"{', '.join(missing)}. Single-seed runs of some are under \"Training runs committed so far\".")
  if short:
    out.append(f"Below the full budget (in the table, not a result at the paper's budget): {', '.join(short)}.")
  return out + [""] if out else []


def section_figures(results: Path) -> list[str]:
  """The figure scripts' lines of every card (report/*.json, smoke runs left out), one table a figure."""
  figures: dict[str, list[dict]] = {}
  for path in sorted((results / "report").glob("*.json")):
    rec = json.loads(path.read_text())
    if rec.get("smoke"):
      continue
    for line in rec["lines"]:
      figures.setdefault(line["figure"], []).append(line)
  out = []
  for figure, lines in figures.items():
    out += [f"### {figure}", "", f"Files: {', '.join(sorted({f for l in lines for f in l['files']}))}", ""]
    together = sorted(p.name for p in results.glob("modalities_*_all_cards.png")) if figure == MODALITY_FIGURE else []
    if together:  # fig_modalities.py --combine
      out += [f"Every card's pairs in one figure each: {', '.join(together)}", ""]
    out += ["| scenario | method | ours: test success, mean over seeds [95 % Student t across seeds, clipped to "
            "0-100 %] | paper | card |", "| --- | --- | --- | --- | --- |"]
    out += [f"| {l['scenario']} | {l['method']} | {l['ours']} | {l['paper']} | {_machine(l['device'])} |"
            for l in lines]
    out.append("")
    if figure == MODALITY_FIGURE:
      out += _modality_gaps(lines)
  if not out:
    out = ["The 5-seed modality figure (`experiments/fig_modalities.py`, four scenarios x four modalities at the "
           "full budgets) has not been run on a GPU yet.", ""]
  return out


def _span(lo: float, hi: float | None) -> str:
  """A shortest-path band's name: 2-4 m, or 12+ m for the open last one."""
  return f"{lo:g}-{hi:g} m" if hi is not None else f"{lo:g}+ m"


def _band(b: dict) -> str:
  return f"{_span(*b['shortest_path_m'])}: {_pct(b['success_rate'])} of {b['episodes']}"


def section_ppo(results: Path) -> list[str]:
  rows, bands = [], []
  for path in sorted(results.glob("ppo_*.json")):
    m = re.match(r"ppo_(open_room|complex_room|office_open|office_complex)_(grid|position|detector|image)"
                 r"(_[0-9.]+M)?_(.+)\.json$", path.name)
    if not m:
      continue
    rec = json.loads(path.read_text())
    rates = [s["success_rate"] for s in rec["per_seed"]]
    lo = [s["success_rate_ci95"][0] for s in rec["per_seed"]]
    hi = [s["success_rate_ci95"][1] for s in rec["per_seed"]]
    ours = ", ".join(f"{_pct(r)} [{_pct(a)}, {_pct(b)}]" for r, a, b in zip(rates, lo, hi))
    paper = paper_finding(m.group(1), m.group(2))
    method = m.group(2)
    cfg = rec.get("config", {})
    if method == "image" and "epochs" in cfg:  # runs at 4 and at 3 PPO epochs are committed
      method = f"image ({cfg['epochs']} PPO epochs)"
    if cfg.get("preset", "fast") != "fast":
      method += f" ({cfg['preset']} preset)"
    if cfg.get("policy") == "recurrent":
      method += ", recurrent"
    if rec.get("deterministic") is False:  # a run's evaluation again with sampled actions (eden_jax.evaluate)
      method += ", stochastic policy"
    for field, label in (("gamma", "gamma"), ("entropy_coef", "entropy")):
      if field in cfg and cfg[field] != _preset_value(cfg.get("preset"), field, cfg.get("scene")):
        method += f", {label} {cfg[field]}"
    rows.append(f"| {m.group(1)} | {method} | {rec['env_steps_per_seed']:,} x {len(rates)} | {ours} | {paper} | "
                f"{_device(rec, path)} |")
    for seed, s in zip(rec.get("seeds", range(len(rates))), rec["per_seed"]):
      if s.get("success_by_shortest_path"):
        cells = ", ".join(_band(b) for b in s["success_by_shortest_path"] if b["episodes"])
        bands.append(f"| {m.group(1)} | {method} | {seed} | {cells} | `{path.name}` |")
  if not rows:
    return ["No training runs committed yet.", ""]
  notes = []
  if any("| complex_room | position |" in r and "0 successful" in r and not re.search(r"\| 0\.0 %", r) for r in rows):
    notes = ["Unlike the paper, raw position does solve the complex room here, where the fast preset trains 4,096 "
             "envs for 120 M steps per seed; the paper qualifies its failure with 'when training on limited "
             "epochs', so it is likely one of budget.", ""]
  return ["Per seed, test success over its episodes with the 95 % Wilson interval "
          "(`experiments/ppo_ground_truth.py`, files `ppo_<scene>_<modality>_<card>.json`).", "",
          "| scenario | method | env steps x seeds | ours: test success per seed [95 % Wilson over its episodes] | "
          "paper | card |",
          "| --- | --- | --- | --- | --- | --- |", *rows, "", *notes, *_band_table(bands)]


def _band_table(bands: list[str]) -> list[str]:
  if not bands:
    return []
  return ["Success by the start's shortest-path length (`success_by_shortest_path` of eval.json; runs evaluated "
          "since it exists): a policy that only solves starts in the goal's own room stops at a few metres.", "",
          "| scenario | method | seed | success by shortest path | file |", "| --- | --- | --- | --- | --- |",
          *bands, ""]


def _online_line(path: Path, rec: dict) -> str:
  """One sentence for an online-encoder record: a pipeline run (`online`), a variant's evaluation
  (`evaluation`, tools/gpu/encoder_gpu.sh variants) or a set of CPU check runs (`runs`)."""
  head = f"From `{path.name}` ({_device(rec, path)}): "
  if "online" in rec:
    on, a = rec["online"], rec.get("online_analysis") or {}
    c = on.get("config", {})
    text = (f"online encoder, encoder-mix {c.get('encoder_mix')} ({c.get('encoder_mix_mode', 'blend')}), "
            f"{c.get('encoder_explore_envs', 0)} explorer envs, {on.get('env_steps_per_seed', 0):,} steps per seed: "
            f"test success {', '.join(_pct(r) for r in on.get('success_rate', []))}")
    if a:
      text += (f"; on random-agent episodes median position error {a['median_position_error_m_at_last_step']:.2f} m "
               f"at step {a['last_step_in_episode']}, gridness within 0.2 for "
               f"{_pct(a['gridness_fraction_within_0.2'])} of cells")
    return head + text + " (not in the paper)."
  if "evaluation" in rec:
    ev = rec["evaluation"]
    return (head + f"{rec.get('what', 'online encoder variant')}, {ev['env_steps_per_seed']:,} steps per seed: "
            f"test success {', '.join(_pct(s['success_rate']) for s in ev['per_seed'])} (not in the paper).")
  if "runs" in rec:
    parts = []
    for name, r in rec["runs"].items():
      if "dropin_success" in r:  # experiments/online_explorers_cpu.sh
        parts.append(f"{name}: drop-in {_pct(r['dropin_success'])}, random-agent median position error "
                     f"{r['random_agent_analysis']['median_position_error_m_at_last_step']:.2f} m")
      else:  # experiments/online_mix_cpu.sh
        lo, hi = r["success_ci95"]
        at = f" (code at {r['commit']})" if r.get("commit") else ""
        parts.append(f"{name}{at}: {_pct(r['success'])} [{_pct(lo)}, {_pct(hi)}] of {r['episodes']}")
    return head + f"{rec.get('what', 'online encoder check')}: " + "; ".join(parts) + "."
  return head + "an online-encoder record of an unknown layout."


def _dropin_text(d: dict, rates: list) -> str:
  """The drop-in's success with its interval and, where recorded, the same policy's on the ground truth from the
  same starts (what the encoder's error costs)."""
  cis = d.get("success_rate_ci95") or []
  text = ", ".join(f"{_pct(r)} [{_pct(c[0])}, {_pct(c[1])}]" if c else _pct(r)
                   for r, c in zip(rates, cis + [None] * (len(rates) - len(cis))))
  same = d.get("ground_truth_same_starts") or []
  if same:
    text += f" (the policy reading the ground truth, same starts: {', '.join(_pct(g['success_rate']) for g in same)})"
  return text


def section_encoder(results: Path) -> list[str]:
  out = []
  for path in sorted(results.glob("encoder_*_*.json")):
    if "first_pass" in path.name:
      continue
    if path.name.startswith("encoder_online_"):
      out += [_online_line(path, json.loads(path.read_text())), ""]
      continue
    rec = json.loads(path.read_text())
    d, a = rec.get("dropin"), rec.get("dropin_analysis")
    if not d:
      continue
    rates = d["success_rate"] if isinstance(d["success_rate"], list) else [d["success_rate"]]
    where = _device(rec, path) + (f"; the encoder trained on {rec['encoder_trained_on']}"
                                  if rec.get("encoder_trained_on") else "")
    policy_cards = [c for c in rec.get("policy_trained_on") or [] if c != rec.get("device")]
    if policy_cards:
      where += f"; the policy trained on {' + '.join(policy_cards)}"
    out += [f"From `{path.name}` ({where}):", "",
            "| measure | ours | paper |", "| --- | --- | --- |",
            f"| drop-in encoder, {rec['scene']}, policy of {d['env_steps_per_seed']:,} env steps: test success | "
            f"{_dropin_text(d, rates)} | > 94 % |"]
    sup = rec.get("supervised_encoder") or {}
    if sup.get("val_median_position_error_m") is not None:
      out.append(f"| median position decoding error on held-out training windows ({sup['steps']:,} steps of "
                 f"{sup['batch']}) | {sup['val_median_position_error_m']:.3f} m | not measured |")
    if a:
      out += [f"| code MSE on fresh episodes | {a['code_mse']:.4f} | smooth convergence (loss figure) |",
              f"| median position decoding error at step {a['last_step_in_episode']} | "
              f"{a['median_position_error_m_at_last_step']:.3f} m | not measured |",
              f"| cells with gridness within 0.2 of their ground-truth cell | "
              f"{_pct(a['gridness_fraction_within_0.2'])} | not measured (heatmaps only) |",
              f"| heatmap correlation, predicted vs ground truth | {a['heatmap_correlation_mean']:.3f} | visual match |"]
    else:  # e.g. a GPU call's time limit came between the drop-in evaluation and the analysis
      out.append("| analysis on fresh episodes (code MSE, decoding, gridness, heatmap correlation) | not in this "
                 "record | |")
    online = rec.get("online")
    if online:
      lo_hi = "; ".join(f"[{_pct(a)}, {_pct(b)}]" for a, b in online.get("success_rate_ci95", []))
      out.append(f"| online encoder (one program), test success over {online['episodes']:,} episodes | "
                 f"{', '.join(_pct(r) for r in online['success_rate'])} {lo_hi} | not in the paper |")
      oa = rec.get("online_analysis")
      if oa:
        out += [f"| online encoder: median position decoding error at step {oa['last_step_in_episode']} | "
                f"{oa['median_position_error_m_at_last_step']:.3f} m | not measured |",
                f"| online encoder: cells with gridness within 0.2 of their ground-truth cell | "
                f"{_pct(oa['gridness_fraction_within_0.2'])} | not measured |"]
    out.append("")
  return out or ["No encoder results committed yet.", ""]


def section_model_sizes(results: Path) -> list[str]:
  path = results / "model_sizes.json"
  if not path.is_file():
    return ["`model_sizes.json` not written yet (`python -m eden_jax.analysis.model_sizes`).", ""]
  sizes = json.loads(path.read_text())
  out = ["| modality | ours: policy / extractor / encoder (MB) | paper (MB) |", "| --- | --- | --- |"]
  fmt = lambda v: "-" if v is None else f"{v:.2f}"
  for name, s in sizes.items():
    if not isinstance(s, dict) or "policy_mb" not in s:
      continue
    p = s.get("paper_mb", {})
    out.append(f"| {name} | {fmt(s['policy_mb'])} / {fmt(s['extractor_mb'])} / {fmt(s['encoder_mb'])} | "
               f"{fmt(p.get('policy'))} / {fmt(p.get('extractor'))} / {fmt(p.get('encoder'))} |")
  out += ["", "The paper's extractors (YOLO, DINOv2) are pretrained networks that eden_jax replaces by an "
          "ideal detector and an offline feature extractor, so their columns stay empty here.", ""]
  exported = []  # the ONNX files a robot loads (tools/export_parity.py's records), beside the sizes above
  for rec_path in sorted(results.glob("export_parity_*.json")):
    for r in json.loads(rec_path.read_text())["rows"]:
      files = ", ".join(f"{f} {b / 2 ** 20:.2f} MB" for f, b in r["files_bytes"].items())
      enc = " + online encoder" if r["encoder"] else ""
      exported.append(f"- {r['modality']} ({r['policy']}{enc}, {r['scene']}): {files}")
  if exported:
    out += ["Exported for a robot (`python -m eden_jax.export`, ONNX, float32; `export_parity_*.json`; the runs "
            "named there: the image one at its own image size, the CNN's projection grows with it):", "",
            *exported, ""]
  return out


def section_speed(results: Path) -> list[str]:
  rows: list[tuple] = []  # (benchmark, setting, result, card, the record the row is read from)
  dev = _record_machine
  for path in sorted(results.glob("bench_*.json")):
    rec = json.loads(path.read_text())
    recs = rec if isinstance(rec, list) else [rec]
    for r in recs:
      r = {**r, "_file": path.name} if isinstance(r, dict) else r
      if "frames_per_s" in r:
        rows.append(("render", f"{r.get('num_envs')} envs", f"{r['frames_per_s']:,.0f} frames/s", dev(r), r))
      elif r.get("bench") == "train" or "network_flops_per_env_step" in r:
        c = r.get("config", {})
        extra = " bf16" if c.get("cnn_dtype") == "bfloat16" else ""
        extra += " s2d" if c.get("cnn_space_to_depth") else ""
        extra += ", physics" if c.get("physics") else ""
        extra += f", {c['epochs']} epochs" if c.get("epochs", 4) != 4 else ""
        seeds = r.get("num_seeds", 1)
        loop = "" if seeds == 1 else " in turn" if c.get("seed_loop") == "map" else " vmapped"
        frac = r.get("network_fraction_of_default_precision_rate")
        frac = "" if frac is None else f"; networks at {frac:.1%} of the default-precision matmul rate"
        comp = f" (compile {r['compile_s']:.1f} s{frac})" if "compile_s" in r else ""
        rows.append(("train", f"{r.get('scene')} / {r.get('modality')}{extra}, {c.get('num_envs')} envs x "
                     f"{seeds} seeds{loop}", f"{r['env_steps_per_s']:,.0f} env steps/s{comp}", dev(r), r))
      elif "before" in r and "after" in r and "compile_s" in r["after"]:  # tools/bench_commits.py: two checkouts
        b, a = r["before"], r["after"]
        span = lambda x: f"{min(x['compile_s']):.1f}-{max(x['compile_s']):.1f} s"
        rows.append(("train on two checkouts, alternated (`tools/bench_commits.py`)", r.get("what") or "-",
                     f"{b['commit']}: compile {span(b)}, {b['median_env_steps_per_s']:,.0f} env steps/s; "
                     f"{a['commit']}: compile {span(a)}, {a['median_env_steps_per_s']:,.0f} (medians of "
                     f"{len(a['compile_s'])})", dev(r), r))
      elif r.get("bench") == "env":
        rows.append(("env", f"{r.get('scene')}, {r.get('tier', 'kinematic')}, sensors: {r.get('sensors')}, "
                     f"{r.get('num_envs')} envs", f"{r['steps_per_s_median']:,.0f} env steps/s", dev(r), r))
      elif r.get("bench") == "recurrent":
        c = r.get("config", {})
        seen: dict = {}
        for u in r["unrolls"]:  # an unroll timed again later in the same call (alternated): its pass named
          seen[u["unroll"]] = seen.get(u["unroll"], 0) + 1
          again = f", pass {seen[u['unroll']]}" if [v["unroll"] for v in r["unrolls"]].count(u["unroll"]) > 1 else ""
          period = f" at {c['control_period']:g} s a step" if c.get("control_period") else ""
          rows.append(("train, recurrent policy", f"{r.get('scene')} / grid, {'physics' if c.get('physics') else 'kinematic'}"
                       f"{period}, "
                       f"paper preset ({c.get('num_envs')} envs x {r.get('num_seeds')} seeds), LSTM scan unroll "
                       f"{u['unroll']}{again}",
                       f"{u['env_steps_per_s_per_seed']:,.0f} env steps/s a seed", dev(r), {**r, **u}))
      elif r.get("bench") == "solve":
        t = r["seconds"]
        stages = ", ".join(f"{k} {t[k]:.1f}" for k in ("imports", "build", "init", "compile", "solve"))
        rows.append(("cold time to a solved floorplan (`bench solve`: new process, no compilation cache)",
                     f"{r['scene']} / {r['modality']}, one seed of the fast preset at {r['config']['num_envs']:,} envs x "
                     f"{r['config']['rollout_length']} steps, >= {r['threshold']:.0%} over {r['episodes']:,} test "
                     f"episodes, evaluated every {r['eval_every_iterations']} iterations",
                     (f"{t['total']:.1f} s ({stages}); {_pct(r['final_success'])} after {r['env_steps']:,} env steps"
                      if r["solved"] else f"not solved in {r['env_steps']:,} env steps ({t['total']:.1f} s)"),
                     dev(r), r))
      elif r.get("bench") == "smokes":
        for name, t in r["summary"].items():
          script, level = name.rsplit(" ", 1)
          lo, hi = f"{t['wall_s_min']:.0f}", f"{t['wall_s_max']:.0f}"
          rows.append(("`--smoke` (a CPU check; aim: about a minute)", f"experiments/{script}.py, XLA {level}",
                       f"{lo if lo == hi else f'{lo}-{hi}'} s wall", dev(r), r))
      elif "p99_us" in r:
        sizes = ", ".join(f"{f} {b / 1024:.0f} KiB" for f, b in r["files_bytes"].items())
        rows.append(("deploy.Controller.step latency (numpy + onnxruntime, one thread)",
                     f"{r['scene']} / {r['modality']}{' + online encoder' if r['encoder'] else ''}, {r['steps']:,} "
                     f"steps ({sizes})", f"p50 {r['p50_us']:.0f} us, p99 {r['p99_us']:.0f} us (target p99 <= 1 ms)",
                     dev(r), r))
      elif r.get("bench") == "online_encoder_cost":
        settings = r.get("settings") or [  # the earliest records' one-setting files
            {**{k: r["online"]["config"][k] for k in ("encoder_envs", "encoder_epochs", "encoder_minibatches")},
             "time_per_env_step_ratio_online_over_ground_truth": r["time_per_env_step_ratio_online_over_ground_truth"]}]
        for row in settings:
          explore = f" + {row['encoder_explore_envs']} explorer envs" if row.get("encoder_explore_envs") else ""
          rows.append(("online encoder cost", f"{row['encoder_envs'] or 'all'} envs x {row['encoder_epochs']} epochs x "
                       f"{row['encoder_minibatches']} minibatches{explore}",
                       f"{row['time_per_env_step_ratio_online_over_ground_truth']:.3f}x the ground truth's time per "
                       "env step (target <= 1.5x)", dev(r["ground_truth"]), {**r, **row}))
  out = ["| benchmark | setting | result | card |", "| --- | --- | --- | --- |"]
  out += [f"| {b} | {setting} | {result} | {card} |" for b, setting, result, card in _distinct_labels(rows)]
  out += ["", "The paper: 91 env steps/s with images, 455 with vectors (MiniWorld, SB3, a 2-core CPU).", ""]
  return out


# What a benchmark measured, not how it was set up: left out when telling apart rows of one label.
_RESULT_KEYS = ("steps_per_s", "env_steps_per_s", "frames_per_s", "compile_s", "seconds", "time", "flop", "wall",
                "fraction", "ratio", "median", "repeats_s", "host", "summary", "rows", "ground_truth", "online")


def _settings_of(rec: dict) -> dict:
  """A record's settings, one level of nesting flattened (config.num_envs, versions.jax), results left out."""
  out = {}
  for k, v in rec.items():
    if any(r in k for r in _RESULT_KEYS):
      continue
    if isinstance(v, dict):
      out.update({f"{k}.{kk}": vv for kk, vv in v.items() if not isinstance(vv, (dict, list))
                  and not any(r in kk for r in _RESULT_KEYS)})
    elif not isinstance(v, list):
      out[k] = v
  return out


def _distinct_labels(rows: list[tuple]) -> list[tuple]:
  """(benchmark, setting, result, card) rows where rows of one (benchmark, setting, card) label also name the
  settings their records differ in (another version of jax, the sensors, a flag), so no two rows share a label."""
  groups: dict[tuple, list[int]] = {}
  for i, (b, setting, _, card, _) in enumerate(rows):
    groups.setdefault((b, setting, card), []).append(i)
  out = [list(r[:4]) for r in rows]
  for members in groups.values():
    if len(members) < 2:
      continue
    settings = [_settings_of(rows[i][4]) for i in members]
    # Settings every record of the group has and that differ (a field a record predates says nothing).
    keys = sorted({k for s in settings for k in s if k != "_file" and all(x.get(k) is not None for x in settings)
                   and len({repr(x.get(k)) for x in settings}) > 1})
    for i, s in zip(members, settings):
      what = ", ".join(f"{k.removeprefix('config.')} {s.get(k)}" for k in keys) if keys else f"`{s['_file']}`"
      out[i][1] = f"{out[i][1]} ({what})"
  return [tuple(r) for r in out]


def _ci(d: dict) -> str:
  lo, hi = d["ci95"]
  return "n/a" if d["mean"] is None else f"{_pct(d['mean'])} [{_pct(lo)}, {_pct(hi)}]"


def section_profiles(results: Path) -> list[str]:
  """Where a training call's GPU time goes (tools/profile_train.py's trace summaries) and what XLA:GPU options did
  to compile time and speed (tools/xla_flags_rounds.py's alternated runs, the defaults as `base`)."""
  out = []
  for path in sorted(results.glob("profile_train_*.json")):
    r = json.loads(path.read_text())
    if "kernels_per_iteration" not in r:
      continue
    c, t = r["config"], r["device_trace"]
    small = next((b for b in t.get("by_length", []) if b["from_us"] == 0), None)
    top = t["by_name"][0] if t.get("by_name") else None
    out.append(f"- {r['device']}, {r['scene']} / {r['modality']}, one seed at {c['num_envs']:,} envs x "
               f"{c['rollout_length']} steps (`{path.name}`): {r['env_steps_per_s']:,.0f} env steps/s under the "
               f"profiler; {r['kernels_per_iteration']:,.0f} kernels an iteration, {r['mean_kernel_us']:.1f} us each "
               f"on average; the device busy {r['device_busy_fraction']:.0%} of the wall time"
               + (f"; kernels under {small['to_us']} us: {small['kernels'] / t['kernels']:.0%} of them, "
                  f"{small['seconds'] * 1e6 / t['busy_us']:.0%} of the busy time" if small else "")
               + (f"; the longest in all, `{top['name'][:40]}`, {top['seconds'] * 1e6 / t['busy_us']:.0%} of it "
                  f"({top['mean_us']:,.0f} us a launch)" if top else "") + ".")
  for path in sorted(results.glob("xla_gpu_flags_*.json")):
    r = json.loads(path.read_text())
    bench = r["what"].split("python -m eden_jax.bench ", 1)[-1]
    cells = []
    for name, v in r["summary"].items():
      med = lambda k: sorted(v[k])[len(v[k]) // 2] if v.get(k) else None
      got = [f"compile {med('compile_s'):.1f} s" if med("compile_s") is not None else "",
             f"{med('env_steps_per_s'):,.0f} env steps/s" if med("env_steps_per_s") is not None else "",
             f"{med('total_s'):.1f} s in all" if med("total_s") is not None else ""]
      solved = [x["record"]["env_steps"] for x in r["runs"] if x["set"] == name and "env_steps" in x["record"]]
      if solved:  # a cold solve's seconds include how long its seed took to learn, which the options change
        got.append("solved after " + ", ".join(f"{e / 1e6:.2f} M" for e in solved) + " env steps")
      cells.append(f"{name} (`{v['xla_flags'] or 'the defaults'}`, {v['runs']} run(s)): "
                   + ", ".join(g for g in got if g))
    c = next((x["record"]["config"] for x in r["runs"] if "config" in x["record"]), None)
    size = f" at {c['num_envs']:,} envs x {c['rollout_length']} steps" if c else ""
    out.append(f"- XLA:GPU options on the {r['device']}, `bench {bench}`{size} (`{path.name}`, "
               f"{len(r['runs'])} of {r.get('planned_runs', len(r['runs']))} planned runs): " + "; ".join(cells) + ".")
  for path in sorted(results.glob("render_layout_*.json")):
    r = json.loads(path.read_text())
    same = r["same_result"]
    where = _record_machine(r)
    out.append(f"- The camera's per-pixel argmin over its {r['boxes']} boxes, laid out two ways on the {where} "
               f"(`{path.name}`, {r['scene']}, {r['num_envs']:,} envs): "
               + ", ".join(f"{k} {v:,.0f} frames/s" for k, v in r["median_frames_per_s"].items())
               + f"; the ids differ at {same['ids_differ']} pixels of {same['poses']:,} poses.")
  return (out + [""]) if out else ["No profile yet (`tools/profile_train.py`).", ""]


def section_control_period(results: Path) -> list[str]:
  """`python -m eden_jax.bench control-period`'s records: the physics tier's cost and stability per control
  period x physics timestep (random accelerations in office_complex)."""
  out = []
  for path in sorted(results.glob("bench_control_period_*.json")):
    rec = json.loads(path.read_text())
    dev = rec["device"] if rec["platform"] != "cpu" else f"{rec['cpu_count']}-core {rec.get('cpu_model', 'CPU')}"
    out += [f"The physics tier per control period (`{path.name}`, {dev}; {rec['num_envs']} envs, "
            f"{rec['scan_steps']} steps, {rec['actions']}):", "",
            "| control period | physics timestep (substeps) | env steps/s | non-finite | outside the arena | "
            "collisions a step | speed shortfall in free space |", "| --- | --- | --- | --- | --- | --- | --- |"]
    out += [f"| {r['control_period_s']:g} s | {r['physics_timestep_s']:g} s ({r['substeps']}) | "
            f"{r['env_steps_per_s']:,.0f} | {r['nonfinite_fraction']:.2%} | {r['outside_arena_fraction']:.2%} | "
            f"{r['collisions_per_step']:.3f} | {r['mean_speed_shortfall_free']:.3f} |" for r in rec["rows"]]
    out.append("")
  return out


def _reading(r: dict) -> str:
  bits = []
  if "position_encoding" in r:
    bits.append(f"position {r['position_encoding']}")
  if "control_period_s" in r:
    bits.append(f"{r['control_period_s']:g} s a step" + (f", physics dt {r['physics_timestep_s']:g} s"
                                                            if r.get("physics_timestep_s") else ""))
  return "; ".join(bits) or "-"


def _steps(x) -> str:
  return "not reached" if x is None else f"{x / 1e6:.2f} M"


def section_paper_budget(results: Path) -> list[str]:
  """experiments/paper_budget.py's records (paper_budget_<card>.json): Fig. 3 at --preset paper and 1 M steps."""
  out = []
  paths = sorted(results.glob("paper_budget_*.json"))
  recs = [json.loads(path.read_text()) for path in paths]
  out += _office_inputs(recs)
  for path, rec in zip(paths, recs):
    dev = rec["device"]
    out += [f"From `{path.name}` ({dev}; figures `paper_budget_bars_{dev}.png`, `paper_budget_curves_{dev}.png`). "
            f"Every row: `--preset paper`, {rec['rows'][0]['env_steps_per_seed']:,} env steps a seed, "
            f"{len(rec['rows'][0]['seeds'])} seeds in one program, {rec['rows'][0]['episodes_per_seed']:,} test "
            "episodes a seed (deterministic policy). Interval: " + rec["interval"] + ".", "",
            "| row | reading | policy, envs x rollout, gamma, max steps | test success, mean over seeds [95 % Student t across seeds, clipped to 0-100 %] | normalized steps | SPL | "
            "steps to 95 % training success (median over seeds) | paper | verdict |",
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rec["rows"]:
      t = r["test"]
      ns, spl = t["normalized_steps"]["mean"], t["spl"]["mean"]
      reached = sum(v is not None for v in r["steps_to_95_train_success"]["per_seed"])
      out.append(f"| {r['row']} | {_reading(r)} | {r['policy']}{' + physics' if r['physics'] else ''}, "
                 f"{r['num_envs']} x {r['rollout_length']}, {r['gamma']}, {r['max_steps'] or 'scene'} | "
                 f"{_ci(t['success_rate'])} | {'n/a' if ns is None else f'{ns:.2f}'} | "
                 f"{'n/a' if spl is None else f'{spl:.3f}'} | "
                 f"{_steps(r['steps_to_95_train_success']['median'])} ({reached} of {len(r['seeds'])} seeds reach it) | "
                 f"{r['paper'] or '-'} | {r['verdict']} |")
    out.append("")
    out += _readings_evidence(rec["rows"], dev)
    out += _defaults_and_differences(rec["rows"], dev)
  finished = {r["row"] for rec in recs for r in rec["rows"]}
  # A row is owed until it finishes on some card (rows went to whichever card a session got).
  order = recs[0]["order"] if recs else []  # every row of paper_budget.py, in its order (collect writes it)
  missing = [k for k in order if k not in finished]
  if missing:
    out += [f"Rows not run yet on any card: {', '.join(missing)}.", ""]
    out += _physics_rows_cost(results, [k for k in missing if k.startswith("office_") and "kinematic" not in k])
  for cut in sorted(results.glob("progress_paper_budget_*.json")):
    # Rows a GPU session's time cut: how far they got and how fast, the reason they are owed (not those that
    # have finished since, on any card: the finished record supersedes the partial one).
    c = json.loads(cut.read_text())
    c["rows"] = {k: v for k, v in c["rows"].items() if k not in finished}
    if not c["rows"]:
      continue
    by_note: dict[str, list] = {}  # rows grouped by how they ran (one session's processes sharing the card)
    for k, v in c["rows"].items():
      by_note.setdefault(v["ran"], []).append((k, v))
    for note, rows in by_note.items():
      out += [f"Rows cut by the session's time on {c['device']} (`{cut.name}`; {c['what'].split(': ', 1)[0]}): "
              + "; ".join(f"{k} {v['steps_reached_per_seed'] / 1e6:.2f} M of {v['of'] / 1e6:.2f} M at "
                          f"{v['env_steps_per_s_per_seed']:,.0f} env steps/s a seed"
                          + (f", training success (mean over seeds) {v['train_success_rate_at_last_point']:.0%} at "
                             "the last log point" if v.get("train_success_rate_at_last_point") is not None else "")
                          for k, v in rows) + f". {note}.", ""]
  out += section_control_period(results)
  if not out:
    out = ["Not run yet (`experiments/paper_budget.py`).", ""]
  return out


# A GPU session's training minutes for one row: 30 minutes of device time less the machine's start and each call's
# imports, compile and test (~3 min in all, measured on an H200: start ~190 s, compile 51 s a call).
SESSION_TRAIN_MIN = 27


def _physics_rows_cost(results: Path, rows: list[str]) -> list[str]:
  """What the owed physics-tier office rows cost at the fastest rate `bench recurrent --physics` measured alone on a
  machine: minutes of training a row (1 M env steps a seed, its seeds in one program) per control period."""
  if not rows:
    return []
  timed: dict[float, tuple] = {}  # control period -> (env steps/s a seed, machine, file, physics timestep, seeds)
  for path in sorted(results.glob("bench_recurrent_*.json")):
    r = json.loads(path.read_text())
    c = r.get("config", {})
    if c.get("physics") and r.get("num_seeds", 1) > 1:
      best = max(u["env_steps_per_s_per_seed"] for u in r["unrolls"])
      if best > timed.get(c["control_period"], (0,))[0]:  # the fastest machine's rate decides what is feasible
        where = _record_machine(r)
        timed[c["control_period"]] = (best, where, path.name, c["physics_timestep"], r["num_seeds"])
  parts = []
  for period, label in ((1.0, "-1s"), (0.05, "")):
    these = [k for k in rows if k.endswith("-1s") == bool(label)]
    if not these:
      continue
    if period in timed:
      rate, dev, name, dt, seeds = timed[period]
      minutes = 1e6 / rate / 60
      fits = (f"within one session's ~{SESSION_TRAIN_MIN} min of training (its calls resumed on the warm machine): "
              "one row a session") if minutes <= SESSION_TRAIN_MIN else \
          f"more than one session's ~{SESSION_TRAIN_MIN} min of training: not under these limits"
      parts.append(f"{len(these)} at {period:g} s a step: {rate:,.0f} env steps/s a seed alone on the {dev} ({seeds} "
                   f"seeds, physics timestep {dt:g} s; `{name}`), so about {minutes:.0f} min of training a row, {fits}")
    else:
      parts.append(f"{len(these)} at {period:g} s a step: not timed alone yet")
  return ["The physics-tier office rows still owed: " + "; ".join(parts) + ". A GPU session holds a card for 30 "
          "minutes, and a row's checkpoint (its seeds' recurrent networks and Adam moments, 32 MB for 5 seeds of a vector "
          "row) "
          "does not fit beside the wheels in what one session can carry to the next, so a row longer than one "
          f"session's training (about {SESSION_TRAIN_MIN} min) cannot be finished under these limits.", ""]


def _office_inputs(recs: list[dict]) -> list[str]:
  """The offices' modality comparison at the paper's budget, gathered over the cards its rows ran on: every input on
  the kinematic tier at 1 s a step (the paper's recurrent PPO with LiDAR), the paper's claim per cell."""
  by = {r["row"]: (r, rec["device"]) for rec in recs for r in rec["rows"]}
  inputs = ("grid", "position", "position-heading", "detector", "image")
  offices = ("office_open", "office_complex")
  if not any(f"{o}-{m}-kinematic-1s" in by for o in offices for m in inputs):
    return []
  out = ["**The offices' inputs side by side** (the kinematic tier at 1 s a step, `--preset paper`, 1 M env steps "
         "and 5 seeds a row; test success, mean over seeds [95 % Student t across seeds]; the card each row ran on):",
         "", "| input | " + " | ".join(offices) + " |", "| --- | " + " | ".join("---" for _ in offices) + " |"]
  for m in inputs:
    cells = []
    for o in offices:
      hit = by.get(f"{o}-{m}-kinematic-1s")
      cells.append("owed" if hit is None else
                   f"{_ci(hit[0]['test']['success_rate'])} ({hit[1]}); the paper: {hit[0]['paper'] or '-'}")
    out.append(f"| {m} | " + " | ".join(cells) + " |")
  return out + [""]


# What is known of a row's difference from the paper beyond its numbers (only shown where the row exists).
_DIFFERENCE_NOTES = {
    "complex_room-detector": "our detector is ideal (it reports the goal box whenever it is in view, no YOLO "
                             "misses): its successes are the near starts (about 100 % within 2 m of the goal, 0 % "
                             "beyond 8 m in its success by shortest-path band), not the way round the wall",
    "complex_room-grid": "one seed in five stays in the goal's room (its success by shortest-path band falls to 0 "
                         "beyond 8 m); the paper does not say how many seeds its figure has",
    "open_room-position": "the appendix reading learns the open room, more slowly than the other inputs (median "
                          "steps to 95 % training success in the sample-efficiency table)",
    "office_open-grid-kinematic-1s": "the mean is a rounding below the verdict's 99 %, and 95 % training success "
                                     "comes within the first few percent of the budget",
    "office_complex-grid-kinematic": "the kinematic tier, 0.05 s a step: the successes are the near starts; at 6 "
                                     "envs x 1 M steps the recurrent policy does not find the way round the walls",
    "office_complex-grid-kinematic-1s": "the kinematic tier, 1 s a step: the near starts and some of the far ones; "
                                        "one seed of five finds the way round the walls, the others do not; the PPO sweeps "
                                        "below try 16 learning-rate x discount settings at both periods",
    "office_open-position-kinematic-1s": "the mean is 0.1 points below the verdict's 99 %, and every seed passes "
                                         "95 % training success within the first 3 % of the budget",
    "office_complex-position-kinematic-1s": "three seeds of five fail as the paper's position baseline does "
                                            "(20-23 %, their successes the near starts), one succeeds from 47 % of "
                                            "its starts and one finds the way round the walls (92 %): those two "
                                            "lift the mean over the verdict's 20 % line for a failing input",
    "office_complex-position-heading-kinematic-1s": "the heading reading: three seeds of five pass 94 %. As in "
                                                    "complex_room, [x, y, sin, cos of the heading] learns what the "
                                                    "paper says its position baseline does not, and the appendix "
                                                    "reading (the default) fails as the paper says",
    "office_complex-detector-kinematic-1s": "all five seeds agree (19-23 %): as in complex_room, the ideal "
                                            "detector's successes are the near starts (98 % within 2 m, none "
                                            "beyond 6 m by shortest-path band), LiDAR and the recurrent policy "
                                            "notwithstanding; the paper's YOLO agent converged in Gazebo, on the "
                                            "physics tier, whose rows are owed",
    "office_complex-image-kinematic-1s": "all five seeds agree (20-24 %): the camera's successes are the near "
                                         "starts (99.8 % within 2 m, 0.4 % at 4-6 m and none beyond, by shortest-path band), as "
                                         "the detector's and the grid code's at 0.05 s; the paper's image agent "
                                         "trained in Gazebo, on the physics tier, whose rows are owed",
}


def _defaults_and_differences(rows: list[dict], dev: str) -> list[str]:
  """Why the defaults of the two readings are what they are, and every row that does not reproduce the paper."""
  by = {r["row"]: r for r in rows}
  out = []
  a, h = by.get("complex_room-position"), by.get("complex_room-position-heading")
  if a and h and a.get("position_encoding") == "appendix":
    out += [f"**Default readings.** The position modality defaults to the appendix reading "
            f"(`--position-encoding appendix`): at the paper's budget it fails complex_room "
            f"({_ci(a['test']['success_rate'])}) as the paper's position baseline does (\"0 successful episodes\"), "
            f"while the heading reading solves it ({_ci(h['test']['success_rate'])}), so the paper's experiments "
            "match the appendix's definition. Position records written before the setting are the heading "
            "reading, as are the full-budget runs above."]
  pairs = [(by[f"{s}-grid-kinematic"], by[f"{s}-grid-kinematic-1s"]) for s in ("office_open", "office_complex")
           if f"{s}-grid-kinematic" in by and f"{s}-grid-kinematic-1s" in by]
  if pairs:
    def said_one(a, b):
      fast, slow = b["steps_to_95_train_success"]["median"], a["steps_to_95_train_success"]["median"]
      steps = ("" if fast is None and slow is None else
               f" (median env steps to 95 % training success {_steps(fast)} against {_steps(slow)})")
      return f"{a['scene']} {_ci(b['test']['success_rate'])} at 1 s against {_ci(a['test']['success_rate'])} at 0.05 s{steps}"

    said = "; ".join(said_one(a, b) for a, b in pairs)
    better = all(b["test"]["success_rate"]["mean"] > a["test"]["success_rate"]["mean"] for a, b in pairs)
    verdict = "learns every office it was run in better at 1 s" if better else "does not learn every office better at 1 s"
    out += ["**The office step.** The paper preset steps the offices one simulated second at a time "
            "(`--control-period 1`, the physics tier's Twist held over 20 MJX steps of 0.05 s): on the kinematic "
            f"tier, the paper's recurrent PPO at its budget {verdict}: {said}. The two "
            "sentences of the paper agree on this reading, the appendix's step of \"approximately one simulated "
            "second within Gazebo\" and the training section's \"step size of 0.05 sim_seconds\" as Gazebo's "
            "physics step. The fast and budget presets keep 0.05 s a step, at which their discounts (0.998, 0.995) "
            "were chosen and the full-budget office results above measured; `--control-period` sets either."]
  elif not [r for r in rows if r["scene"].startswith("office") and r.get("control_period_s")]:
    out += ["The office control period stays at 0.05 s a step until the office rows (both periods) are run: "
            "no evidence yet chooses between the readings."]
  out.append("")
  diff = [r for r in rows if r.get("verdict") != "reproduces"]
  if diff:
    out += [f"**Where the rows differ from the paper** ({dev}):", ""]
    for r in diff:
      per = ", ".join(_pct(x) for x in r["test"]["per_seed_success"])
      note = _DIFFERENCE_NOTES.get(r["row"])
      bands = ", ".join(_band(b) for b in r["test"].get("success_by_shortest_path") or [] if b["episodes"])
      out.append(f"- {r['row']} ({r['verdict']}): {_ci(r['test']['success_rate'])} (per seed {per}); the paper: "
                 f"{r['paper'] or '-'}" + (f". {note[0].upper() + note[1:]}." if note else ".")
                 + (f" By shortest path: {bands}." if bands else ""))
    out.append("")
  return out


def _readings_evidence(rows: list[dict], dev: str) -> list[str]:
  """Each ambiguous definition's two readings side by side, per scene, with the paper's claim for the cell."""
  by = {r["row"]: r for r in rows}
  out = []
  for scene in SCENARIOS:
    a, b = by.get(f"{scene}-position-heading"), by.get(f"{scene}-position")
    if a and b and b.get("position_encoding") == "appendix":
      out.append(f"- {scene}, position: heading {_ci(a['test']['success_rate'])}, appendix "
                 f"{_ci(b['test']['success_rate'])}; the paper: {a['paper'] or '-'}.")
  for scene in ("office_open", "office_complex"):
    a, b = by.get(f"{scene}-position-heading-kinematic-1s"), by.get(f"{scene}-position-kinematic-1s")
    if a and b:
      out.append(f"- {scene}, position (kinematic, 1 s a step): heading {_ci(a['test']['success_rate'])}, appendix "
                 f"{_ci(b['test']['success_rate'])}; the paper: {b['paper'] or '-'}.")
    for m in (*MODALITIES, "grid-kinematic"):
      a, b = by.get(f"{scene}-{m}"), by.get(f"{scene}-{m}-1s")
      if a and b:
        out.append(f"- {scene}, {m}: 0.05 s a step {_ci(a['test']['success_rate'])}, 1 s a step "
                   f"{_ci(b['test']['success_rate'])}; the paper: {a['paper'] or '-'}.")
  return ([f"The two readings of each ambiguous definition ({dev}):", "", *out, ""] if out else [])


def _calls(rec: dict) -> str:
  calls = rec.get("calls_wall_seconds") or []
  return f" over {len(calls)} calls" if len(calls) > 1 else ""


def section_sweeps(results: Path) -> list[str]:
  """The sweeps' records (sweep_<name>_<card>.json, python -m eden_jax.sweep)."""
  out = []
  records = [(path, json.loads(path.read_text())) for path in sorted(results.glob("sweep_*.json"))]
  for path, rec in records:
    rows = rec["settings"]
    n = len(rows)
    seeds = len(rows[0]["seeds"]) if rows else 0
    above = _passing(rows)
    out += [f"`{path.name}` ({rec['device']}): {rec['spec'].get('name', '')}: {n} settings x {seeds} seeds, "
            f"{rec['base_config']['total_steps']:,} env steps a seed, in {rec['groups']} program(s), "
            f"{rec['wall_seconds']:.0f} s{_calls(rec)}. Varied: {', '.join(rec['spec'].get('grid', {}))}."
            + ("" if rec["complete"] else " **Incomplete** (cut by a time limit).")
            + (f" {rec['notes']}" if rec.get("notes") else ""), ""]
    if rec.get("best"):
      b = rec["best"]
      out += [f"Best by the held-out selection starts: setting {b['index']} {json.dumps(b['overrides'])}: selection "
              f"success {_pct(b['selection_success_mean'])}, test success {_pct(b['test_success_mean'])} (mean over "
              f"seeds). Settings whose mean test success passes the paper's 94 %: {len(above)} of {n}.", ""]
    top = sorted(rows, key=lambda r: -(r["test"]["success_rate_mean"] or 0))[:5]
    out += ["| setting | selection success | test success (per seed) | final training success |",
            "| --- | --- | --- | --- |"]
    out += [f"| {json.dumps(r['overrides'])} | {_pct(r['selection']['success_rate_mean'])} | "
            f"{_pct(r['test']['success_rate_mean'])} ({', '.join(_pct(s['success_rate']) for s in r['test']['per_seed'])}) | "
            f"{_pct(r['final_train_success_mean'])} |" for r in top]
    out.append("")
  if not out:
    out = ["No sweep record yet (`python -m eden_jax.sweep experiments/sweeps/<file>.json`).", ""]
  return out + _sweep_answer([rec for _, rec in records])


def _preset(rec: dict):
  """The TrainConfig a sweep record's base stands for (its preset with the base's own fields)."""
  from eden_jax.ppo.config import preset

  base = dict(rec["spec"]["base"])
  return preset(base.pop("preset", "fast"), rec["platform"] if rec["platform"] == "cpu" else "gpu", **base)


def _passing(rows: list[dict]) -> list[dict]:
  """A sweep's settings whose mean test success passes the paper's > 94 %, best first."""
  return sorted((r for r in rows if (r["test"]["success_rate_mean"] or 0) > 0.94),
                key=lambda r: -r["test"]["success_rate_mean"])


def _sweep_answer(records: list[dict]) -> list[str]:
  """The sweeps' answer to the question they were run for: does any PPO setting pass the paper's > 94 % within the
  base's budget, per control period; with the base's own setting (the paper preset's numbers) beside it."""
  lines = []
  for rec in records:
    if not rec["complete"]:
      continue
    base, rows = rec["base_config"], rec["settings"]
    passing = _passing(rows)
    ppo = _preset(rec).ppo  # the base's own numbers (the record's base_config is its first setting's)
    own = [r for r in rows if all(getattr(ppo, k) == v for k, v in r["hparams"].items())]
    what = (f"{base['scene']}, {base['modality']}, {'physics' if base['physics'] else 'kinematic'} tier, "
            f"{base['control_period'] or 0.05:g} s a step, {base['total_steps']:,} env steps a seed")
    answer = (f"**yes**, {len(passing)} of {len(rows)} settings: " + "; ".join(
        f"{json.dumps(r['overrides'])} {_pct(r['test']['success_rate_mean'])} (per seed "
        f"{', '.join(_pct(x['success_rate']) for x in r['test']['per_seed'])})" for r in passing)
              if passing else f"**no**; the best test success is "
              f"{_pct(max(r['test']['success_rate_mean'] or 0 for r in rows))}")
    mine = (f" The preset's own setting (learning rate {own[0]['hparams']['learning_rate']:g}, gamma "
            f"{own[0]['hparams']['gamma']:g}): {_pct(own[0]['test']['success_rate_mean'])}." if own else "")
    lines.append(f"- {what}: {answer}.{mine}")
  if not lines:
    return []
  return ["**Does any PPO setting reach the paper's > 94 % (mean test success over seeds)?**", "", *lines, ""]


def section_sample_efficiency(results: Path) -> list[str]:
  """Env steps to 95 % training success per scene x modality, at the paper's budget and at the full one."""
  rows = []
  for path in sorted(results.glob("paper_budget_*.json")):
    rec = json.loads(path.read_text())
    for r in rec["rows"]:
      rows.append((r["row"], "paper preset, 1 M", rec["device"], r["steps_to_95_train_success"]["per_seed"]))
  for path in sorted(results.glob("modalities_*.json")):
    rec = json.loads(path.read_text())
    if rec.get("smoke"):
      continue
    for r in rec["runs"]:
      per = []
      for k in range(rec["seeds"]):
        hit = [s for s, row in zip(r["curves"]["step"], r["curves"]["success"]) if row[k] is not None and row[k] >= 0.95]
        per.append(hit[0] if hit else None)
      rows.append((f"{r['scene']}-{r['modality']}", f"full budget, {r['env_steps_per_seed'] / 1e6:g} M",
                   rec["device"], per))
  if not rows:
    return ["No curves yet.", ""]
  out = ["Env steps per seed to the first log point at >= 95 % training success (paper preset: over >= 20 ended "
         "episodes); the median over seeds counts a seed that never got there as later than any that did. The full "
         "budget's runs log every 20 x 4,096 x 32 steps (2.6 M) or so, so their figure is coarse.", "",
         "| pair | setting | card | median | per seed |", "| --- | --- | --- | --- | --- |"]
  import math

  for name, setting, dev, per in sorted(rows):
    x = sorted(math.inf if v is None else v for v in per)
    m = x[len(x) // 2] if len(x) % 2 else 0.5 * (x[len(x) // 2 - 1] + x[len(x) // 2])
    out.append(f"| {name} | {setting} | {_machine(dev)} | {_steps(None if not math.isfinite(m) else m)} | "
               f"{', '.join(_steps(v) for v in per)} |")
  return out + [""]


def section_sb3(results: Path) -> list[str]:
  """experiments/sb3_vs_eden_jax.py's records: SB3's PPO and eden_jax's on eden_jax's env, the same settings."""
  out = ["| scene | env steps each | library | env steps/s (training) | test success [Wilson 95 %] | machine |",
         "| --- | --- | --- | --- | --- | --- |"]
  for path in sorted(results.glob("sb3_vs_eden_jax_*.json")):
    rec = json.loads(path.read_text())
    dev = _machine(rec["device"], rec.get("cpu_model"))
    for name, key in (("eden_jax PPO", "eden_jax"), (f"SB3 {rec['sb3'].get('version', '')} PPO (torch "
                                                     f"{rec['sb3'].get('torch', '?')})", "sb3")):
      r = rec[key]
      t = r["test"]
      lo, hi = t["ci95_wilson"]
      out.append(f"| {rec['scene']} / {rec['modality']} | {rec['steps']:,} | {name} | {r['env_steps_per_s']:,.0f} | "
                 f"{_pct(t['success_rate'])} [{_pct(lo)}, {_pct(hi)}] of {t['episodes']:,} | {dev} |")
  if len(out) == 2:
    return ["No record yet: `python experiments/sb3_vs_eden_jax.py` (needs `pip install -e '.[sb3]'`).", ""]
  return out + ["", "Both with the paper's PPO settings (`--preset paper`, one seed) and the paper's shared "
                "128-128-128-64 GELU trunk; SB3 through `eden_jax.gym.VectorNavEnv` and the script's VecEnv adapter, "
                "with VecNormalize for the observations and its diagonal Gaussian (eden_jax: a tanh-squashed one). "
                "Test: the first episode of each of 1,000 envs from one seed, deterministic actions, the same for "
                "both. Both step the same jitted env, so the speed ratio is the trainers': at the paper's 10 envs and "
                "10 epochs, PPO's update is most of an iteration.", ""]


def section_sb3_miniworld(results: Path) -> list[str]:
  """tools/sb3_miniworld.py's records: the original stack (SB3 training in MiniWorld) and eden_jax's fast preset,
  one after the other in one run."""
  out = ["| stack | setting | env steps/s (training) | machine |", "| --- | --- | --- | --- |"]
  ratios, sb3_rates = [], []
  for path in sorted(results.glob("sb3_miniworld_*.json")):
    rec = json.loads(path.read_text())
    e = rec["eden_jax"]
    machine = _record_machine(e)
    s = rec["sb3_miniworld"]
    v = s["versions"]
    out.append(f"| SB3 {v['stable_baselines3']} + MiniWorld {v['miniworld']} (torch {v['torch']}) | complex_room / grid, "
               f"paper PPO, {s['num_envs']} envs ({s['vec_env']} VecEnv), camera frame every step | "
               f"{s['env_steps_per_s']:,.0f} | {machine} |")
    if "sb3_miniworld_no_render" in rec:
      out.append(f"| the same without MiniWorld's camera frame | (not what MiniWorld's step does) | "
                 f"{rec['sb3_miniworld_no_render']['env_steps_per_s']:,.0f} | {machine} |")
    out.append(f"| eden_jax | complex_room / grid, fast preset, {e['num_envs']} envs, one seed | "
               f"{e['env_steps_per_s']:,.0f} (compile {e['compile_s']:.1f} s apart) | {machine} |")
    pairs = rec.get("pairs", [rec])
    sb3_rates += [p["sb3_miniworld"]["env_steps_per_s"] for p in pairs]
    if len(pairs) > 1:
      each = ", ".join(f"{p['ratio']:.0f}x ({p['eden_jax']['env_steps_per_s'] / 1e3:.1f} k / "
                       f"{p['sb3_miniworld']['env_steps_per_s']:.0f})" for p in pairs)
      ratios.append(f"{rec['ratio']:.0f}x on the {machine}, the median of {len(pairs)} pairs measured in turn (the "
                    f"rows above are its median pair; each pair, eden_jax k env steps/s / SB3's: {each})")
    else:
      ratios.append(f"{rec['ratio']:.0f}x on the {machine}")
  if len(out) == 2:
    return ["No record yet: `python tools/sb3_miniworld.py` (needs `pip install -e '.[miniworld]'`).", ""]
  return out + ["", f"eden_jax's fast preset over SB3 + MiniWorld, measured one after the other in one run: "
                f"{'; '.join(ratios)} (the aim: 100x). The MiniWorld env is complex_room rebuilt from "
                "MiniWorld's rooms and portals, with the paper's motion scheme, rewards and 400-step episodes and the "
                "ground-truth grid observation; MiniWorld renders its 80x60 camera frame every step (llvmpipe on "
                "EGL here). Timings on this shared 2-core machine drift by tens of percent from minute to minute, and "
                "the machine behind it changes between sessions: SB3 + MiniWorld measured "
                f"{min(sb3_rates):,.0f}-{max(sb3_rates):,.0f} env steps/s over these records, a spread that moves the "
                "ratio more than eden_jax's own.", ""]


def _zs_input(r: dict) -> str:
  """A zero-shot row's input, policy and reward: the modality, + LiDAR, (recurrent), + progress reward."""
  return (r["modality"] + (" + LiDAR" if r.get("lidar") else "") +
          (" (recurrent)" if r.get("policy") == "recurrent" else "") +
          (f", progress reward {r['progress_reward']:g}/m" if r.get("progress_reward") else ""))


def _zero_shot_bands(rows: list[tuple[dict, dict]]) -> list[str]:
  """Held-out success by the shortest path's length, the episodes of every seed pooled, for the GPU rows."""
  rows = [(r, rec) for r, rec in rows if not rec["device"].startswith("cpu") and r["per_seed"][0].get("success_by_shortest_path")]
  if not rows:
    return []
  edges = [tuple(b["shortest_path_m"]) for b in rows[0][0]["per_seed"][0]["success_by_shortest_path"]]
  out = ["Held-out success by the length of the shortest path from the start into the goal disc (episodes of every "
         "seed pooled):", "",
         "| floorplans | modality | env steps a seed | " + " | ".join(_span(lo, hi) for lo, hi in edges) + " | machine |",
         "| --- | --- | --- | " + " | ".join("---" for _ in edges) + " | --- |"]
  for r, rec in rows:
    cells = []
    for i in range(len(edges)):
      n = sum(x["success_by_shortest_path"][i]["episodes"] for x in r["per_seed"])
      ok = sum(x["success_by_shortest_path"][i]["episodes"] * (x["success_by_shortest_path"][i]["success_rate"] or 0.0)
               for x in r["per_seed"])
      cells.append(f"{_pct(ok / n)} of {n:,}" if n else "-")
    out.append(f"| {r['floorplans']} | {_zs_input(r)} | {r['env_steps_per_seed'] / 1e6:.0f} M | {' | '.join(cells)} | "
               f"{_machine(rec['device'], rec.get('cpu_model'))} |")
  return out + ["", "The grid and position observations hold the agent's and the goal's codes, the heading and the "
                "velocity, and nothing of the walls: a reactive policy given them heads for the goal; training it longer "
                "(grid: 20 M, 100 M, 300 M steps) raises its success on paths under 4 m, and beyond 6 m it stays at "
                "about 0. The camera sees the walls and the doors (and the goal only in view), and it is the input that "
                "succeeds more often on the longer paths. A potential-based progress reward (`--progress-reward`, the "
                "observation unchanged), which pays each step's straight-line progress to the goal, raises the grid "
                "code's success at the same budget in the bands under 12 m (the rows above), most on the paths of 2-6 "
                "m, and beyond 6 m, where the way to the goal leads away from it, success stays low. Not run yet at a "
                "GPU's budget: the grid code with LiDAR (`--lidar`) and a recurrent policy (`--policy recurrent`), "
                "which can remember the walls it has met."]


def section_zero_shot(results: Path) -> list[str]:
  """experiments/zero_shot.py's records: success on held-out procedural layouts (smoke records left out)."""
  out = ["| floorplans (held out) | modality | env steps a seed | seeds | held-out success, mean [Student-t 95 % over "
         "seeds] | SPL, mean [t 95 %] | per seed (1,000 episodes each unless said) | machine |",
         "| --- | --- | --- | --- | --- | --- | --- | --- |"]
  figures, bands = [], []
  for path in sorted(results.glob("zero_shot_*.json")):
    rec = json.loads(path.read_text())
    if rec.get("smoke"):
      continue
    for r in rec["rows"]:
      bands.append((r, rec))
      s, spl = r["success_over_seeds"], r["spl_over_seeds"]
      per = ", ".join(_pct(x["success_rate"]) + (f" of {x['episodes']}" if x["episodes"] != 1000 else "")
                      for x in r["per_seed"])
      plan = "drawn per episode (layouts)" if r["floorplans"] == "drawn" else f"{r['floorplans']} (goals)"
      out.append(f"| {plan} | {_zs_input(r)} | {r['env_steps_per_seed']:,} | {s['n']} | {_pct(s['mean'])} "
                 f"[{_pct(s['ci95'][0])}, {_pct(s['ci95'][1])}] | {spl['mean']:.3f} [{spl['ci95'][0]:.3f}, "
                 f"{spl['ci95'][1]:.3f}] | {per} | {_machine(rec['device'], rec.get('cpu_model'))} |")
      png = r.get("trajectories_png", f"zero_shot_{r['floorplans']}_{r['modality']}_{rec['device']}_trajectories.png")
      if (results / png).exists() and not any(png in f for f in figures):  # one figure per name (the last run's)
        figures.append(f"![{plan}, {_zs_input(r)}: held-out test episodes](results/{png})")
  if len(out) == 2:
    return ["No record yet: `python experiments/zero_shot.py` (`tools/gpu/zero_shot_gpu.sh` on a GPU).", ""]
  out += ["", *_zero_shot_bands(bands)]
  return out + ["", "Layouts: trained on `--scene procedural` (the layout options' defaults: arenas of 8-14 m, 2-6 "
                "rooms, doors of 1-1.6 m; a new layout every episode, even layout ids), tested on held-out layouts "
                "(odd ids, never trained on), one per episode. Goals: complex_room's floorplan with the start and "
                "the goal drawn per episode (`--layout-scene complex_room`), training goals on the even cells of a "
                "1 m checkerboard, test goals on the odd ones. Deterministic policy; the goal's grid code (grid) or "
                "position (position) in the observation; the detector and the camera (image: a blue cube on the floor) see "
                "it only in view.", "", *figures, ""]


def section_export(results: Path) -> list[str]:
  """tools/export_parity.py's records: the exported controller's actions against the JAX policy's."""
  out = ["| scene / modality | policy | online encoder | steps | largest action difference | ONNX files | machine |",
         "| --- | --- | --- | --- | --- | --- | --- |"]
  for path in sorted(results.glob("export_parity_*.json")):
    rec = json.loads(path.read_text())
    machine = _record_machine(rec)
    for r in rec["rows"]:
      files = ", ".join(f"{f} {b / 1024:.0f} KiB" for f, b in r["files_bytes"].items())
      out.append(f"| {r['scene']} / {r['modality']} ({r['tier']}) | {r['policy']} | {'yes' if r['encoder'] else 'no'} | "
                 f"{r['steps']:,} | {r['max_abs_action_difference']:.1e} | {files} | {machine} |")
  if len(out) == 2:
    return ["No record yet: `python tools/export_parity.py RUN_DIR ...`.", ""]
  out += ["", "`python -m eden_jax.export RUN_DIR` (jax2onnx) and `eden_jax.deploy.Controller` (numpy and "
          "onnxruntime), fed the recorded readings in a robot's units; the runs are tiny (parity does not "
          "depend on training). The controller's latency: the Speed section.", ""]
  loops = ["| run | env steps | largest action difference | episodes | controller's success | JAX policy's success "
           "[Wilson 95 %] | machine |", "| --- | --- | --- | --- | --- | --- | --- |"]
  for path in sorted(results.glob("export_closed_loop_*.json")):
    rec = json.loads(path.read_text())
    machine = _record_machine(rec)
    for r in rec["rows"]:
      c = r["closed_loop"]
      lo, hi = c["jax_success_ci95"]
      loops.append(f"| {r['scene']} / {r['modality']} | {r['env_steps_per_seed']:,} | "
                   f"{r['max_abs_action_difference']:.1e} | {c['episodes']} | {_pct(c['controller_success_rate'])} | "
                   f"{_pct(c['jax_success_rate'])} [{_pct(lo)}, {_pct(hi)}] | {machine} |")
  if len(loops) > 2:
    out += ["Closed loop (`tools/export_parity.py --closed-loop 200` on a trained run): the exported controller "
            "drives the env, the JAX policy the same episodes.", "", *loops, ""]
  return out


def build(results: Path) -> str:
  parts = ["# Report: eden_jax beside the paper", "",
           "Generated by `python experiments/report.py` from the files in `experiments/results/`; every number "
           "names the card it ran on. Do not edit by hand.", "",
           "## Modality comparison (paper Fig. 3)", "", *section_figures(results),
           "### Training runs committed so far", "", *section_ppo(results),
           "## At the paper's budget (paper Fig. 3 at --preset paper, 1 M env steps)", "",
           *section_paper_budget(results),
           "### Sample efficiency: env steps to 95 % training success", "", *section_sample_efficiency(results),
           "### PPO sweeps in one program (office_complex, 1 M env steps)", "", *section_sweeps(results),
           "## Grid-cell encoder (paper Fig. 4 and the encoder appendix)", "", *section_encoder(results),
           "## Beyond the paper: zero-shot navigation on procedural floorplans", "", *section_zero_shot(results),
           "## Export to a robot: ONNX parity with the JAX policy", "", *section_export(results),
           "## Model sizes (paper Table I)", "", *section_model_sizes(results),
           "## Speed", "", *section_speed(results),
           "### Where the time goes: profiles, XLA options, layouts", "", *section_profiles(results),
           "### Stable-Baselines3 on eden_jax's env, beside eden_jax's PPO", "", *section_sb3(results),
           "### The original stack: Stable-Baselines3 in MiniWorld, beside eden_jax", "",
           *section_sb3_miniworld(results)]
  return "\n".join(parts) + "\n"


# Scripts that moved since a record named them in its notes (the same scripts): the report gives today's paths.
MOVED = {"experiments/encoder_gpu.sh": "tools/gpu/encoder_gpu.sh",
         "experiments/paper_budget_gpu.sh": "tools/gpu/paper_budget_gpu.sh",
         "experiments/fig_gpu.sh": "tools/gpu/fig_gpu.sh", "experiments/office_gpu.sh": "tools/gpu/office_gpu.sh",
         "experiments/image_gpu.sh": "tools/gpu/image_gpu.sh", "experiments/render_gpu.sh": "tools/gpu/render_gpu.sh"}


def _current_paths(text: str) -> str:
  for old, new in MOVED.items():
    text = text.replace(old, new)
  return text


def main(argv=None) -> int:
  p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
  p.add_argument("--results", type=Path, default=Path("experiments/results"))
  p.add_argument("--out", type=Path, default=None, help="default: REPORT.md beside the results folder")
  p.add_argument("--smoke", action="store_true", help="CI: build from --results into --out (required)")
  args = p.parse_args(argv)
  if args.smoke and args.out is None:
    p.error("--smoke writes into a scratch file: give --out")
  if not args.results.is_dir():
    p.error(f"results folder {args.results} does not exist")
  out = args.out or args.results.parent / "REPORT.md"
  out.write_text(_current_paths(build(args.results)))
  print(f"wrote {out}")
  return 0


if __name__ == "__main__":
  sys.exit(main())
