"""A run directory's files damaged as crashes and disks damage them: recovered where the damage is what a crash
leaves, a named error otherwise."""

import json
import shutil

import jax
import numpy as np
import pytest

from eden_jax.runs import RunError, load_run, read_log, truncate_log

DAMAGES = ("truncated", "garbage", "missing")


def _damage(path, how):
  data = path.read_bytes()
  if how == "truncated":
    path.write_bytes(data[: len(data) // 2])
  elif how == "garbage":
    path.write_bytes(bytes(np.random.default_rng(len(data)).integers(0, 256, max(len(data), 64), dtype=np.uint8)))
  else:
    path.unlink()


def _files(folder):
  """Every file under `folder` and its bytes: what "left as it was" compares."""
  return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _leaves(state):
  return [np.asarray(x) for x in jax.tree.leaves(state)]


@pytest.fixture(scope="module")
def trained(tiny_run):
  """conftest's shared tiny run (checkpoints at 128 and 256 env steps, eval.json; the tests damage copies of it)
  and the states of both checkpoints as restored from the undamaged folder."""
  from eden_jax.ppo import checkpoint

  ref = load_run(tiny_run)
  like = ref.trainer.abstract_seeds(ref.cfg.ppo.seeds)
  states = {s: _leaves(checkpoint.restore(checkpoint.manager(tiny_run), like, s)[1]) for s in (128, 256)}
  return tiny_run, states, like


def _copy(trained, tmp_path):
  run = tmp_path / "run"
  shutil.copytree(trained[0], run)
  return run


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


def test_train_resumes_a_run_whose_metrics_log_ends_in_a_torn_line(trained, tmp_path, capsys):
  from eden_jax import train

  run = _copy(trained, tmp_path)
  metrics = run / "metrics.jsonl"
  with metrics.open("a") as f:
    f.write('{"step": 320, "train/succ')  # what a process killed mid-write leaves
  with (run / "devices.jsonl").open("a") as f:
    f.write('{"from_step": 2')
  capsys.readouterr()
  assert train.main(["--resume", str(run), "--total-steps", "384"]) == 0
  err = capsys.readouterr().err
  assert "metrics.jsonl: dropping its torn last line" in err and "devices.jsonl: dropping its torn last line" in err
  rows = read_log(metrics)  # whole again: every line JSON, ending in a newline
  assert metrics.read_text().endswith("\n") and max(r["step"] for r in rows) == 384
  assert [r["step"] for r in rows if "iteration" in r] == [128, 256, 384]
  assert [r["from_step"] for r in read_log(run / "devices.jsonl")] == [0, 256]


def test_every_file_of_a_checkpoint_damaged_either_restores_the_same_state_or_falls_back(trained, tmp_path, capsys):
  """Each file of the newest checkpoint truncated, overwritten or missing: the state restored is the undamaged
  one of the step it names (256, when that file is not read for the state; else 128, with a warning), never
  other numbers; and reading changes nothing in the folder."""
  from eden_jax.ppo import checkpoint

  base, states, like = trained
  newest = sorted(p.relative_to(base) for p in (base / "checkpoints" / "256").rglob("*") if p.is_file())
  assert len(newest) >= 8
  fell_back = set()
  for rel in newest:
    for how in DAMAGES:
      run = tmp_path / f"{how}"
      shutil.rmtree(run, ignore_errors=True)
      shutil.copytree(base, run)
      _damage(run / rel, how)
      before = _files(run)
      capsys.readouterr()
      step, state = checkpoint.restore(checkpoint.manager(run), like)  # what load_run and a resume call
      err = capsys.readouterr().err
      assert step in (128, 256), (rel, how)
      assert all(np.array_equal(a, b) for a, b in zip(_leaves(state), states[step], strict=True)), (rel, how)
      if step == 128:
        fell_back.add(str(rel))
        assert "checkpoints/256: " in err and "falling back to the checkpoint at step 128" in err, (rel, how)
      else:
        assert "falling back" not in err
      assert _files(run) == before, (rel, how)
  # The state's own files are among those whose damage is caught (its metadata, manifest and data).
  assert {"checkpoints/256/state/_METADATA", "checkpoints/256/state/manifest.ocdbt"} <= fell_back
  # load_run reads a damaged folder the same way, and leaves it as it was too.
  _damage(run / "checkpoints" / "256" / "state" / "_METADATA", "truncated")
  before = _files(run)
  assert load_run(run).step == 128 and _files(run) == before


def test_a_resume_past_a_damaged_checkpoint_moves_it_aside_and_trains_again_from_the_one_before(trained, tmp_path,
                                                                                               capsys):
  from eden_jax import train
  from eden_jax.ppo import checkpoint

  run = _copy(trained, tmp_path)
  _damage(run / "checkpoints" / "256" / "state" / "manifest.ocdbt", "garbage")
  damaged = _files(run / "checkpoints" / "256")
  capsys.readouterr()
  assert train.main(["--resume", str(run)]) == 0
  err = capsys.readouterr().err
  assert "falling back to the checkpoint at step 128" in err and "checkpoints_damaged/256" in err
  assert _files(run / "checkpoints_damaged" / "256") == damaged  # kept, byte for byte
  assert checkpoint.manager(run).all_steps() == [128, 256]
  again = load_run(run)
  assert again.step == 256 and "falling back" not in capsys.readouterr().err
  # Retrained from 128 on the same program and keys: the state of the undamaged run at 256, bit for bit.
  assert all(np.array_equal(a, b) for a, b in zip(_leaves(again.state), trained[1][256], strict=True))
  assert [r["step"] for r in read_log(run / "metrics.jsonl") if "iteration" in r] == [128, 256]


def test_no_checkpoint_that_restores_is_a_named_error_and_leaves_the_folder_as_it_was(trained, tmp_path, capsys):
  from eden_jax import evaluate, render, train

  run = _copy(trained, tmp_path)
  for step in (128, 256):
    _damage(run / "checkpoints" / str(step) / "state" / "_METADATA", "truncated")
  before = _files(run)
  for main in (lambda: evaluate.main([str(run), "--episodes", "2"]), lambda: render.main([str(run)]),
               lambda: train.main(["--resume", str(run)])):
    capsys.readouterr()
    assert main() == 2
    err = capsys.readouterr().err
    assert "no checkpoint restores" in err and "checkpoints/256: " in err and "checkpoints/128: " in err, err
    assert "Traceback" not in err
    assert _files(run) == before
  with pytest.raises(RunError, match="no checkpoint restores"):
    load_run(run)


@pytest.mark.parametrize("how", DAMAGES)
def test_a_damaged_config_json_is_read_from_the_checkpoints_copy_and_a_resume_writes_it_anew(trained, tmp_path,
                                                                                            capsys, how):
  from eden_jax import train

  run = _copy(trained, tmp_path)
  good = (run / "config.json").read_text()
  _damage(run / "config.json", how)
  before = _files(run)
  capsys.readouterr()
  restored = load_run(run)
  assert "using the copy in" in capsys.readouterr().err
  assert restored.cfg.to_json() + "\n" == good and restored.step == 256
  assert _files(run) == before  # read-only: nothing written
  if how == "garbage":  # the finished run: a resume only evaluates it again, and writes config.json whole
    assert train.main(["--resume", str(run)]) == 0
    written = json.loads((run / "config.json").read_text())
    assert written["run"].pop("run_dir") == str(run)  # a resume names the folder it is in (this is a copy)
    expect = json.loads(good)
    expect["run"].pop("run_dir")
    assert written == expect


def test_a_config_json_without_a_readable_copy_is_a_named_error(trained, tmp_path, capsys):
  from eden_jax import evaluate, render, train

  run = _copy(trained, tmp_path)
  _damage(run / "config.json", "garbage")
  for step in (128, 256):
    _damage(run / "checkpoints" / str(step) / "config" / "metadata", "missing")
  before = _files(run)
  for main in (lambda: evaluate.main([str(run)]), lambda: render.main([str(run)]),
               lambda: train.main(["--resume", str(run)])):
    capsys.readouterr()
    assert main() == 2
    err = capsys.readouterr().err
    assert "config.json is unreadable, truncated or overwritten" in err and "no checkpoint holds" in err, err
    assert "Traceback" not in err and _files(run) == before
  (run / "config.json").unlink()
  with pytest.raises(RunError, match="no config.json there"):
    load_run(run)


@pytest.mark.parametrize("name", ["metrics.jsonl", "devices.jsonl"])
def test_a_log_damaged_before_its_last_line_stops_a_resume_before_it_writes_anything(trained, tmp_path, capsys,
                                                                                    name):
  from eden_jax import train

  run = _copy(trained, tmp_path)
  path = run / name
  lines = path.read_text().splitlines(keepends=True)
  path.write_text("\x00\x17 overwritten\n" + "".join(lines))
  before = _files(run)
  capsys.readouterr()
  assert train.main(["--resume", str(run), "--total-steps", "384"]) == 2
  err = capsys.readouterr().err
  assert f"{name}: line 1 is not a JSON object" in err and "Traceback" not in err
  assert _files(run) == before
  # What reads no log opens the run as before.
  assert load_run(run).step == 256


@pytest.mark.parametrize("how", DAMAGES)
def test_the_logs_and_eval_json_are_not_needed_to_open_a_run_and_evaluate_writes_eval_json_whole(trained, tmp_path,
                                                                                              capsys, how):
  from eden_jax import evaluate

  run = _copy(trained, tmp_path)
  good = json.loads((run / "eval.json").read_text())
  for name in ("metrics.jsonl", "devices.jsonl", "eval.json"):
    _damage(run / name, how)
  assert load_run(run).step == 256
  if how == "garbage":
    assert evaluate.main([str(run)]) == 0
    again = json.loads((run / "eval.json").read_text())  # the same test episodes: the same record
    assert again["per_seed"] == good["per_seed"]
    assert not list(run.glob("*.tmp"))


def test_a_missing_checkpoints_folder_of_a_run_that_trained_is_not_silently_restarted(trained, tmp_path, capsys):
  from eden_jax import evaluate, train

  run = _copy(trained, tmp_path)
  shutil.rmtree(run / "checkpoints")
  before = _files(run)
  for main, says in ((lambda: train.main(["--resume", str(run)]), "checkpoints/ is missing, but metrics.jsonl"),
                     (lambda: evaluate.main([str(run)]), "has no checkpoint (no checkpoints/ folder)")):
    capsys.readouterr()
    assert main() == 2
    err = capsys.readouterr().err
    assert says in err and "Traceback" not in err
    assert _files(run) == before and not (run / "checkpoints").exists()


@pytest.mark.parametrize("name", ["encoder.json", "params.npz"])
@pytest.mark.parametrize("how", DAMAGES)
def test_a_damaged_encoder_folder_is_a_named_error(tmp_path, name, how):
  from eden_jax.encoder.store import EncoderCheckpointError, load_encoder, save_encoder
  from eden_jax.networks.grid_encoder import EncoderConfig, init_encoder

  cfg = EncoderConfig()
  _, params = init_encoder(jax.random.PRNGKey(0), cfg, 40)
  folder = save_encoder(tmp_path / "enc", params, cfg, 40, "open_room")
  _damage(folder / name, how)
  expect = {"missing": "expected a folder with encoder.json and params.npz",
            "encoder.json": "encoder.json is unreadable", "params.npz": "params.npz is truncated or not an .npz"}
  with pytest.raises(EncoderCheckpointError, match=expect["missing" if how == "missing" else name]):
    load_encoder(folder)


def test_the_cli_falls_back_quietly_past_a_checkpoint_whose_data_is_overwritten(trained, tmp_path):
  """In a process of its own, as a user runs it: two warnings on stderr and the evaluation, not the tracebacks
  orbax's abandoned reads of the damaged checkpoint would print."""
  import subprocess
  import sys

  run = _copy(trained, tmp_path)
  data = max((run / "checkpoints" / "256" / "state").rglob("d/*"), key=lambda p: p.stat().st_size)
  _damage(data, "garbage")
  out = subprocess.run([sys.executable, "-m", "eden_jax.evaluate", str(run), "--name", "again"],
                       capture_output=True, text=True, timeout=600, check=False)
  assert out.returncode == 0, out.stderr
  lines = out.stderr.strip().splitlines()
  assert len(lines) == 2 and "falling back to the checkpoint at step 128" in lines[1], out.stderr
  assert "Traceback" not in out.stderr and (run / "again.json").is_file()
