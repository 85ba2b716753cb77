"""A run directory's files damaged as crashes and disks damage them: recovered where the damage is what a crash
leaves, a named error otherwise."""

import json

import pytest

from eden_jax.runs import RunError, read_log, truncate_log


def _log(path, rows, tail=""):
  path.write_text("".join(json.dumps(r) + "\n" for r in rows) + tail)


def test_a_torn_last_line_of_the_metrics_log_is_dropped_with_a_warning(tmp_path, capsys):
  path = tmp_path / "metrics.jsonl"
  rows = [{"step": s, "x": s / 10} for s in (64, 128, 192)]
  _log(path, rows, tail='{"step": 256, "x": 0.')  # killed mid-write: half a line, no newline
  assert read_log(path) == rows
  assert "dropping its torn last line 4" in capsys.readouterr().err
  # A resume from the checkpoint at step 128 keeps the rows up to it and leaves a whole file.
  assert truncate_log(path, 128) == rows[:2]
  assert path.read_text() == "".join(json.dumps(r) + "\n" for r in rows[:2])
  assert not list(tmp_path.glob("*.tmp"))
  # A complete JSON line without its newline is torn too (the write may have been cut after the brace).
  _log(path, rows[:1], tail=json.dumps(rows[1]))
  assert read_log(path) == rows[:1]


def test_a_damaged_line_before_the_last_is_a_named_error_and_the_file_is_left_as_it_was(tmp_path):
  path = tmp_path / "metrics.jsonl"
  text = json.dumps({"step": 64}) + "\n\x00\x17garbage\n" + json.dumps({"step": 192}) + "\n"
  path.write_text(text)
  with pytest.raises(RunError, match=r"metrics.jsonl: line 2 is not a JSON object"):
    truncate_log(path, 128)
  assert path.read_text() == text


def test_train_resumes_a_run_whose_metrics_log_ends_in_a_torn_line(tmp_path, capsys):
  from eden_jax import train

  tiny = ["--scene", "open_room", "--num-envs", "8", "--rollout-length", "8", "--minibatch-size", "32",
          "--iterations-per-call", "2", "--checkpoint-every", "1", "--eval-episodes", "4", "--max-steps", "30"]
  run = tmp_path / "r"
  assert train.main([*tiny, "--run-dir", str(run), "--total-steps", "128"]) == 0
  metrics = run / "metrics.jsonl"
  with metrics.open("a") as f:
    f.write('{"step": 192, "train/succ')  # what a process killed mid-write leaves
  capsys.readouterr()
  assert train.main(["--resume", str(run), "--total-steps", "256"]) == 0
  assert "dropping its torn last line" in capsys.readouterr().err
  rows = read_log(metrics)  # whole again: every line JSON, ending in a newline
  assert metrics.read_text().endswith("\n") and max(r["step"] for r in rows) == 256
  assert [r["step"] for r in rows if "iteration" in r] == [128, 256]
