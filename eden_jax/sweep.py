"""PPO settings x seeds in one compiled program: ``python -m eden_jax.sweep FILE [--out DIR]``.

A sweep file (JSON) names a base configuration, the seeds of each setting and the settings:

    {"base": {"preset": "paper", "scene": "office_complex", "modality": "grid", "total_steps": 1000000},
     "seeds": 3,
     "grid": {"learning_rate": [1e-4, 3e-4, 1e-3], "gamma": [0.99, 0.995], "clip_eps": [0.1, 0.2]},
     "settings": [{"epochs": 10}, {"epochs": 4}],
     "selection_episodes": 500, "test_episodes": 1000}

The settings are every combination of `grid` (a cartesian product) crossed with each entry of `settings`
(default: one empty entry). Each field is a TrainConfig field. Settings that differ only in learning rate,
entropy and value coefficients, gamma, GAE lambda or clip range (`eden_jax.ppo.hparams.SWEEPABLE`) train
side by side in one program, each setting x seed a member of its leading axis (the vmapped seeds of a
plain run); settings that differ in anything else (epochs, rollout length, env count, ...) form a group
of their own with its own program. Member (setting, seed k) starts from the key of seed `base.seed + k`, so a
setting's numbers are those of that setting trained alone with `--num-seeds`.

After training, each member is evaluated twice with the deterministic policy, from starts that training
never drew: `selection_episodes` starts from a selection stream, which picks the best setting (the highest
mean selection success over seeds, then the highest mean selection return), and `test_episodes` from the
test stream of `eden_jax.evaluation` (the starts `train` evaluates on), which reports it. Training success never
picks. The record, `sweep.json` in the output folder, holds each setting's training curve per seed, both
evaluations and the choice; `sweep.png` draws selection against test success and the best settings' curves.

Each group checkpoints into its own folder (orbax, as a run does); running the same command again resumes
what is there (the record's wall time sums every call's), and a changed sweep file is refused. Exit codes: 0 done,
2 a bad sweep file (nothing was compiled), 130 interrupted (checkpointed; run it again to go on).
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import sys
import time
from pathlib import Path

import numpy as np

from eden_jax import config_cli
from eden_jax.ppo.config import ConfigError, TrainConfig, preset, validate
from eden_jax.ppo.hparams import SWEEPABLE

SPEC_KEYS = ("base", "seeds", "grid", "settings", "selection_episodes", "test_episodes", "name")
# Fields a sweep sets for every member itself (the seeds, where the groups live).
RESERVED = ("num_seeds", "run_dir", "eval_episodes")
SELECTION_SEED_OFFSET = 2_000_029  # selection starts: PRNGKey(seed + this), apart from training's and the test's


class SweepError(ValueError):
  """A sweep file that cannot run; the message says which entry and why."""


@dataclasses.dataclass(frozen=True)
class Setting:
  """One PPO setting of a sweep: its overrides of the base, its full config (num_seeds = the sweep's seeds)."""

  index: int
  overrides: dict
  cfg: TrainConfig

  @property
  def group_key(self) -> tuple:
    """What must be equal for settings to share a program: every field but the sweepable ones."""
    d = self.cfg.flat()
    return tuple((k, d[k]) for k in sorted(d) if k not in SWEEPABLE)


def _fields() -> set[str]:
  return {f.name for f in TrainConfig.flat_fields()}


def _check_fields(where: str, d: dict) -> None:
  if not isinstance(d, dict):
    raise SweepError(f"{where} must be an object of TrainConfig fields, got {type(d).__name__}")
  unknown = sorted(set(d) - _fields() - {"preset"})
  if unknown:
    raise SweepError(f"{where} has unknown field(s) {', '.join(unknown)}")
  reserved = sorted(set(d) & set(RESERVED))
  if reserved:
    raise SweepError(f"{where} sets {', '.join(reserved)}, which the sweep sets itself (use 'seeds' and "
                     "'test_episodes')")


def settings_of(spec: dict, platform: str = "cpu") -> list[Setting]:
  """Every setting of a sweep file's contents, validated (SweepError / ConfigError) before anything compiles."""
  if not isinstance(spec, dict):
    raise SweepError("a sweep file holds one JSON object")
  unknown = sorted(set(spec) - set(SPEC_KEYS))
  if unknown:
    raise SweepError(f"unknown sweep key(s) {', '.join(unknown)}; a sweep file has {', '.join(SPEC_KEYS)}")
  base = dict(spec.get("base", {}))
  _check_fields("base", base)
  seeds = spec.get("seeds", 3)
  if not isinstance(seeds, int) or isinstance(seeds, bool) or seeds < 1:
    raise SweepError(f"seeds must be a positive integer, got {seeds!r}")
  for key in ("selection_episodes", "test_episodes"):
    v = spec.get(key, 1)
    if not isinstance(v, int) or isinstance(v, bool) or v < 1:
      raise SweepError(f"{key} must be a positive integer, got {v!r}")
  grid = spec.get("grid", {})
  _check_fields("grid", grid)
  for name, values in grid.items():
    if not isinstance(values, list) or not values:
      raise SweepError(f"grid.{name} must be a non-empty list of values, got {values!r}")
  explicit = spec.get("settings", [{}])
  if not isinstance(explicit, list) or not explicit:
    raise SweepError("settings must be a non-empty list of objects")
  for i, s in enumerate(explicit):
    _check_fields(f"settings[{i}]", s)
    if "preset" in s:
      raise SweepError(f"settings[{i}] sets preset: a sweep has one preset, in base")
  names = list(grid)
  out = []
  for extra in explicit:
    for combo in itertools.product(*(grid[n] for n in names)):
      overrides = {**extra, **dict(zip(names, combo))}
      given = {**base, **overrides}
      name = given.pop("preset", "paper")
      given = {k: tuple(v) if isinstance(v, list) else v for k, v in given.items()}
      where = f"setting {len(out)} ({json.dumps(overrides)})"
      try:
        cfg = preset(name, platform, **given, num_seeds=seeds, eval_episodes=spec.get("test_episodes", 1000))
        validate(cfg)
      except (ConfigError, TypeError) as e:
        raise SweepError(f"{where}: {e}") from None
      out.append(Setting(len(out), overrides, cfg))
  if any(s.cfg.online_encoder is not None for s in out):
    raise SweepError("a sweep trains policies on the ground-truth code (encoder none): the online encoder's "
                     "own schedule and update are not swept")
  return out


def groups_of(settings: list[Setting]) -> list[list[Setting]]:
  """Settings grouped by everything but the sweepable fields, in order of first appearance."""
  groups: dict[tuple, list[Setting]] = {}
  for s in settings:
    groups.setdefault(s.group_key, []).append(s)
  return list(groups.values())


def pick_best(rows: list[dict]) -> int:
  """Index of the best setting by its held-out selection evaluation: the highest mean selection success over
  seeds, ties broken by the highest mean selection return (training success is not read)."""
  def score(i):
    sel = rows[i]["selection"]
    return (sel["success_rate_mean"], sel["mean_reward_mean"])
  return max(range(len(rows)), key=score)


def selection_key(seed: int):
  import jax

  return jax.random.PRNGKey(seed + SELECTION_SEED_OFFSET)


def _curve_point(metrics: dict, member: int) -> dict:
  """Training success and return of one member over one call's iterations (weighted by episodes)."""
  w = np.asarray(metrics["train/episodes"], np.float64)[:, member]
  out = {}
  for k in ("train/success_rate", "train/episode_return"):
    v = np.asarray(metrics[k], np.float64)[:, member]
    out[k.split("/")[1]] = float((v * w).sum() / w.sum()) if w.sum() > 0 else None
  out["loss_finite"] = bool(np.all(np.isfinite(np.asarray(metrics["loss/total"])[:, member])))
  return out


def _train_group(group: list[Setting], folder: Path, stop, log) -> tuple[object, object, dict]:
  """Trains one group's members (settings x seeds) in one program, checkpointing into `folder`; returns
  (trainer, state, curves {member: [points]})."""
  import jax

  from eden_jax.ppo import checkpoint
  from eden_jax.ppo.hparams import HParams
  from eden_jax.ppo.build import build_trainer

  cfg0 = group[0].cfg
  seeds = cfg0.ppo.num_seeds
  members = len(group) * seeds
  gcfg = cfg0.override(num_seeds=members, run_dir=str(folder))
  trainer = build_trainer(gcfg)
  member_seeds = [cfg0.ppo.seed + k for _ in group for k in range(seeds)]
  hparams = HParams.stack([s.cfg for s in group for _ in range(seeds)])
  folder.mkdir(parents=True, exist_ok=True)
  (folder / "config.json").write_text(gcfg.to_json() + "\n")
  mngr = checkpoint.manager(folder)
  curves_path = folder / "curves.jsonl"
  step, state = checkpoint.restore(mngr, trainer.abstract_seeds(member_seeds))
  rows = [json.loads(l) for l in curves_path.read_text().splitlines() if l.strip()] if curves_path.exists() else []
  if state is None:
    step, rows = 0, []
    state = trainer.init_seeds(member_seeds)
  rows = [r for r in rows if r["step"] <= step]
  curves_path.write_text("".join(json.dumps(r) + "\n" for r in rows))
  state = trainer.distribute(state, 1, "envs")
  it, total = int(np.asarray(state.iteration)[0]), gcfg.ppo.total_iterations
  program = min(gcfg.run.iterations_per_call, total)
  calls = 0
  while it < total and not stop.requested:
    k = min(gcfg.run.iterations_per_call, total - it)
    compile_s = trainer.compile(state, program)
    t0 = time.perf_counter()
    state, metrics = trainer.run(state, k, program, hparams)
    metrics = jax.device_get(metrics)
    elapsed = time.perf_counter() - t0
    it += k
    calls += 1
    row = {"step": it * gcfg.ppo.batch_size, "sps": k * gcfg.ppo.batch_size * members / elapsed,
           "members": [_curve_point(metrics, m) for m in range(members)]}
    if compile_s:
      row["compile_s"] = compile_s
    with curves_path.open("a") as f:
      f.write(json.dumps(row) + "\n")
    rows.append(row)
    if calls % gcfg.run.checkpoint_every == 0 or it >= total:
      checkpoint.save(mngr, row["step"], state, gcfg)
    if calls == 1 or it >= total or calls % 10 == 0:
      log(f"  {row['step']:,} of {total * gcfg.ppo.batch_size:,} steps, {row['sps']:,.0f} env steps/s")
  if stop.requested and rows and mngr.latest_step() != rows[-1]["step"]:
    checkpoint.save(mngr, rows[-1]["step"], state, gcfg)
  curves = {m: [{"step": r["step"], **r["members"][m]} for r in rows] for m in range(members)}
  return trainer, state, curves


def _evaluate_group(trainer, state, group: list[Setting], selection_episodes: int, test_episodes: int):
  """Per member: (selection summaries, test summaries), each from its own starts; every member's episodes run
  in one vmapped program (member m, seed k = m mod seeds, takes the key fold_in(stream key, k), as seed k of a
  setting trained alone does in `eden_jax.evaluation.evaluate_seeds`)."""
  import jax
  import jax.numpy as jnp

  from eden_jax import evaluation as evaluate

  env = trainer.env.unwrapped
  seeds = group[0].cfg.ppo.num_seeds
  seed0 = group[0].cfg.ppo.seed
  members = len(group) * seeds
  out = []
  # Selection in the training env (on procedural layouts: the training stream), the test in `evaluation_env` (there:
  # the held-out layouts, never seen by the selection either).
  for episodes, key, where in ((selection_episodes, selection_key(seed0), env),
                               (test_episodes, evaluate.eval_key(seed0), evaluate.evaluation_env(trainer))):
    runner = jax.jit(jax.vmap(evaluate.make_episode_runner(trainer, episodes, env=where)))
    keys = jnp.stack([jax.random.fold_in(key, m % seeds) for m in range(members)])
    raw = jax.device_get(runner(state.params, state.normalizer, keys))
    scene = getattr(env, "scene", None)
    out.append([evaluate.summarize(scene, jax.tree.map(lambda x: x[m], raw)) for m in range(members)])
  return out


def _compact(per_seed: list[list[dict]]) -> dict:
  """A setting's training curves as columns: step, and per log point the list over seeds of success and return
  (4 decimals; a sweep of 100 members x 300 points stays well under a megabyte)."""
  r4 = lambda v: None if v is None else round(v, 4)
  points = range(len(per_seed[0]))
  return {"step": [per_seed[0][i]["step"] for i in points],
          "success_rate": [[r4(seed[i]["success_rate"]) for seed in per_seed] for i in points],
          "episode_return": [[r4(seed[i]["episode_return"]) for seed in per_seed] for i in points]}


def _mean(xs):
  xs = [x for x in xs if x is not None]
  return float(np.mean(xs)) if xs else None


def _add_call(out_dir: Path, seconds: float) -> list[float]:
  """Appends this call's wall time to `out_dir/calls.json` and returns every call's: a sweep resumed over several
  calls reports the wall time of all of them, not of its last."""
  path = out_dir / "calls.json"
  calls = json.loads(path.read_text()) if path.exists() else []
  calls.append(round(seconds, 3))
  path.write_text(json.dumps(calls) + "\n")
  return calls


def run_sweep(spec: dict, out_dir: Path, log=print) -> dict:
  """Trains and evaluates every setting of `spec` (a sweep file's contents) into `out_dir`; returns the record
  (also written as `out_dir/sweep.json`). Raises SweepError for a bad spec or one that differs from the sweep
  already in `out_dir`; KeyboardInterrupt-free: a signal stops after the call in flight, checkpointed, and the
  record says `complete: false`."""
  import jax

  from eden_jax.interrupt import GracefulStop
  from eden_jax.machine import cpu_model

  platform = "cpu" if jax.default_backend() == "cpu" else "gpu"
  settings = settings_of(spec, platform)
  out_dir = Path(out_dir)
  stored = out_dir / "spec.json"
  if stored.exists() and json.loads(stored.read_text()) != spec:
    raise SweepError(f"{out_dir} holds another sweep (its spec.json differs from this file); use another --out")
  out_dir.mkdir(parents=True, exist_ok=True)
  stored.write_text(json.dumps(spec, indent=1) + "\n")
  groups = groups_of(settings)
  log(f"sweep: {len(settings)} settings x {settings[0].cfg.ppo.num_seeds} seeds in {len(groups)} program(s), "
      f"{settings[0].cfg.ppo.total_steps:,} env steps each, on {jax.devices()[0].device_kind}")
  rows: list[dict | None] = [None] * len(settings)
  stop = GracefulStop("the sweep")
  t_start = time.perf_counter()
  with stop:
    for g, group in enumerate(groups):
      if stop.requested:
        break
      log(f"group {g}: settings {[s.index for s in group]}")
      t0 = time.perf_counter()
      trainer, state, curves = _train_group(group, out_dir / f"group{g}", stop, log)
      train_s = time.perf_counter() - t0
      if stop.requested:
        break
      selection, test = _evaluate_group(trainer, state, group, spec.get("selection_episodes", 500),
                                        spec.get("test_episodes", 1000))
      seeds = group[0].cfg.ppo.num_seeds
      for j, s in enumerate(group):
        ms = range(j * seeds, (j + 1) * seeds)
        rows[s.index] = {
            "index": s.index, "group": g, "overrides": s.overrides,
            "hparams": {k: getattr(s.cfg.ppo, k) for k in SWEEPABLE},
            "seeds": s.cfg.ppo.seeds,
            "diverged": [not all(p["loss_finite"] for p in curves[m]) for m in ms],
            "curves": _compact([curves[m] for m in ms]),
            "selection": {"success_rate": [selection[m]["success_rate"] for m in ms],
                          "mean_reward": [selection[m]["mean_reward"]["mean"] for m in ms],
                          "success_rate_mean": _mean([selection[m]["success_rate"] for m in ms]),
                          "mean_reward_mean": _mean([selection[m]["mean_reward"]["mean"] for m in ms])},
            "test": {"per_seed": [test[m] for m in ms],
                     "success_rate_mean": _mean([test[m]["success_rate"] for m in ms]),
                     "spl_mean": _mean([test[m]["spl"]["mean"] for m in ms])},
            "final_train_success_mean": _mean([curves[m][-1]["success_rate"] for m in ms] if curves[0] else []),
            "group_train_seconds": train_s,
        }
  done = all(r is not None for r in rows)
  calls = _add_call(out_dir, time.perf_counter() - t_start)
  record = {
      "spec": spec, "complete": done, "device": jax.devices()[0].device_kind, "platform": jax.default_backend(),
      "base_config": settings[0].cfg.flat(),  # flat names, as the flags
      "groups": len(groups), "wall_seconds": sum(calls), "calls_wall_seconds": calls,
      "selection": f"deterministic policy, {spec.get('selection_episodes', 500)} starts a seed from "
                   f"PRNGKey(seed + {SELECTION_SEED_OFFSET}); picks by mean selection success, then return",
      "test": f"deterministic policy, {spec.get('test_episodes', 1000)} starts a seed from eden_jax.evaluation's "
              "eval_key, the starts train evaluates on",
      "settings": [r for r in rows if r is not None],
  }
  if jax.default_backend() == "cpu":
    import os

    record["cpu"] = f"{os.cpu_count()}-core {cpu_model()}"
  if done:
    best = pick_best(record["settings"])
    record["best"] = {"index": best, "overrides": record["settings"][best]["overrides"],
                      "selection_success_mean": record["settings"][best]["selection"]["success_rate_mean"],
                      "test_success_mean": record["settings"][best]["test"]["success_rate_mean"]}
  (out_dir / "sweep.json").write_text(json.dumps(record, indent=1) + "\n")
  if record["settings"]:
    plot_record(record, out_dir / "sweep.png")
  return record


def plot_record(record: dict, path: Path) -> Path:
  """Two panels: each setting's held-out selection success against its test success (mean over seeds; the best
  ringed), and the training success curves of the five best by selection (mean over seeds)."""
  import matplotlib

  matplotlib.use("Agg")
  import matplotlib.pyplot as plt

  rows = record["settings"]
  fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
  sel = [r["selection"]["success_rate_mean"] for r in rows]
  test = [r["test"]["success_rate_mean"] for r in rows]
  a.scatter(sel, test, s=18)
  if record.get("best"):
    i = record["best"]["index"]
    a.scatter([sel[i]], [test[i]], s=120, facecolors="none", edgecolors="tab:red", label="picked")
    a.legend(fontsize=8)
  a.set_xlabel("selection success (held-out starts)")
  a.set_ylabel("test success")
  a.set_xlim(-0.02, 1.02)
  a.set_ylim(-0.02, 1.02)
  for r in sorted(rows, key=lambda r: -(r["selection"]["success_rate_mean"] or 0))[:5]:
    c = r["curves"]
    mean = [np.mean([v for v in point if v is not None]) if any(v is not None for v in point) else np.nan
            for point in c["success_rate"]]
    b.plot(c["step"], mean, label=json.dumps(r["overrides"]), lw=1)
  b.set_xlabel("env steps per seed")
  b.set_ylabel("training success (mean over seeds)")
  b.legend(fontsize=6)
  fig.suptitle(f"{record['spec'].get('name', 'sweep')}; {record['device']}", fontsize=9)
  fig.tight_layout()
  fig.savefig(path, dpi=110)
  plt.close(fig)
  return path


def load_spec(path: Path) -> dict:
  try:
    return json.loads(Path(path).read_text())
  except FileNotFoundError:
    raise SweepError(f"no sweep file at {path}") from None
  except json.JSONDecodeError as e:
    raise SweepError(f"{path} is not JSON ({e})") from None


def main(argv: list[str] | None = None) -> int:
  p = argparse.ArgumentParser(prog="python -m eden_jax.sweep", description=__doc__,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
  p.add_argument("file", type=Path, help="the sweep file (JSON)")
  p.add_argument("--out", type=Path, default=None, help="output folder (default: runs/sweep-<file name>)")
  p.add_argument("--check", action="store_true", help="validate the file, list its settings and groups, stop")
  config_cli.add_compile_cache(p)
  args = p.parse_args(argv)
  config_cli.use_compile_cache(args)
  try:
    spec = load_spec(args.file)
    if args.check:
      settings = settings_of(spec)
      for g, group in enumerate(groups_of(settings)):
        print(f"group {g}: " + "; ".join(json.dumps(s.overrides) for s in group))
      return 0
    out = args.out or Path("runs") / f"sweep-{args.file.stem}"
    record = run_sweep(spec, out)
  except (SweepError, ConfigError) as e:
    print(f"error: {e}", file=sys.stderr)
    return 2
  if not record["complete"]:
    print(f"stopped; checkpointed in {out}. Run the same command again to go on.", file=sys.stderr)
    return 130
  b = record["best"]
  print(f"best setting {b['index']} {json.dumps(b['overrides'])}: selection success {b['selection_success_mean']:.1%}, "
        f"test success {b['test_success_mean']:.1%} (mean over seeds)")
  print(f"wrote {out / 'sweep.json'}")
  return 0


if __name__ == "__main__":
  sys.exit(main())
