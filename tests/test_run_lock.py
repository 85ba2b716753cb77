"""One writer per run directory: a second `train` there is refused, naming the holder; a lock left by a killed
process is stale and taken over."""

import os
import signal
import subprocess
import sys

import pytest

from eden_jax import train
from eden_jax.runs import LOCK_FILE, RunInUse, run_lock

HOLD = ("import sys, time\nfrom pathlib import Path\nfrom eden_jax.runs import run_lock\n"
        "with run_lock(Path(sys.argv[1])):\n  print('locked', flush=True)\n  time.sleep(600)\n")


def _holder(run_dir):
  proc = subprocess.Popen([sys.executable, "-c", HOLD, str(run_dir)], stdout=subprocess.PIPE, text=True,
                          env={**os.environ, "JAX_PLATFORMS": "cpu"})
  assert proc.stdout.readline().strip() == "locked"
  return proc


def test_a_second_writer_is_refused_and_a_killed_holders_lock_is_taken_over(tmp_path, capsys):
  run = tmp_path / "r"
  holder = _holder(run)
  try:
    with pytest.raises(RunInUse, match=rf"in use by pid {holder.pid} on "):
      with run_lock(run):
        pass
    # The CLI: exit 2 with the message, before anything is compiled or written.
    assert train.main(["--scene", "open_room", "--run-dir", str(run), "--num-envs", "8", "--rollout-length", "8",
                       "--minibatch-size", "32", "--total-steps", "64"]) == 2
    err = capsys.readouterr().err
    assert f"in use by pid {holder.pid}" in err and "Traceback" not in err
    assert sorted(p.name for p in run.iterdir()) == [LOCK_FILE]  # no config.json, no checkpoints
  finally:
    holder.send_signal(signal.SIGKILL)
    holder.wait()
  assert f"pid {holder.pid}" in (run / LOCK_FILE).read_text()  # what the killed process left
  with run_lock(run):  # no process holds it: stale, taken over
    assert f"pid {os.getpid()}" in (run / LOCK_FILE).read_text()
  assert "no longer holds it; taking it over" in capsys.readouterr().err
  assert (run / LOCK_FILE).read_text() == ""  # released cleanly
  with run_lock(run):  # and a clean release is not reported as stale
    pass
  assert "taking it over" not in capsys.readouterr().err
