"""The bench CLI on the CPU: it runs, writes the JSON it promises, and names bad input."""

import json

import pytest

from eden_jax import bench


def test_bench_online_times_settings_against_one_baseline(tmp_path, capsys):
  out = tmp_path / "online.json"
  bench.main(["online", "--scene", "open_room", "--num-envs", "16", "--iterations", "1", "--repeats", "1",
              "--settings", "8:1:1", "0:1:2:4", "--out", str(out)])
  rec = json.loads(out.read_text())
  gt = rec["ground_truth"]
  assert gt["config"]["encoder"] == "none" and len(rec["settings"]) == 2
  for row, (envs, mb, explore) in zip(rec["settings"], ((8, 1, 0), (0, 2, 4))):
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


@pytest.mark.parametrize("args, message", [
    (["online", "--settings", "1024-1-1"], "ENVS:EPOCHS:MINIBATCHES"),
    (["render", "--num-envs", "0"], "--num-envs"),
    (["cache", "--processes", "0"], "--processes"),
])
def test_bench_bad_input_exits_2(args, message, capsys):
  with pytest.raises(SystemExit) as e:
    bench.main(args)
  assert e.value.code == 2 and message in capsys.readouterr().err
