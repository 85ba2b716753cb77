"""Every experiment script's --smoke run (CPU-sized), and the report built from what they wrote."""

import importlib.util
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

EXPERIMENTS = Path(__file__).resolve().parent.parent / "experiments"


def _script(name):
  spec = importlib.util.spec_from_file_location(name, EXPERIMENTS / f"{name}.py")
  mod = importlib.util.module_from_spec(spec)
  spec.loader.exec_module(mod)
  return mod


_WORK = {}  # the smoke fixture's run folders, for the tests that read them again


def _smoke(name, *args):
  """`python experiments/<name>.py --smoke ARGS` as a user runs it: its own process, which asks XLA for quick
  compiles (smoke_flags), from the repository's root."""
  proc = subprocess.run([sys.executable, str(EXPERIMENTS / f"{name}.py"), "--smoke", *args], capture_output=True,
                        text=True, cwd=EXPERIMENTS.parent, timeout=900)
  assert proc.returncode == 0, f"{name} --smoke exited {proc.returncode}:\n{proc.stdout[-2000:]}\n{proc.stderr[-3000:]}"


@pytest.fixture(scope="module")
def smoke_results(tmp_path_factory):
  out = tmp_path_factory.mktemp("results")
  work = _WORK["root"] = tmp_path_factory.mktemp("work")
  # --merge with no earlier record: the path fig_gpu.sh takes (merged under a lock), drawn from this run alone.
  _smoke("fig_modalities", "--merge", "--out", str(out), "--work", str(work / "fig"))
  _smoke("ppo_ground_truth", "--scenes", "open_room", "--modalities", "grid", "--num-seeds", "1", "--out", str(out),
         "--work", str(work / "ppo"), "--also-stochastic")
  _smoke("encoder_pipeline", "--work", str(work / "enc"), "--results", str(out))
  _smoke("zero_shot", "--modalities", "position", "--floorplans", "drawn", "--out", str(out), "--work",
         str(work / "zero_shot"))  # (complex_room's held-out goals: tests/test_procedural_env.py's run)
  return out


def test_the_zero_shot_script_tests_on_held_out_layouts_and_its_report_leaves_smokes_out(smoke_results):
  report = _script("report")
  rec = json.loads(next(smoke_results.glob("zero_shot_*.json")).read_text())
  (row,) = rec["rows"]
  assert rec["smoke"] and row["modality"] == "position" and row["layouts"] == "held_out"
  assert row["per_seed"][0]["distinct_layouts"] == row["per_seed"][0]["episodes"] == 16
  assert row["floorplans"] == "drawn" and row["layout"]["scene"] == ""
  s = row["success_over_seeds"]
  assert s["n"] == 1 and s["mean"] == row["per_seed"][0]["success_rate"]
  assert (smoke_results / f"zero_shot_drawn_position_{rec['device']}_trajectories.png").is_file()
  assert report.section_zero_shot(smoke_results)[0].startswith("No record yet")


def test_figure_script_writes_its_figures_and_report_lines(smoke_results):
  names = {p.name for p in smoke_results.iterdir()}
  for stem in ("modalities_curves", "modalities_bars", "modalities_trajectories"):
    assert any(n.startswith(stem) and n.endswith(".png") for n in names), stem
  # Each run's trajectories are kept beside the figures (a merged figure is drawn without the run folders).
  assert {p.name.split("_trajectories_")[0] for p in (smoke_results / "modalities_runs").iterdir()} == {
      "open_room-grid", "open_room-detector"}
  data = json.loads(next(smoke_results.glob("modalities_*.json")).read_text())
  # The report lines go into a file of the card's own, so that another card's merged pairs leave them in place.
  rec = json.loads((smoke_results / "report" / f"modalities_{data['device']}.json").read_text())
  assert rec["smoke"] and {l["method"] for l in rec["lines"]} == {"grid", "detector"}
  assert {(l["env_steps_per_seed"], l["seeds"]) for l in rec["lines"]} == {
      (r["env_steps_per_seed"], 2) for r in data["runs"]}
  for run in data["runs"]:
    lo, hi = run["test"]["success_rate"]["ci95"]
    assert 0.0 <= lo <= run["test"]["success_rate"]["mean"] <= hi <= 1.0
    assert len(run["curves"]["success"][0]) == 2  # per seed, 2 seeds in one program


def test_the_figure_record_is_rebuilt_from_finished_run_folders_without_training(smoke_results, tmp_path, capsys):
  # What fig_gpu.sh's fig.tgz brings back (run folders without checkpoints) gives the same record as the training.
  import shutil

  fig = _script("fig_modalities")
  work = tmp_path / "fig"
  shutil.copytree(_WORK["root"] / "fig", work, ignore=shutil.ignore_patterns("checkpoints", "tb"))
  out = tmp_path / "again"
  assert fig.main(["--smoke", "--from-runs", "--out", str(out), "--work", str(work)]) == 0
  trained = json.loads(next(smoke_results.glob("modalities_*.json")).read_text())
  rebuilt = json.loads(next(out.glob("modalities_*.json")).read_text())
  assert rebuilt["device"] == trained["device"] and len(rebuilt["runs"]) == 2
  key = lambda r: (r["scene"], r["modality"], r["env_steps_per_seed"], r["test"], r["curves"])
  assert [key(r) for r in rebuilt["runs"]] == [key(r) for r in trained["runs"]]
  assert all(r["wall_s"] is None for r in rebuilt["runs"])  # not measured: nothing trained
  assert (out / "modalities_runs").is_dir() and any(out.glob("modalities_bars_*.png"))
  # Another seed count than the runs have, a run of another card, an unfinished run: refused, naming why.
  with pytest.raises(SystemExit, match="2 seeds x 50 test episodes, not the 3 x 50"):
    fig.main(["--from-runs", "--scenarios", "open_room", "--modalities", "grid", "--seeds", "3", "--episodes", "50",
              "--out", str(out), "--work", str(work)])
  with (work / "open_room-grid" / "devices.jsonl").open("a") as f:
    f.write(json.dumps({"from_step": 8, "device": "NVIDIA H100 80GB HBM3", "platform": "gpu", "devices": 1}) + "\n")
  with pytest.raises(SystemExit, match="more than one card.*open_room-grid: NVIDIA_H100_80GB_HBM3, cpu-"):
    fig.main(["--smoke", "--from-runs", "--out", str(out), "--work", str(work)])
  (work / "open_room-detector" / "eval.json").unlink()
  with pytest.raises(SystemExit, match="open_room-detector is not a finished run"):
    fig.main(["--smoke", "--from-runs", "--out", str(out), "--work", str(work)])
  with pytest.raises(SystemExit) as e:  # an option of the training with it: argparse's error, exit 2
    fig.main(["--smoke", "--from-runs", "--resume", "--out", str(out), "--work", str(work)])
  assert e.value.code == 2 and "--from-runs trains nothing" in capsys.readouterr().err


def test_report_leaves_smoke_lines_out_and_says_what_was_not_run(smoke_results, tmp_path):
  out = tmp_path / "REPORT.md"
  assert _script("report").main(["--smoke", "--results", str(smoke_results), "--out", str(out)]) == 0
  text = out.read_text()
  assert "has not been run on a GPU yet" in text  # the smoke figure lines are not reported as results
  assert "| open_room | grid |" in text  # the ppo_ground_truth smoke file is a training run on this CPU
  assert "cpu-" in text or "cpu" in text
  # Its eval.json has success_by_shortest_path: the report's band table lists the run, seed 0.
  assert "| scenario | method | seed | success by shortest path | file |" in text
  assert re.search(r"\| open_room \| grid \| 0 \| [0-9]+(-[0-9]+ m|\+ m): [0-9.]+ % of \d+", text)


def test_report_puts_every_cards_figure_lines_in_one_table_and_names_the_pairs_still_missing(tmp_path):
  report = _script("report")
  (tmp_path / "report").mkdir()
  line = lambda scene, method, dev, steps, seeds: {
      "figure": "modality comparison (paper Fig. 3)", "scenario": scene, "method": method, "ours": f"x {dev}",
      "paper": "p", "device": dev, "files": [f"modalities_bars_{dev}.png"], "env_steps_per_seed": steps, "seeds": seeds}
  h100 = [line("open_room", "grid", "H100", 20_054_016, 5), line("complex_room", "grid", "H100", 120_061_952, 5)]
  h200 = [line("open_room", "image", "H200", 7_864_320, 5), line("office_open", "grid", "H200", 1_003_520, 3)]
  for dev, lines in (("H100", h100), ("H200", h200)):
    (tmp_path / "report" / f"modalities_{dev}.json").write_text(json.dumps({"smoke": False, "lines": lines}))
  text = "\n".join(report.section_figures(tmp_path))
  assert text.count("### modality comparison") == 1 and "| open_room | grid | x H100 |" in text
  assert "| open_room | image | x H200 |" in text
  # 16 pairs, 2 at the paper's budget with 5 seeds: the other 14 named, in the figure's order.
  missing = re.search(r"Not yet run at the full budget \(5 seeds; [^)]*\): ([^.]*)\.", text).group(1).split(", ")
  assert missing[:3] == ["open_room / position", "open_room / detector", "open_room / image"] and len(missing) == 14
  assert "complex_room / grid" not in missing and "office_open / grid" in missing
  assert "Below the full budget" in text and "open_room / image (H200: 7,864,320 steps x 5 seeds)" in text
  assert "office_open / grid (H200: 1,003,520 steps x 3 seeds)" in text


def test_a_second_evaluation_with_sampled_actions_uses_the_same_starts(smoke_results, tmp_path):
  # --also-stochastic: the same checkpoint evaluated again with sampled actions, beside the deterministic record.
  sto_path = next(smoke_results.glob("ppo_open_room_grid_*_stochastic.json"))
  sto = json.loads(sto_path.read_text())
  det = json.loads(sto_path.with_name(sto_path.name.replace("_stochastic", "")).read_text())
  assert det["deterministic"] is True and sto["deterministic"] is False
  assert sto["env_steps_per_seed"] == det["env_steps_per_seed"] and sto["config"] == det["config"]
  # The same starts: every band of shortest-path length holds as many episodes in both.
  bands = lambda r: [b["episodes"] for b in r["per_seed"][0]["success_by_shortest_path"]]
  assert bands(sto) == bands(det) and sum(bands(det)) == det["per_seed"][0]["episodes"]
  assert (smoke_results / sto_path.name.replace(".json", "_trajectories.png")).stat().st_size > 1000
  out = tmp_path / "REPORT.md"
  assert _script("report").main(["--smoke", "--results", str(smoke_results), "--out", str(out)]) == 0
  assert "| open_room | grid, stochastic policy |" in out.read_text()


def test_report_reads_every_committed_result(tmp_path):
  # The committed records come in several layouts (sessions added fields); the report must take them all.
  out = tmp_path / "REPORT.md"
  assert _script("report").main(["--results", str(EXPERIMENTS / "results"), "--out", str(out)]) == 0
  text = out.read_text()
  assert "an online-encoder record of an unknown layout" not in text
  assert "| complex_room | image (3 PPO epochs) |" in text and "online encoder cost" in text
  # The smokes' benchmark: a line per script and XLA level, with the CPU it ran on.
  assert re.search(r"\| `--smoke` \(a CPU check; aim: about a minute\) \| experiments/encoder_pipeline.py, XLA -O0 \| \d+(-\d+)? s wall "
                   r"\| 2-core CPU, .+ \|", text)
  # A run evaluated again with sampled actions is labelled so, beside its deterministic test, and keeps its card.
  assert re.search(r"\| office_open \| image \(10 PPO epochs\) \(budget preset\), stochastic policy \| 1,003,520 x 1 \| .* \| 2-core CPU, model not recorded \|",
                   text)
  # A drop-in's success comes with its interval and the same policy's on the ground truth from the same starts.
  assert "| drop-in encoder, complex_room, policy of 60,030,976 env steps: test success | 98.9 % [98.0 %, 99.4 %] (the policy reading the ground " \
         "truth, same starts: 100.0 %) |" in text


def test_encoder_pipeline_refuses_a_gt_run_that_does_not_fit(tmp_path):
  pipeline = _script("encoder_pipeline")
  with pytest.raises(SystemExit, match="no config.json"):
    pipeline.main(["--scene", "office_open", "--gt-run", str(tmp_path), "--work", str(tmp_path / "w")])
  with pytest.raises(SystemExit, match="--gt-run skips that stage"):
    pipeline.main(["--scene", "office_open", "--gt-run", str(tmp_path), "--gt-args=--preset budget"])
  (tmp_path / "config.json").write_text(json.dumps({"scene": "office_complex", "modality": "grid"}))
  with pytest.raises(SystemExit, match="office_complex/grid run; the pipeline needs a grid run of office_open"):
    pipeline.main(["--scene", "office_open", "--gt-run", str(tmp_path), "--work", str(tmp_path / "w")])


def test_the_smokes_online_stage_beside_the_others_stops_at_its_first_failure_and_with_its_caller(tmp_path, capsys):
  import sys
  import time

  beside = _script("encoder_pipeline")._Beside
  py = sys.executable
  # One after the other into one log; the first non-zero status ends them and is returned.
  b = beside(tmp_path / "a.log", [[py, "-c", "print('first')"], [py, "-c", "import sys; print('second'); sys.exit(3)"],
                                  [py, "-c", "print('never')"]])
  assert b.wait() == 3
  assert (tmp_path / "a.log").read_text().split() == ["first", "second"]
  assert capsys.readouterr().out.split() == ["first", "second"]  # the log is printed when waited for
  # stop() (the pipeline's other stages failed) ends the one running and starts no other.
  t0 = time.perf_counter()
  b = beside(tmp_path / "b.log", [[py, "-c", "import time; time.sleep(60)"], [py, "-c", "print('never')"]])
  time.sleep(0.5)
  b.stop()
  assert b.wait() != 0 and time.perf_counter() - t0 < 30
  assert "never" not in (tmp_path / "b.log").read_text()


def test_a_smoke_asks_xla_for_quick_compiles_and_hands_it_to_the_online_stage(tmp_path, capsys, monkeypatch):
  import os
  import sys

  flags = _script("smoke_flags")
  level = "--xla_backend_optimization_level=0"
  # A script run as the program with --smoke sets it for itself; imported (a test's main()), or without --smoke, not.
  monkeypatch.delenv("XLA_FLAGS", raising=False)
  monkeypatch.setattr(sys, "argv", ["fig_modalities.py", "--out", "x"])
  flags.compile_fast_if_smoke("__main__")
  assert "XLA_FLAGS" not in os.environ
  monkeypatch.setattr(sys, "argv", ["fig_modalities.py", "--smoke"])
  flags.compile_fast_if_smoke("fig_modalities")
  assert "XLA_FLAGS" not in os.environ
  flags.compile_fast_if_smoke("__main__")
  assert os.environ["XLA_FLAGS"] == level
  monkeypatch.delenv("XLA_FLAGS")
  assert flags.fast_compile_env({"A": "1"}) == {"A": "1", "XLA_FLAGS": level}
  given = {"XLA_FLAGS": "--xla_force_host_platform_device_count=4"}
  assert flags.fast_compile_env(given)["XLA_FLAGS"] == f"--xla_force_host_platform_device_count=4 {level}"
  assert given == {"XLA_FLAGS": "--xla_force_host_platform_device_count=4"}  # a copy: the caller's is unchanged
  own = {"XLA_FLAGS": "--xla_backend_optimization_level=2"}  # a level the user set wins
  assert flags.fast_compile_env(own) == own
  # The process beside gets the environment it is given.
  b = _script("encoder_pipeline")._Beside(tmp_path / "env.log", [[sys.executable, "-c",
                                          "import os; print(os.environ['XLA_FLAGS'])"]], env=flags.fast_compile_env({}))
  assert b.wait() == 0 and (tmp_path / "env.log").read_text().split() == [level]


def _figure_pair(scene, modality, success=0.9, picture=None):
  """A hand-built (scenario, modality) entry of a modality-figure record, as fig_modalities writes them."""
  stat = {"mean": success, "ci95": [success - 0.05, success + 0.05]}
  return {"scene": scene, "modality": modality, "env_steps_per_seed": 100,
          "curves": {"step": [50, 100], "reward": [[0.1, 0.2], [0.3, 0.4]], "success": [[0.5, 0.6], [0.7, 0.8]]},
          "test": {"success_rate": stat, "normalized_steps": stat, "spl": stat},
          "trajectories_png": picture or f"modalities_runs/{scene}-{modality}.png"}


def test_combine_draws_every_cards_pairs_in_one_figure_and_refuses_two_experiments(tmp_path, capsys):
  fig = _script("fig_modalities")
  run = _figure_pair

  def record(dev, runs, seeds=2):
    (tmp_path / f"modalities_{dev}.json").write_text(json.dumps(
        {"device": dev, "seeds": seeds, "episodes": 10, "smoke": False, "runs": runs}))

  record("NVIDIA_H100_80GB_HBM3", [run("open_room", "grid"), run("complex_room", "grid")])
  record("NVIDIA_H200", [run("open_room", "image")])
  assert fig.main(["--combine", "--out", str(tmp_path)]) == 0
  for name in ("curves", "bars", "trajectories"):
    assert (tmp_path / f"modalities_{name}_all_cards.png").stat().st_size > 0
  assert "combined 3 pairs of NVIDIA_H100_80GB_HBM3, NVIDIA_H200" in capsys.readouterr().out
  assert fig._short_card("NVIDIA_H100_80GB_HBM3") == "H100" and fig._short_card("cpu-2core") == "cpu-2core"
  # The report names the figures drawn together beside each card's own.
  (tmp_path / "report").mkdir()
  (tmp_path / "report" / "modalities_H100.json").write_text(json.dumps({"smoke": False, "lines": [{
      "figure": "modality comparison (paper Fig. 3)", "scenario": "open_room", "method": "grid", "ours": "x",
      "paper": "p", "device": "H100", "files": ["modalities_bars_H100.png"], "env_steps_per_seed": 1, "seeds": 5}]}))
  assert ("Every card's pairs in one figure each: modalities_bars_all_cards.png, modalities_curves_all_cards.png, "
          "modalities_trajectories_all_cards.png") in "\n".join(_script("report").section_figures(tmp_path))
  # A pair on two cards, or records of other seeds, would make one figure of two experiments.
  record("NVIDIA_H200", [run("open_room", "grid")])
  with pytest.raises(SystemExit, match="open_room / grid is in both modalities_NVIDIA_H100_80GB_HBM3.json and "
                                       "modalities_NVIDIA_H200.json"):
    fig.main(["--combine", "--out", str(tmp_path)])
  record("NVIDIA_H200", [run("open_room", "image")], seeds=3)
  with pytest.raises(SystemExit, match="modalities_NVIDIA_H200.json was made with seeds 3"):
    fig.main(["--combine", "--out", str(tmp_path)])
  with pytest.raises(SystemExit):  # it draws; it does not train
    fig.main(["--combine", "--smoke", "--out", str(tmp_path)])


def test_report_names_the_card_a_run_was_trained_on_and_the_one_it_was_evaluated_on():
  report = _script("report")
  trained_elsewhere = Path("ppo_office_open_grid_100M_NVIDIA_H100_80GB_HBM3_eval_cpu-2core.json")
  assert report._device({"device": "cpu"}, trained_elsewhere) == "NVIDIA H100 80GB HBM3 (evaluated on 2-core CPU, model not recorded)"
  both = {"device": "cpu", "trained_on": ["NVIDIA H100 80GB HBM3", "NVIDIA H200"]}  # resumed on another card
  assert report._device(both, trained_elsewhere) == "NVIDIA H100 80GB HBM3 + NVIDIA H200 (evaluated on 2-core CPU, model not recorded)"
  assert report._device({"device": "cpu"}, Path("ppo_office_open_grid_1M_cpu-2core.json")) == "2-core CPU, model not recorded"
  assert report._device({"device": "NVIDIA H200"}, Path("ppo_open_room_grid_NVIDIA_H200.json")) == "NVIDIA H200"


def test_train_speed_splits_the_log_at_each_training_segment(tmp_path):
  # Two segments (the second a resume from step 200 on another card): each gets the median of its own points.
  rows = [{"step": s, "perf/sps": v} for s, v in ((100, 10.0), (200, 30.0), (300, 500.0), (400, 700.0), (500, 600.0))]
  (tmp_path / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows + [{"step": 500, "eval/spl": 1}]))
  segs = [{"from_step": 0, "device": "A", "platform": "gpu"}, {"from_step": 200, "device": "B", "platform": "gpu"}]
  (tmp_path / "devices.jsonl").write_text("".join(json.dumps(s) + "\n" for s in segs))
  overall, per = _script("ppo_ground_truth").train_speed(tmp_path)
  assert overall == 500.0 and [p["median_train_sps"] for p in per] == [30.0, 600.0]
  assert [p["device"] for p in per] == ["A", "B"]


def test_merge_keeps_earlier_pairs_replaces_rerun_ones_and_refuses_other_settings(tmp_path):
  fig = _script("fig_modalities")
  run = lambda scene, mod, tag: {"scene": scene, "modality": mod, "tag": tag}
  earlier = [run("complex_room", "grid", "old"), run("open_room", "image", "old"), run("open_room", "grid", "old")]
  merged = fig.merge_runs(earlier, [run("office_open", "detector", "new"), run("open_room", "grid", "new")])
  assert [(r["scene"], r["modality"], r["tag"]) for r in merged] == [
      ("open_room", "grid", "new"), ("open_room", "image", "old"), ("complex_room", "grid", "old"),
      ("office_open", "detector", "new")]
  record = {"seeds": 5, "episodes": 1000, "smoke": False}
  assert fig._earlier_runs(tmp_path / "none.json", record) == []
  (tmp_path / "m.json").write_text(json.dumps({"seeds": 3, "episodes": 1000, "smoke": False, "runs": earlier}))
  with pytest.raises(SystemExit, match="made with seeds 3; this call has seeds 5"):
    fig._earlier_runs(tmp_path / "m.json", record)
  assert fig._earlier_runs(tmp_path / "m.json", dict(record, seeds=3)) == earlier


def test_report_names_the_policy_budget_and_card_of_a_dropin(tmp_path):
  # A drop-in evaluated on the CPU under a policy trained on a GPU says both, and the policy's env steps.
  report = _script("report")
  rec = {"scene": "office_open", "device": "cpu", "policy_trained_on": ["NVIDIA H100 80GB HBM3"],
         "dropin": {"success_rate": [0.993], "success_rate_ci95": [[0.986, 0.997]], "env_steps_per_seed": 100007936,
                    "ground_truth_same_starts": [{"success_rate": 1.0}]},
         "dropin_analysis": {"code_mse": 0.0167, "last_step_in_episode": 400, "median_position_error_m_at_last_step": 0.43,
                             "gridness_fraction_within_0.2": 0.847, "heatmap_correlation_mean": 0.958}}
  (tmp_path / "encoder_office_open_100M_cpu-2core.json").write_text(json.dumps(rec))
  text = "\n".join(report.section_encoder(tmp_path))
  assert "(2-core CPU, model not recorded; the policy trained on NVIDIA H100 80GB HBM3)" in text
  assert "| drop-in encoder, office_open, policy of 100,007,936 env steps: test success | 99.3 % [98.6 %, 99.7 %] " \
         "(the policy reading the ground truth, same starts: 100.0 %) |" in text


def test_a_record_assembled_from_stages_run_elsewhere_names_the_card_that_ran_them(tmp_path):
  import jax

  pipeline, common = _script("encoder_pipeline"), _script("common")
  here = jax.devices()[0].device_kind
  gpu = {"device": "NVIDIA H100 80GB HBM3"}
  # A stage ran here: this machine, whatever the drop-in file says.
  assert pipeline._record_device({"train": 1.0}, gpu)["device"] == here
  assert pipeline._record_device({}, None)["device"] == here
  # Nothing ran here (every stage skipped): the card its dropin_eval.json names, in the results file's name too.
  row = pipeline._record_device({}, gpu)
  assert row["device"] == "NVIDIA H100 80GB HBM3" and common.device_tag(row) == "NVIDIA_H100_80GB_HBM3"


def test_report_shows_a_dropin_whose_analysis_is_missing(tmp_path):
  # A GPU call cut between the drop-in evaluation and the analysis: the success rates still go into the report.
  rec = {"scene": "office_open", "device": "NVIDIA H100 80GB HBM3", "policy_trained_on": ["NVIDIA H100 80GB HBM3"],
         "supervised_encoder": {"steps": 7800, "batch": 256, "val_median_position_error_m": 0.1197},
         "dropin": {"success_rate": [0.254, 0.879], "success_rate_ci95": [[0.228, 0.282], [0.857, 0.898]],
                    "env_steps_per_seed": 1_003_520, "ground_truth_same_starts": [{"success_rate": 0.266},
                                                                                   {"success_rate": 0.865}]},
         "dropin_analysis": None}
  (tmp_path / "encoder_office_open_1M_NVIDIA_H100_80GB_HBM3.json").write_text(json.dumps(rec))
  text = "\n".join(_script("report").section_encoder(tmp_path))
  assert "policy of 1,003,520 env steps: test success | 25.4 % [22.8 %, 28.2 %], 87.9 % [85.7 %, 89.8 %] (the " \
         "policy reading the ground truth, same starts: 26.6 %, 86.5 %) |" in text
  assert "held-out training windows (7,800 steps of 256) | 0.120 m |" in text
  assert "| analysis on fresh episodes (code MSE, decoding, gridness, heatmap correlation) | not in this record |" in text
  assert "code MSE on fresh episodes" not in text and "the policy trained on" not in text


def test_merge_record_adds_an_earlier_calls_pairs_to_the_committed_record(tmp_path):
  # fig_gpu.sh on a warm machine: the committed record lacks the pairs an earlier call there ran.
  import matplotlib.pyplot as plt
  import numpy as np

  fig = _script("fig_modalities")
  out, warm = tmp_path / "out", tmp_path / "warm"

  run = _figure_pair

  def record(where, runs, seeds=2):
    (where / "modalities_runs").mkdir(parents=True, exist_ok=True)
    for r in runs:
      plt.imsave(where / r["trajectories_png"], np.zeros((4, 4)))
    path = where / "modalities_H100.json"
    path.write_text(json.dumps({"device": "H100", "seeds": seeds, "episodes": 10, "smoke": False, "runs": runs}))
    return path

  record(out, [run("open_room", "grid", 0.9), run("complex_room", "grid", 0.5)])
  later = record(warm, [run("office_open", "grid", 0.4), run("complex_room", "grid", 0.8)])
  # The other record's pictures not copied yet: refused, saying what to copy.
  with pytest.raises(SystemExit, match="modalities_runs/office_open-grid.png not in"):
    fig.main(["--merge-record", str(later), "--out", str(out)])
  for r in ("office_open-grid", "complex_room-grid"):
    (out / "modalities_runs" / f"{r}.png").write_bytes((warm / "modalities_runs" / f"{r}.png").read_bytes())
  assert fig.main(["--merge-record", str(later), "--out", str(out)]) == 0
  merged = json.loads((out / "modalities_H100.json").read_text())
  assert [(r["scene"], r["test"]["success_rate"]["mean"]) for r in merged["runs"]] == [
      ("open_room", 0.9), ("complex_room", 0.8), ("office_open", 0.4)]  # the figure's order; the later pair wins
  assert (out / "modalities_bars_H100.png").stat().st_size > 0
  # A record of other seeds is another experiment.
  other = record(warm, [run("office_open", "grid", 0.4)], seeds=3)
  with pytest.raises(SystemExit, match="--merge-record: .*modalities_H100.json was made with seeds 2; "
                                       "this call has seeds 3"):
    fig.main(["--merge-record", str(other), "--out", str(out)])
  with pytest.raises(SystemExit):  # it merges; it does not train
    fig.main(["--merge-record", str(other), "--merge", "--out", str(out)])


def test_drop_removes_a_pair_from_one_cards_record_and_the_last_pair_removes_the_record(tmp_path, capsys):
  # A pair run again on another card: --combine refuses it until one record no longer holds it.
  import matplotlib.pyplot as plt
  import numpy as np

  fig = _script("fig_modalities")

  def run(scene, modality):  # each its own picture, so that a dropped pair's can be told from the other card's
    return _figure_pair(scene, modality, 0.5,
                        f"modalities_runs/{scene}-{modality}_{len(list(tmp_path.rglob('*.png')))}.png")

  def record(dev, runs):
    (tmp_path / "modalities_runs").mkdir(exist_ok=True)
    for r in runs:
      plt.imsave(tmp_path / r["trajectories_png"], np.zeros((4, 4)))
    path = tmp_path / f"modalities_{dev}.json"
    path.write_text(json.dumps({"device": dev, "seeds": 2, "episodes": 10, "smoke": False, "runs": runs}))
    return path

  h100 = record("H100", [run("open_room", "grid"), run("office_complex", "grid")])
  h200 = record("H200", [run("office_complex", "grid")])
  with pytest.raises(SystemExit, match="office_complex / grid is in both .* \\(--drop RECORD office_complex:grid\\)"):
    fig.main(["--combine", "--out", str(tmp_path)])
  pictures = {r["scene"]: r["trajectories_png"] for r in json.loads(h100.read_text())["runs"]}
  # A pair the record does not hold changes nothing.
  with pytest.raises(SystemExit, match="modalities_H100.json holds office_complex:grid, open_room:grid; "
                                       "not office_open:grid"):
    fig.main(["--drop", str(h100), "office_complex:grid", "office_open:grid"])
  assert len(json.loads(h100.read_text())["runs"]) == 2
  with pytest.raises(SystemExit, match="not a pair to drop"):
    fig.main(["--drop", str(h100)])
  assert fig.main(["--drop", str(h100), "office_complex:grid"]) == 0
  assert [r["scene"] for r in json.loads(h100.read_text())["runs"]] == ["open_room"]
  assert not (tmp_path / pictures["office_complex"]).exists() and (tmp_path / pictures["open_room"]).exists()
  lines = json.loads((tmp_path / "report" / "modalities_H100.json").read_text())["lines"]
  assert [(line["scenario"], line["method"]) for line in lines] == [("open_room", "grid")]
  assert fig.main(["--combine", "--out", str(tmp_path)]) == 0
  assert "combined 2 pairs of H100, H200" in capsys.readouterr().out
  # The last pair of a card gone: its record, figures and report lines go too, and --combine draws the rest.
  assert fig.main(["--drop", str(h200), "office_complex:grid"]) == 0
  assert not h200.exists() and not (tmp_path / "report" / "modalities_H200.json").exists()
  assert not list(tmp_path.glob("modalities_*_H200.png"))
  assert fig.main(["--combine", "--out", str(tmp_path)]) == 0
  with pytest.raises(SystemExit):  # it removes; it does not train
    fig.main(["--drop", str(h100), "open_room:grid", "--smoke"])


def test_report_says_where_the_gpu_time_goes_from_the_profile_and_flag_records(tmp_path):
  report = _script("report")
  assert report.section_profiles(tmp_path)[0].startswith("No profile yet")
  # 30 iterations traced, 3,000 kernels over 600 us of a 1,000 us wall; 2,400 kernels under 5 us take 240 us.
  (tmp_path / "profile_train_x.json").write_text(json.dumps({
      "device": "GPU X", "scene": "complex_room", "modality": "grid", "env_steps_per_s": 1.5e6,
      "config": {"num_envs": 4096, "rollout_length": 32}, "kernels_per_iteration": 100.0, "mean_kernel_us": 0.2,
      "device_busy_fraction": 0.6, "device_trace": {
          "kernels": 3000, "busy_us": 600.0, "by_name": [{"name": "fusion_a", "seconds": 150e-6, "mean_us": 5.0}],
          "by_length": [{"from_us": 0, "to_us": 5, "kernels": 2400, "seconds": 240e-6}]}}))
  run = lambda name, flags, steps: {"set": name, "xla_flags": flags, "record": {
      "env_steps": steps, "config": {"num_envs": 64, "rollout_length": 64}}}
  (tmp_path / "xla_gpu_flags_solve_x.json").write_text(json.dumps({
      "what": "alternated: python -m eden_jax.bench solve --scene s", "device": "GPU X", "planned_runs": 4,
      "runs": [run("base", "", 2e6), run("a", "--f", 1e6)],
      "summary": {"base": {"xla_flags": "", "runs": 1, "total_s": [40.0, 40.0]},
                  "a": {"xla_flags": "--f", "runs": 1, "total_s": [30.0, 30.0]}}}))
  prof, flags = [l for l in report.section_profiles(tmp_path) if l]
  assert "one seed at 4,096 envs x 32 steps" in prof and "1,500,000 env steps/s" in prof
  assert "100 kernels an iteration" in prof and "the device busy 60% of the wall time" in prof
  assert "kernels under 5 us: 80% of them, 40% of the busy time" in prof  # 2400/3000, 240/600
  assert "`fusion_a`, 25% of it (5 us a launch)" in prof  # 150/600
  assert "`bench solve --scene s` at 64 envs x 64 steps" in flags and "2 of 4 planned runs" in flags
  assert "base (`the defaults`, 1 run(s)): 40.0 s in all, solved after 2.00 M env steps" in flags
  assert "a (`--f`, 1 run(s)): 30.0 s in all, solved after 1.00 M env steps" in flags
  (tmp_path / "render_layout_x.json").write_text(json.dumps({
      "device": "GPU X", "platform": "gpu", "scene": "complex_room", "boxes": 33, "num_envs": 4096,
      "same_result": {"poses": 100, "ids_differ": 0, "shades_differ": 0},
      "median_frames_per_s": {"box_minor (the library's)": 1000.0, "box_major": 1500.0}}))
  layout = [l for l in report.section_profiles(tmp_path) if l][2]
  assert "argmin over its 33 boxes, laid out two ways on the GPU X" in layout and "4,096 envs" in layout
  assert "box_minor (the library's) 1,000 frames/s, box_major 1,500 frames/s" in layout
