"""The bench CLI on the CPU: it runs, writes the JSON it promises, and names bad input."""

import json

import pytest

from eden_jax import bench


def test_bench_online_times_settings_against_one_baseline(tmp_path, capsys):
  out = tmp_path / "online.json"
  # One setting that changes every number the default leaves alone (a program each: the baseline and it).
  bench.main(["online", "--scene", "open_room", "--num-envs", "16", "--iterations", "1", "--repeats", "1",
              "--settings", "8:1:2:4", "--out", str(out)])
  rec = json.loads(out.read_text())
  gt = rec["ground_truth"]
  assert gt["config"]["encoder"] == "none" and len(rec["settings"]) == 1
  for row, (envs, mb, explore) in zip(rec["settings"], ((8, 2, 4),)):
    c = row["online"]["config"]
    assert (c["encoder"], c["encoder_envs"], c["encoder_minibatches"], c["encoder_explore_envs"], c["num_envs"]) == (
        "online", envs, mb, explore, 16)
    assert row["time_per_env_step_ratio_online_over_ground_truth"] == pytest.approx(
        gt["env_steps_per_s"] / row["online"]["env_steps_per_s"])


def test_bench_cache_later_processes_load_every_program_the_first_compiled(tmp_path):
  # Deterministic, not timed: the second process (another PYTHONHASHSEED) adds no cache entry, so it compiled
  # nothing new, and it trains to the same result.
  out = tmp_path / "cache.json"
  bench.main(["cache", "--train-args", "--scene open_room --num-envs 8 --rollout-length 8 --minibatch-size 32 "
              "--total-steps 128 --eval-episodes 4", "--out", str(out)])
  rows = json.loads(out.read_text())["rows"]
  assert [r["python_hash_seed"] for r in rows] == [1, 2]
  assert rows[0]["cache_entries_after"] > 0 and rows[1]["cache_entries_after"] == rows[0]["cache_entries_after"]
  assert rows[1]["success_rate"] == rows[0]["success_rate"]


def test_bench_smokes_times_each_script_in_turn_with_o3_right_after(tmp_path, monkeypatch):
  # Stand-in scripts (the real smokes run in tests/test_experiments.py): each logs its options and XLA_FLAGS.
  log = tmp_path / "log.txt"
  monkeypatch.setenv("BENCH_SMOKE_LOG", str(log))
  monkeypatch.delenv("XLA_FLAGS", raising=False)
  for name in ("fig_modalities", "encoder_pipeline"):
    (tmp_path / f"{name}.py").write_text(
        "import os, sys, time\ntime.sleep(0.2)\n"
        "open(os.environ['BENCH_SMOKE_LOG'], 'a').write(f\"{sys.argv[1:4]} {os.environ.get('XLA_FLAGS')}\\n\")\n")
  rec = bench.bench_smokes(["fig_modalities", "encoder_pipeline"], 2, True, experiments=tmp_path)
  assert [(r["script"], r["repeat"], r["xla_opt_level"]) for r in rec["rows"]] == [
      (s, k, level) for k in (0, 1) for s in ("fig_modalities", "encoder_pipeline") for level in (0, 3)]
  assert all(r["wall_s"] >= 0.2 for r in rec["rows"])
  lines = log.read_text().splitlines()
  assert lines[0].startswith("['--smoke', '--out'") and lines[0].endswith(" None")  # the script sets its own
  assert lines[1].endswith(" --xla_backend_optimization_level=3")
  assert lines[2].startswith("['--smoke', '--results'")
  assert set(rec["summary"]) == {"fig_modalities -O0", "fig_modalities -O3", "encoder_pipeline -O0",
                                 "encoder_pipeline -O3"}
  (tmp_path / "ppo_ground_truth.py").write_text("import sys\nsys.exit(3)\n")
  with pytest.raises(RuntimeError, match="ppo_ground_truth.py --smoke .* exited 3"):
    bench.bench_smokes(["ppo_ground_truth"], 1, False, experiments=tmp_path)
  # A level set beforehand would win in the script and mislabel the rows.
  monkeypatch.setenv("XLA_FLAGS", "--xla_backend_optimization_level=2")
  with pytest.raises(ValueError, match="sets --xla_backend_optimization_level already"):
    bench.bench_smokes(["fig_modalities"], 1, False, experiments=tmp_path)


@pytest.mark.parametrize("args, message", [
    (["online", "--settings", "1024-1-1"], "ENVS:EPOCHS:MINIBATCHES"),
    (["render", "--num-envs", "0"], "--num-envs"),
    (["cache", "--processes", "0"], "--processes"),
    (["smokes", "--repeats", "0"], "--repeats"),
    (["recurrent", "--unrolls", "0"], "--unrolls"),
    (["solve", "--threshold", "0"], "--threshold"),
    (["controller", "nowhere", "--steps", "10"], "--steps"),
])
def test_bench_bad_input_exits_2(args, message, capsys):
  with pytest.raises(SystemExit) as e:
    bench.main(args)
  assert e.value.code == 2 and message in capsys.readouterr().err


def test_a_record_goes_to_a_file_or_into_a_folder(tmp_path):
  from eden_jax.bench import _write

  assert _write(tmp_path, "bench_x", {"a": 1}, quiet=True) == tmp_path / "bench_x.json"  # an existing folder
  assert _write(tmp_path / "new", "bench_y", {"a": 2}, quiet=True) == tmp_path / "new" / "bench_y.json"
  assert _write(tmp_path / "r.json", "bench_z", {"a": 3}, quiet=True) == tmp_path / "r.json"
  assert json.loads((tmp_path / "r.json").read_text()) == {"a": 3} and not list(tmp_path.glob("*.tmp"))


def test_the_env_bench_names_the_sensors_it_computes():
  # "all" grew the camera's visual features; "vector" is every sensor but those (what "all" meant before).
  from eden_jax.envs.sensors import SENSOR_NAMES

  every, vector = bench.bench_env_sensors("all"), bench.bench_env_sensors("vector")
  assert "visual" in every and "visual" not in vector and set(every) - set(vector) == {"visual"}
  assert set(every) == set(SENSOR_NAMES) - {"velocity", "image"}
  assert bench.bench_env_sensors("modality") == ()


def test_bench_solve_stops_at_the_threshold_and_times_each_stage(tmp_path):
  import subprocess
  import sys

  # Its own process (the bench turns jax's cache off in it); 8 test episodes after each iteration, at most 3.
  out = subprocess.run([sys.executable, "-m", "eden_jax.bench", "solve", "--scene", "open_room", "--threshold", "1e-9",
                        "--eval-every", "1", "--episodes", "8", "--max-iterations", "3", "--num-envs", "8",
                        "--rollout-length", "8", "--minibatch-size", "32",
                        "--out", str(tmp_path / "solve.json")], capture_output=True, text=True, timeout=600)
  assert out.returncode == 0, out.stderr[-2000:]
  rec = json.loads((tmp_path / "solve.json").read_text())
  curve = [c["success"] for c in rec["success_curve"]]
  assert len(curve) == rec["evaluations"] and rec["env_steps"] == rec["evaluations"] * 8 * 8
  assert all(c < 1e-9 for c in curve[:-1])  # it went on only while below the threshold
  assert rec["solved"] == (curve[-1] >= 1e-9) and (rec["solved"] or len(curve) == 3)  # it stopped at it, or at the end
  sec = rec["seconds"]
  assert all(v > 0 for v in sec.values()) and sec["total"] >= sec["compile"] + sec["solve"]


def test_the_sb3_miniworld_tool_names_what_it_lacks_and_refuses_bad_counts():
  """tools/sb3_miniworld.py: bad counts are argparse's exit 2 before anything imports; without its extra (the test
  extras have no SB3, MiniWorld or torch) it says which install it needs, with a non-zero exit and no traceback."""
  import subprocess
  import sys
  from pathlib import Path

  tool = Path(__file__).resolve().parents[1] / "tools" / "sb3_miniworld.py"
  for flag in ("--sb3-steps", "--pairs"):
    bad = subprocess.run([sys.executable, str(tool), flag, "0"], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "must be positive" in bad.stderr, flag
  try:
    import miniworld  # noqa: F401
    import stable_baselines3  # noqa: F401
    return  # the extra is installed here: nothing to refuse
  except Exception:
    pass
  run = subprocess.run([sys.executable, str(tool)], capture_output=True, text=True, timeout=120)
  assert run.returncode == 1 and "pip install -e '.[miniworld]'" in run.stderr and "Traceback" not in run.stderr


def test_the_report_gives_the_median_of_the_sb3_miniworld_pairs_and_each_pair(tmp_path):
  """A record of tools/sb3_miniworld.py --pairs 3 (numbers made up here): the report names the median ratio of the
  pairs (hand-computed: ratios 100, 120, 90 -> 100) and every pair's own figures."""
  import importlib.util
  from pathlib import Path

  spec = importlib.util.spec_from_file_location("report", Path(__file__).resolve().parents[1] / "experiments" / "report.py")
  report = importlib.util.module_from_spec(spec)
  spec.loader.exec_module(report)

  def pair(eden, sb3):
    return {"sb3_miniworld": {"env_steps_per_s": sb3, "num_envs": 10, "vec_env": "subproc",
                              "versions": {"stable_baselines3": "2.9.2", "miniworld": "2.1.0", "torch": "2.13.0"}},
            "eden_jax": {"env_steps_per_s": eden, "num_envs": 64, "compile_s": 5.0, "platform": "cpu",
                         "cpu_count": 2, "cpu_model": "AMD EPYC"},
            "ratio": eden / sb3}

  pairs = [pair(50_000, 500), pair(60_000, 500), pair(45_000, 500)]
  rec = {**pairs[0], "ratio": 100.0, "pairs": pairs}
  (tmp_path / "sb3_miniworld_cpu-2core.json").write_text(json.dumps(rec))
  text = "\n".join(report.section_sb3_miniworld(tmp_path))
  assert "100x on the 2-core CPU, AMD EPYC, the median of 3 pairs" in text
  assert "100x (50.0 k / 500), 120x (60.0 k / 500), 90x (45.0 k / 500)" in text
  assert "| 50,000 (compile 5.0 s apart) |" in text and "measured 500-500 env steps/s" in text


def _tool(name):
  import importlib.util
  from pathlib import Path

  path = Path(__file__).resolve().parents[1] / "tools" / f"{name}.py"
  spec = importlib.util.spec_from_file_location(name, path)
  mod = importlib.util.module_from_spec(spec)
  spec.loader.exec_module(mod)
  return mod


def test_profile_train_reads_the_device_streams_of_a_trace():
  """tools/profile_train.py's summary of a hand-made trace: two device streams whose kernels overlap, a per-op
  line on the device that repeats them, and the host's events, neither of which counts."""
  m = lambda pid, tid, kind, name: {"ph": "M", "pid": pid, "tid": tid, "name": kind, "args": {"name": name}}
  x = lambda pid, tid, name, ts, dur: {"ph": "X", "pid": pid, "tid": tid, "name": name, "ts": ts, "dur": dur}
  trace = {"traceEvents": [
      m(1, 0, "process_name", "/host:CPU"), m(2, 0, "process_name", "/device:GPU:0"),
      m(2, 7, "thread_name", "Stream #7(Compute)"), m(2, 8, "thread_name", "Stream #8(Compute)"),
      m(2, 9, "thread_name", "XLA Ops"), m(1, 1, "thread_name", "python"),
      x(2, 7, "fusion_a", 0, 4), x(2, 7, "fusion_a", 10, 2), x(2, 7, "gemm", 20, 150),
      x(2, 8, "fusion_b", 2, 7),  # overlaps fusion_a's [0, 4): the union of [0, 4) and [2, 9) is 9 us
      x(2, 9, "fusion_a", 0, 4), x(1, 1, "PjitFunction", 0, 500)]}
  s = _tool("profile_train").device_summary(trace, top=2)
  assert s["device_threads"] == ["Stream #7(Compute)", "Stream #8(Compute)"]
  assert s["kernels"] == 4
  assert s["busy_us"] == 9 + 2 + 150 and s["span_us"] == 170
  assert s["by_name"] == [{"name": "gemm", "count": 1, "seconds": 150e-6, "mean_us": 150.0},
                          {"name": "fusion_b", "count": 1, "seconds": 7e-6, "mean_us": 7.0}]  # fusion_a: 6 us
  assert [(b["kernels"], b["seconds"]) for b in s["by_length"]] == [(2, 6e-6), (1, 7e-6), (0, 0), (1, 150e-6)]
  # A trace without device streams (XLA's CPU runtime) says so instead of counting host threads.
  assert _tool("profile_train").device_summary({"traceEvents": trace["traceEvents"][:1] + trace["traceEvents"][-1:]}) \
      == {"device_threads": []}


def test_xla_flags_rounds_names_bad_sets_and_sums_each_sets_runs():
  tool = _tool("xla_flags_rounds")
  for bad in (["--set", "noequals"], ["--set", "a=", "--set", "a=--x"], ["--set", "a=", "--rounds", "0"],
              ["--set", "a=", "--bench", "train --out x.json"]):
    with pytest.raises(SystemExit) as e:
      tool.main([*bad, *([] if "--bench" in bad else ["--bench", "train"]), "--out", "unused.json"])
    assert e.value.code == 2
  run = lambda name, c, s, total=None: {"set": name, "xla_flags": f"--{name}", "record": {
      "compile_s": c, "env_steps_per_s": s, **({"seconds": {"total": total}} if total else {})}}
  got = tool.summary([run("base", 9.0, 100.0), run("a", 5.0, 90.0, 20.0), run("base", 7.0, 120.0),
                      run("a", 6.0, 95.0, 18.0)])
  assert list(got) == ["base", "a"]  # the baseline first, as given
  assert got["base"] == {"xla_flags": "--base", "runs": 2, "compile_s": [7.0, 9.0], "env_steps_per_s": [100.0, 120.0]}
  assert got["a"]["total_s"] == [18.0, 20.0] and got["a"]["compile_s"] == [5.0, 6.0]


@pytest.mark.parametrize("backend, envs, rollout", [("cpu", 64, 64), ("gpu", 4096, 32)])
def test_the_benches_time_the_fast_preset_sized_for_the_backend_they_run_on(monkeypatch, backend, envs, rollout):
  """bench train and tools/profile_train.py share `bench.train_config`, bench solve has `bench.solve_config`: on a GPU
  the fast preset is 4,096 envs x 32 steps (a profile and the cold solve once timed the CPU's 64 x 64 on a GPU)."""
  monkeypatch.setattr(bench.jax, "default_backend", lambda: backend)
  cfg = bench.train_config("fast", "complex_room", "grid", 1, 3, {})
  assert (cfg.ppo.num_envs, cfg.ppo.rollout_length, cfg.run.iterations_per_call) == (envs, rollout, 3)
  cfg = bench.solve_config("complex_room", "grid", 7, {})
  assert (cfg.ppo.num_envs, cfg.ppo.rollout_length, cfg.ppo.num_seeds, cfg.ppo.seed) == (envs, rollout, 1, 7)
  cfg = bench.solve_config("complex_room", "grid", 0, {"num_envs": 64, "rollout_length": 64, "minibatch_size": 1024})
  assert (cfg.ppo.num_envs, cfg.ppo.rollout_length) == (64, 64)  # the other size, asked for


def test_xla_flags_rounds_writes_what_finished_after_every_run(tmp_path):
  """A call cut short keeps its finished runs: the record is rewritten after each (here two of the four planned)."""
  import argparse

  tool = _tool("xla_flags_rounds")
  args = argparse.Namespace(rounds=2, sets=[("base", ""), ("a", "--x")], bench="train", out=tmp_path / "r.json")
  runs = [{"set": "base", "round": 1, "xla_flags": "", "record": {"device": "d", "compile_s": 9.0}}]
  tool.write(args, runs)
  runs.append({"set": "a", "round": 1, "xla_flags": "--x", "record": {"device": "d", "compile_s": 5.0}})
  tool.write(args, runs)
  rec = json.loads(args.out.read_text())
  assert rec["planned_runs"] == 4 and [r["set"] for r in rec["runs"]] == ["base", "a"]
  assert rec["summary"]["a"]["compile_s"] == [5.0, 5.0] and rec["device"] == "d"
  assert [p.name for p in tmp_path.iterdir()] == ["r.json"]  # no temporary file left beside it


def test_render_layout_finds_both_layouts_give_the_same_image_and_times_each(tmp_path):
  """tools/render_layout.py (a GPU experiment): the box-major variant's ids and shades equal the library's
  render_ids at random poses, and each layout gets its frames/s; bad counts are argparse's exit 2."""
  tool = _tool("render_layout")
  out = tmp_path / "layout.json"
  assert tool.main(["--scene", "open_room", "--num-envs", "2", "--frames", "1", "--rounds", "1", "--poses", "40",
                    "--out", str(out)]) == 0
  rec = json.loads(out.read_text())
  assert rec["same_result"] == {"poses": 40, "ids_differ": 0, "shades_differ": 0}
  assert set(rec["median_frames_per_s"]) == {"box_minor (the library's)", "box_major"}
  assert all(v > 0 for v in rec["median_frames_per_s"].values()) and rec["num_envs"] == 2
  with pytest.raises(SystemExit) as e:
    tool.main(["--frames", "0", "--out", str(out)])
  assert e.value.code == 2


def test_suite_compiles_sums_a_hand_written_record_by_kind_program_and_file(tmp_path):
  """tools/suite_compiles.py's summary of two workers' records written by hand: the tracing lines grouped as one
  kind, programs listed only above 0.5 s a compile on average, files summed from their tests."""
  tool = _tool("suite_compiles")
  (tmp_path / "gw0.json").write_text(json.dumps({
      "tests/test_a.py::t1": {"XLA compilation|jit(many)": [2, 8.0], "tracing many|jit": [2, 3.0],
                              "XLA compilation|jit(add)": [10, 0.3]},
      "tests/test_a.py::t2": {"XLA compilation|jit(step)": [1, 1.5]}}))
  (tmp_path / "gw1.json").write_text(json.dumps({
      "tests/test_b.py::t3": {"XLA compilation|jit(many)": [1, 4.0], "tracing step|jit": [1, 0.5]}}))
  lines = [l.split() for l in tool.summary(tmp_path).splitlines()]
  assert lines[0][:2] == ["3", "tests;"]
  kinds = {l[1]: float(l[0]) for l in lines[1:3]}
  assert kinds == {"XLA": 8.0 + 0.3 + 1.5 + 4.0, "tracing": 3.5}  # "XLA compilation": its first word
  at = lambda title: next(i for i, l in enumerate(lines) if l[0] == title)
  programs = {l[2]: (float(l[0]), int(l[1])) for l in lines[at("programs") + 1:at("compile")]}
  assert programs == {"jit(many)": (12.0, 3), "jit(step)": (1.5, 1)}  # jit(add): 0.03 s a compile, left out
  files = {l[1]: float(l[0]) for l in lines[at("compile") + 1:]}
  assert files == {"tests/test_a.py": pytest.approx(9.8), "tests/test_b.py": 4.0}
