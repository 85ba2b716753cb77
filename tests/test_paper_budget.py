"""experiments/paper_budget.py: its smoke rows, the record and report section built from them, and its
sample-efficiency arithmetic against hand-made logs."""

import importlib.util
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

EXPERIMENTS = Path(__file__).resolve().parent.parent / "experiments"


def _script(name):
  sys.path.insert(0, str(EXPERIMENTS))
  spec = importlib.util.spec_from_file_location(name, EXPERIMENTS / f"{name}.py")
  mod = importlib.util.module_from_spec(spec)
  spec.loader.exec_module(mod)
  return mod


@pytest.fixture(scope="module")
def pb():
  return _script("paper_budget")


@pytest.fixture(scope="module")
def smoke(pb, tmp_path_factory):
  out, work = tmp_path_factory.mktemp("pb_out"), tmp_path_factory.mktemp("pb_work")
  # As a user runs it: its own process, which asks XLA for quick compiles (experiments/smoke_flags.py).
  proc = subprocess.run([sys.executable, str(EXPERIMENTS / "paper_budget.py"), "--smoke", "--out", str(out), "--work",
                         str(work)], capture_output=True, text=True, cwd=EXPERIMENTS.parent, timeout=900)
  assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
  assert pb.main(["--collect", "--out", str(out)]) == 0
  return out


def test_smoke_rows_name_their_readings_and_build_the_record(smoke):
  rec = json.loads(next(smoke.glob("paper_budget_*.json")).read_text())
  rows = {r["row"]: r for r in rec["rows"]}
  assert set(rows) == {"open_room-position", "open_room-position-heading"}
  assert rows["open_room-position"]["position_encoding"] == "appendix"
  assert rows["open_room-position-heading"]["position_encoding"] == "heading"
  for r in rows.values():
    assert r["preset"] == "paper" and len(r["seeds"]) == 2 and len(r["test"]["per_seed_success"]) == 2
    assert r["verdict"] in ("reproduces", "partly", "does not")
    assert sum(b["episodes"] for b in r["test"]["success_by_shortest_path"]) == 2 * 20
  assert "open_room-grid" in rec["missing"]
  for name in ("bars", "curves", "sample_efficiency"):
    assert next(smoke.glob(f"paper_budget_{name}_*.png")).stat().st_size > 1000
  report = _script("report")
  text = report.build(smoke)
  assert "At the paper's budget" in text and "open_room-position-heading" in text
  assert "open_room, position: heading" in text  # the two readings side by side


def _metrics(tmp_path, rows):
  (tmp_path / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
  return tmp_path


def test_steps_to_threshold_needs_enough_episodes(pb, tmp_path):
  # Two seeds, one iteration per log point; seed 0 passes 95 % at step 20 but over 5 episodes only (too few), then
  # at step 30 over 25; seed 1 never does. An evaluation row (no "iteration") is skipped.
  rows = [
      {"step": 10, "iteration": 1, "per_seed": {"train/success_rate": [0.5, 0.2], "train/episodes": [30, 30]}},
      {"step": 20, "iteration": 2, "per_seed": {"train/success_rate": [1.0, 0.3], "train/episodes": [5, 30]}},
      {"step": 30, "iteration": 3, "per_seed": {"train/success_rate": [0.96, 0.94], "train/episodes": [25, 30]}},
      {"step": 30, "eval/success_rate": 1.0},
  ]
  assert pb.steps_to_threshold(_metrics(tmp_path, rows), 2) == [30, None]
  # a log point of 4 iterations counts 4 x the mean episodes per iteration
  rows = [{"step": 40, "iteration": 4, "per_seed": {"train/success_rate": [1.0], "train/episodes": [6]}}]
  assert pb.steps_to_threshold(_metrics(tmp_path, rows), 1) == [None]  # 1 seed: the row's own value is read
  rows = [{"step": 40, "iteration": 4, "train/success_rate": 1.0, "train/episodes": 6}]
  assert pb.steps_to_threshold(_metrics(tmp_path, rows), 1) == [40]


def test_median_counts_seeds_that_never_got_there_as_latest(pb):
  assert pb.median_steps([10, 30, 20]) == 20
  assert pb.median_steps([10, None, 20]) == 20
  assert pb.median_steps([10, None, None]) is None
  assert pb.median_steps([10, 20, None, 40]) == 30
  assert pb.median_steps([10, None, None, 40]) is None
  assert math.isclose(pb.median_steps([5, 15]), 10)


def test_verdicts_follow_the_paper_claim(pb):
  def row(scene, modality, mean, lo, hi):
    return {"scene": scene, "modality": modality, "test": {"success_rate": {"mean": mean, "ci95": [lo, hi]}}}

  assert pb.verdict(row("complex_room", "position", 0.11, 0.06, 0.16)) == "reproduces"  # the paper: it fails
  assert pb.verdict(row("complex_room", "position", 0.99, 0.98, 0.99)) == "does not"
  assert pb.verdict(row("complex_room", "position", 0.3, 0.2, 0.4)) == "partly"
  assert pb.verdict(row("complex_room", "grid", 0.95, 0.94, 0.96)) == "reproduces"
  assert pb.verdict(row("complex_room", "grid", 0.82, 0.5, 1.0)) == "partly"  # > 94 % only inside the interval
  assert pb.verdict(row("complex_room", "grid", 0.4, 0.3, 0.5)) == "does not"
  assert pb.verdict(row("open_room", "grid", 0.3, 0.2, 0.4)) == "does not"


def _sweep_record(period, tests):
  """A hand-made sweep record: settings (learning rate, gamma) with the given mean test success each."""
  settings = []
  for i, ((lr, gamma), success) in enumerate(tests.items()):
    per = [{"success_rate": success - 0.01}, {"success_rate": success + 0.01}]
    settings.append({"index": i, "overrides": {"learning_rate": lr, "gamma": gamma},
                     "hparams": {"learning_rate": lr, "entropy_coef": 0.01, "vf_coef": 0.5, "gamma": gamma,
                                 "gae_lambda": 0.95, "clip_eps": 0.2},
                     "seeds": [0, 1], "selection": {"success_rate_mean": success},
                     "test": {"per_seed": per, "success_rate_mean": success}, "final_train_success_mean": success})
  base = {"preset": "paper", "scene": "office_complex", "modality": "grid", "physics": False,
          "total_steps": 1000000, "control_period": period}
  return {"spec": {"name": f"{period} s", "base": base, "grid": {"learning_rate": [], "gamma": []}},
          "complete": True, "device": "NVIDIA H100 80GB HBM3", "platform": "gpu",
          "base_config": {**base, "learning_rate": settings[0]["hparams"]["learning_rate"]}, "groups": 1,
          "wall_seconds": 30.0, "calls_wall_seconds": [10.0, 20.0], "settings": settings,
          "best": {"index": 0, "overrides": settings[0]["overrides"], "selection_success_mean": 0.5,
                   "test_success_mean": 0.5}}


def test_report_answers_the_sweep_question_with_the_presets_own_setting(tmp_path):
  report = _script("report")
  # The paper preset's own numbers in the offices: learning rate 3e-4, gamma 0.99 (not the first setting's).
  (tmp_path / "sweep_a_X.json").write_text(json.dumps(_sweep_record(0.05, {(1e-4, 0.99): 0.5, (3e-4, 0.99): 0.2})))
  (tmp_path / "sweep_b_X.json").write_text(json.dumps(
      _sweep_record(1.0, {(1e-4, 0.999): 0.96, (3e-4, 0.99): 0.3, (1e-3, 0.995): 0.95, (1e-3, 0.9): 0.94})))
  text = "\n".join(report.section_sweeps(tmp_path))
  lines = [line for line in text.splitlines() if line.startswith("- office_complex")]
  assert len(lines) == 2
  assert "0.05 s a step" in lines[0] and "**no**; the best test success is 50.0 %" in lines[0]
  assert "(learning rate 0.0003, gamma 0.99): 20.0 %" in lines[0]
  # 94 % exactly does not pass "> 94 %"; the two that do, best first, each with its seeds.
  assert "1 s a step" in lines[1] and "**yes**, 2 of 4 settings" in lines[1]
  assert lines[1].index("96.0 % (per seed 95.0 %, 97.0 %)") < lines[1].index("95.0 % (per seed 94.0 %, 96.0 %)")
  assert "(learning rate 0.0003, gamma 0.99): 30.0 %" in lines[1]
  assert "30 s over 2 calls" in text


def test_every_row_is_a_valid_config_and_the_kinematic_rows_keep_the_tier_and_period_they_name(pb, tmp_path):
  from eden_jax.ppo.config import validate

  rows = pb.all_rows()
  for name, row in rows.items():
    cfg = pb.row_config(row, 5, pb.PAPER_STEPS, 1000, tmp_path / name, False)
    validate(cfg)
    assert cfg.preset == "paper" and cfg.ppo.num_seeds == 5 and cfg.env.scene == name.split("-")[0]
    if "kinematic" in name:
      assert not cfg.env.physics and cfg.env.control_period == (1.0 if name.endswith("-1s") else 0.05)
      # The paper's office PPO: 6 envs x 512 steps, recurrent for the vector inputs, the CNN for pixels.
      assert (cfg.ppo.num_envs, cfg.ppo.rollout_length) == (6, 512)
      assert cfg.network.policy == ("mlp" if cfg.env.modality == "image" else "recurrent")
      assert cfg.env.position_encoding == ("heading" if "position-heading" in name else "appendix")
  kinematic = {n for n in rows if n.endswith("-kinematic-1s")}
  assert kinematic == {f"{o}-{m}-kinematic-1s" for o in ("office_open", "office_complex")
                       for m in ("grid", "position", "detector", "image", "position-heading")}


def test_a_later_sessions_progress_replaces_its_rows_and_keeps_the_others(pb):
  row = lambda steps, note=None: {"steps_reached_per_seed": steps, "of": 1_000_000, "env_steps_per_s_per_seed": 1.0,
                                  **({"ran": note} if note else {})}
  old = {"what": "rows cut: figures; 12 processes sharing the card", "device": "NVIDIA H200",
         "rows": {"a": row(100), "b": row(200)}}
  new = {"what": "rows cut: figures", "device": "NVIDIA H200", "rows": {"b": row(700, "10 processes")}}
  merged = pb.merge_progress(old, new)
  assert merged["rows"]["a"] == {**row(100), "ran": "12 processes sharing the card"}  # the old note, per row
  assert merged["rows"]["b"] == row(700, "10 processes")
  with pytest.raises(SystemExit, match="NVIDIA H100"):
    pb.merge_progress(old, {**new, "device": "NVIDIA H100"})


def test_the_report_leaves_out_cut_rows_that_finished_since_on_any_card(smoke, tmp_path):
  # The records name the card by its tag (NVIDIA_X_1), as device_tag writes it from a run's devices.jsonl. Card
  # X_1 finished the smoke's rows (open_room-position, open_room-position-heading); card Y_2 only the latter.
  rec = json.loads(next(smoke.glob("paper_budget_*.json")).read_text())
  (tmp_path / "paper_budget_NVIDIA_X_1.json").write_text(json.dumps({**rec, "device": "NVIDIA_X_1"}))
  heading = [r for r in rec["rows"] if r["row"] == "open_room-position-heading"]
  (tmp_path / "paper_budget_NVIDIA_Y_2.json").write_text(json.dumps({
      **rec, "device": "NVIDIA_Y_2", "rows": heading, "missing": [k for k in rec["order"] if k != heading[0]["row"]]}))
  cut = lambda steps: {"steps_reached_per_seed": steps, "of": 1_001_472, "env_steps_per_s_per_seed": 600.0,
                       "ran": "2 processes"}
  (tmp_path / "progress_paper_budget_NVIDIA_Y_2.json").write_text(json.dumps({
      "what": "rows cut: figures", "device": "NVIDIA_Y_2",
      "rows": {"open_room-position": cut(300_000), "open_room-grid": cut(700_000)}}))
  lines = _script("report").section_paper_budget(tmp_path)
  (line,) = [l for l in lines if l.startswith("Rows cut")]
  assert "open_room-grid 0.70 M of 1.00 M at 600 env steps/s a seed" in line and line.endswith("2 processes.")
  assert "open_room-position " not in line  # finished on the other card since
  # What is owed is what no card has finished, listed once.
  (owed,) = [l for l in lines if l.startswith("Rows not run yet")]
  assert owed.startswith("Rows not run yet on any card: open_room-grid, open_room-detector, open_room-image, ")
  assert "open_room-position," not in owed and "open_room-position-heading" not in owed
  assert sum(l.startswith("Rows not run yet") for l in lines) == 1


def test_the_seed_loop_flag_reaches_each_rows_config_and_a_bad_one_is_refused(pb, tmp_path):
  rows = pb.all_rows()
  row = rows["open_room-image"]
  default = pb.row_config(row, 5, 1_000_000, 10, tmp_path / "a", False)
  chosen = {loop: pb.row_config(row, 5, 1_000_000, 10, tmp_path / "b", False, loop) for loop in ("vmap", "map")}
  assert {loop: c.run.seed_loop for loop, c in chosen.items()} == {"vmap": "vmap", "map": "map"}
  # Only the loop differs from the preset's row: what is computed stays the row's.
  for c in chosen.values():
    assert c.override(seed_loop=default.run.seed_loop, run_dir=default.run.run_dir) == default
  with pytest.raises(SystemExit) as e:
    pb.main(["--rows", "open_room-image", "--seed-loop", "scan", "--work", str(tmp_path)])
  assert e.value.code == 2


def test_the_report_prices_the_owed_physics_rows_at_the_rate_benched_alone(tmp_path):
  # One physics bench of 1 s a step (5 seeds, two unrolls: the faster one counts) and a kinematic one, which
  # says nothing of the physics rows; 1 M steps at 400 env steps/s a seed is 2,500 s, about 42 min.
  bench = lambda physics, period, rates, seeds=5: {
      "bench": "recurrent", "num_seeds": seeds, "device": "NVIDIA X",
      "config": {"physics": physics, "control_period": period, "physics_timestep": 0.05},
      "unrolls": [{"unroll": u, "env_steps_per_s_per_seed": v} for u, v in zip((1, 16), rates)]}
  (tmp_path / "bench_recurrent_a.json").write_text(json.dumps(bench(True, 1.0, (300.0, 400.0))))
  (tmp_path / "bench_recurrent_b.json").write_text(json.dumps(bench(False, 1.0, (5000.0, 6000.0))))
  # A slower machine's rate at the same period does not decide; at another period it is the only one.
  (tmp_path / "bench_recurrent_c.json").write_text(json.dumps({**bench(True, 1.0, (100.0, 200.0)), "device": "Y"}))
  (tmp_path / "bench_recurrent_d.json").write_text(json.dumps({
      **bench(True, 0.05, (120.0, 60.0)), "device": "cpu", "platform": "cpu", "cpu_count": 2, "cpu_model": "Z"}))
  lines = _script("report")._physics_rows_cost(
      tmp_path, ["office_open-grid-1s", "office_complex-image-1s", "office_open-grid"])
  (line,) = [l for l in lines if l]
  assert "1 at 0.05 s a step: 120 env steps/s a seed alone on the 2-core CPU, Z (5 seeds" in line  # 139 min
  assert "so about 139 min of training a row, more than one session's ~27 min of training: not under" in line
  (tmp_path / "bench_recurrent_d.json").unlink()
  lines = _script("report")._physics_rows_cost(
      tmp_path, ["office_open-grid-1s", "office_complex-image-1s", "office_open-grid"])
  (line,) = [l for l in lines if l]
  assert "2 at 1 s a step: 400 env steps/s a seed alone on the NVIDIA X (5 seeds, physics timestep 0.05 s; " \
         "`bench_recurrent_a.json`), so about 42 min of training a row, more than one" in line
  assert "1 at 0.05 s a step: not timed alone yet" in line
  # A rate that brings a row within a session's training: 1 M steps at 1,000 a seed are about 17 min.
  (tmp_path / "bench_recurrent_a.json").write_text(json.dumps(bench(True, 1.0, (300.0, 1000.0))))
  (line,) = [l for l in _script("report")._physics_rows_cost(tmp_path, ["office_open-grid-1s"]) if l]
  assert "so about 17 min of training a row, within one session's ~27 min of training" in line
  assert _script("report")._physics_rows_cost(tmp_path, []) == []
