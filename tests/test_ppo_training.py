"""The jitted PPO loop: learning, determinism, resume, seeds, the CLI and its errors."""

import json
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from eden_jax import api, evaluate, evaluation, machine, train
from eden_jax.envs import make_env
from eden_jax.ppo import checkpoint
from eden_jax.ppo.config import preset
from eden_jax.ppo.training import Trainer

TINY = ["--num-envs", "8", "--rollout-length", "8", "--minibatch-size", "32", "--iterations-per-call", "2",
        "--checkpoint-every", "1", "--eval-episodes", "8", "--max-steps", "50"]


@pytest.fixture(scope="module")
def tiny_trainer():
  cfg = preset("fast", "cpu", num_envs=8, rollout_length=8, minibatch_size=32, max_steps=50)
  return Trainer(make_env("open_room", max_steps=50), cfg)


def _leaves_equal(a, b, atol=0.0):
  return all(np.allclose(np.asarray(x), np.asarray(y), atol=atol, rtol=0) for x, y in
             zip(jax.tree.leaves(a), jax.tree.leaves(b)))


def test_a_tiny_run_on_open_room_raises_the_return():
  cfg = preset("fast", "cpu", scene="open_room")
  tr = Trainer(make_env("open_room"), cfg)
  ts = tr.init_seeds([0])
  returns = []
  for _ in range(8):  # 8 x 10 iterations x 4,096 steps = 328k steps
    ts, m = tr.run(ts, 10)
    returns.append(float(np.mean(np.asarray(m["train/episode_return"]))))
  assert returns[-1] > returns[0] + 2.0, returns
  assert float(np.asarray(m["train/success_rate"]).mean()) > 0.8


def test_same_seed_twice_gives_identical_metrics(tiny_trainer):
  out = []
  for _ in range(2):
    ts = tiny_trainer.init_seeds([7])
    ts, m = tiny_trainer.run(ts, 3)
    out.append((jax.device_get(m), jax.device_get(ts.params)))
  (m1, p1), (m2, p2) = out
  for k in m1:
    np.testing.assert_array_equal(m1[k], m2[k], err_msg=k)
  assert _leaves_equal(p1, p2)


def test_two_seeds_in_one_program_equal_two_single_seed_runs(tiny_trainer):
  both, m_both = tiny_trainer.run(tiny_trainer.init_seeds([3, 4]), 3)
  for i, s in enumerate((3, 4)):
    one, m_one = tiny_trainer.run(tiny_trainer.init_seeds([s]), 3)
    mine = jax.tree.map(lambda x: x[i:i + 1], both.params)
    assert _leaves_equal(mine, one.params, atol=1e-5), f"seed {s}"
    np.testing.assert_allclose(np.asarray(m_both["loss/total"])[:, i], np.asarray(m_one["loss/total"])[:, 0],
                               rtol=1e-4, atol=1e-6)


@pytest.fixture(scope="module")
def mapped_trainer(tiny_trainer):
  return Trainer(make_env("open_room", max_steps=50), tiny_trainer.cfg.override(seed_loop="map"))


def test_a_shorter_call_in_a_longer_program_runs_only_its_iterations(tiny_trainer, mapped_trainer):
  # Seeds [3, 4] in the 3-iteration program (compiled once for the other tests here): 2 iterations, then 1,
  # both in it, against 3 in one call. The short call's metrics are the first 2 rows and its state counts 2
  # iterations; had the skipped iteration run, the state after 2 + 1 would be 4 iterations in, not the 3-call's.
  for tr in (tiny_trainer, mapped_trainer):
    loop = tr.cfg.run.seed_loop
    full, m_full = tr.run(tr.init_seeds([3, 4]), 3)
    two, m_two = tr.run(tr.init_seeds([3, 4]), 2, program=3)
    assert np.asarray(two.iteration).tolist() == [2, 2], loop
    for k in m_full:
      assert np.asarray(m_two[k]).shape == (2, 2), (loop, k)
      np.testing.assert_allclose(np.asarray(m_two[k]), np.asarray(m_full[k])[:2], rtol=1e-5, atol=1e-6,
                                 err_msg=f"{loop} {k}")
    three, m_one = tr.run(two, 1, program=3)
    np.testing.assert_allclose(np.asarray(m_one["loss/total"]), np.asarray(m_full["loss/total"])[2:], rtol=1e-5,
                               atol=1e-6, err_msg=loop)
    assert np.asarray(three.iteration).tolist() == [3, 3], loop
    assert _leaves_equal(three.params, full.params, atol=1e-6), loop
  with pytest.raises(ValueError, match="program's length"):
    tiny_trainer.run(tiny_trainer.init_seeds([3, 4]), 4, program=3)


def test_seed_loop_map_computes_the_same_seeds_as_vmap(tiny_trainer, mapped_trainer):
  # The same two seeds through lax.map (one after the other) and through vmap (the tiny trainer's default):
  # the same parameters and the same metrics, laid out [iterations, seeds] both ways.
  a, m_a = mapped_trainer.run(mapped_trainer.init_seeds([3, 4]), 3)
  b, m_b = tiny_trainer.run(tiny_trainer.init_seeds([3, 4]), 3)
  assert _leaves_equal(a.params, b.params, atol=1e-5)
  assert np.asarray(m_a["loss/total"]).shape == (3, 2)
  for k in ("loss/total", "train/episode_return"):
    np.testing.assert_allclose(np.asarray(m_a[k]), np.asarray(m_b[k]), rtol=1e-4, atol=1e-6, err_msg=k)
  assert not _leaves_equal(a.params, jax.tree.map(lambda x: x[::-1], a.params))  # the seeds differ


def _final_params(run_dir, like):
  step, state = checkpoint.restore(checkpoint.manager(run_dir), like)
  return step, state


def test_resume_equals_a_straight_run(tmp_path, tiny_trainer, capsys, monkeypatch):
  batch = 8 * 8
  straight, split = tmp_path / "straight", tmp_path / "split"
  assert train.main(["--run-dir", str(straight), "--total-steps", str(8 * batch), *TINY]) == 0
  assert train.main(["--run-dir", str(split), "--total-steps", str(4 * batch), *TINY]) == 0
  assert train.main(["--resume", str(split), "--total-steps", str(8 * batch)]) == 0
  like = tiny_trainer.init_seeds([0])
  s1, a = _final_params(straight, like)
  s2, b = _final_params(split, like)
  assert s1 == s2 == 8 * batch
  assert _leaves_equal(a.params, b.params) and _leaves_equal(a.opt_state, b.opt_state)
  assert _leaves_equal(a.normalizer, b.normalizer) and _leaves_equal(a.env_state, b.env_state)
  # The template evaluate, render and the encoder CLI restore into: shapes only, nothing run or compiled.
  abstract = tiny_trainer.abstract_seeds([0])
  assert jax.tree.structure(abstract) == jax.tree.structure(like)
  assert all(isinstance(x, jax.ShapeDtypeStruct) and (x.shape, x.dtype) == (y.shape, y.dtype)
             for x, y in zip(jax.tree.leaves(abstract), jax.tree.leaves(like)))
  s3, c = _final_params(straight, abstract)
  assert s3 == s1 and _leaves_equal(a, c)
  assert all(isinstance(x, jax.Array) for x in jax.tree.leaves(c))
  # One log line per call, steps strictly increasing, no duplicates after the resume.
  steps = [json.loads(l)["step"] for l in (split / "metrics.jsonl").read_text().splitlines()
           if "train/success_rate" in json.loads(l)]
  assert steps == sorted(set(steps)) and steps[-1] == 8 * batch
  row = json.loads((split / "metrics.jsonl").read_text().splitlines()[0])
  for key in ("loss/approx_kl", "loss/clipfrac", "loss/explained_variance", "perf/sps", "train/episode_return"):
    assert key in row
  ev = json.loads((split / "eval.json").read_text())
  for key in ("success_rate", "mean_reward", "mean_steps", "normalized_steps", "spl"):
    assert key in ev["per_seed"][0]
  assert (split / "eval_trajectories.png").stat().st_size > 1000
  assert any((split / "tb").iterdir())
  # `python -m eden_jax.evaluate RUN_DIR` draws the training's own evaluation starts: the same episodes.
  bands = ev["per_seed"][0]["success_by_shortest_path"]
  assert sum(b["episodes"] for b in bands) == ev["per_seed"][0]["episodes"] == 8
  assert evaluate.main([str(split)]) == 0
  again = json.loads((split / "eval.json").read_text())
  assert again["per_seed"] == ev["per_seed"] and again["env_steps_per_seed"] == 8 * batch
  # --name keeps a second evaluation (here with sampled actions) beside the first; a path is no name.
  assert evaluate.main([str(split), "--stochastic", "--name", "eval_stochastic"]) == 0
  assert json.loads((split / "eval.json").read_text())["per_seed"] == ev["per_seed"]
  sampled = json.loads((split / "eval_stochastic.json").read_text())
  assert sampled["deterministic"] is False and sampled["per_seed"][0]["episodes"] == 8
  assert (split / "eval_stochastic_trajectories.png").stat().st_size > 1000
  assert evaluate.main([str(split), "--name", "../eval"]) == 2 and not (split.parent / "eval.json").exists()
  assert "by shortest path:" in capsys.readouterr().out
  # Ctrl-C in the test episodes of a finished run: the training is in its checkpoint and the exit says how to
  # evaluate it; the earlier evaluation is left as it was.
  def interrupted(*args, **kwargs):
    raise KeyboardInterrupt
  monkeypatch.setattr(evaluation, "evaluate_seeds", interrupted)
  assert train.main(["--resume", str(split)]) == 130
  assert (f"interrupted in the test episodes; training is complete and checkpointed at step {8 * batch:,}. "
          f"Evaluate with: python -m eden_jax.train --resume {split}") in capsys.readouterr().err
  assert json.loads((split / "eval.json").read_text())["per_seed"] == ev["per_seed"]
  monkeypatch.undo()
  # Each training segment says where it ran; a resume of a finished run (its evaluation only) trains nothing.
  assert train.main(["--resume", str(split)]) == 0
  rows = train.training_devices(split)
  assert [r["from_step"] for r in rows] == [0, 4 * batch]
  assert all(r["platform"] == "cpu" and r["cpu_count"] > 0 and r["cpu_model"] == machine.cpu_model() for r in rows)
  assert train.training_devices(tmp_path / "nowhere") == []


def test_ctrl_c_checkpoints_the_call_in_flight_and_the_resume_equals_a_straight_run(tmp_path, tiny_trainer):
  """SIGINT (Ctrl-C, `timeout -s INT`) in the middle of training: the CLI finishes the call in flight, checkpoints
  it (here no periodic checkpoint would have come: every 1,000 calls) and exits 130; the resume from that
  checkpoint ends where a straight run ends."""
  import os
  import signal
  import time

  batch = 8 * 8
  run = tmp_path / "interrupted"
  proc = subprocess.Popen([sys.executable, "-m", "eden_jax.train", "--run-dir", str(run), "--total-steps",
                           str(10_000 * 2 * batch), *TINY, "--checkpoint-every", "1000"],
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                          env={**os.environ, "JAX_PLATFORMS": "cpu"})
  metrics, deadline = run / "metrics.jsonl", time.monotonic() + 240
  while not (metrics.exists() and len(metrics.read_text().splitlines()) >= 3) and time.monotonic() < deadline:
    assert proc.poll() is None, proc.communicate()[1][-2000:]
    time.sleep(0.2)
  proc.send_signal(signal.SIGINT)
  out, err = proc.communicate(timeout=240)
  assert proc.returncode == 130, err[-2000:]
  logged = max(json.loads(l)["step"] for l in metrics.read_text().splitlines() if l)
  assert f"stopped by SIGINT at step {logged:,}" in err and f"--resume {run}" in err
  mngr = checkpoint.manager(run)
  assert list(mngr.all_steps()) == [logged] and logged % (2 * batch) == 0 and logged >= 3 * 2 * batch
  assert int(np.asarray(_final_params(run, tiny_trainer.init_seeds([0]))[1].iteration)[0]) * batch == logged
  total = logged + 2 * 2 * batch
  assert train.main(["--resume", str(run), "--total-steps", str(total)]) == 0
  straight = tmp_path / "straight"
  assert train.main(["--run-dir", str(straight), "--total-steps", str(total), *TINY]) == 0
  like = tiny_trainer.init_seeds([0])
  (s1, a), (s2, b) = _final_params(straight, like), _final_params(run, like)
  assert s1 == s2 == total
  assert _leaves_equal(a.params, b.params) and _leaves_equal(a.opt_state, b.opt_state)


def test_resume_with_an_incompatible_config_fails_cleanly(tmp_path, capsys):
  run = tmp_path / "run"
  assert train.main(["--run-dir", str(run), "--total-steps", "128", *TINY]) == 0
  capsys.readouterr()
  assert train.main(["--resume", str(run), "--num-envs", "16"]) == 2
  err = capsys.readouterr().err
  assert "cannot resume" in err and "num-envs: run has 8, asked 16" in err
  assert train.main(["--resume", str(tmp_path / "nowhere")]) == 2
  assert "no config.json" in capsys.readouterr().err


@pytest.mark.parametrize("args,message", [
    (["--num-envs", "0"], "num-envs must be positive, got 0"),
    (["--total-steps", "-5"], "total-steps must be positive"),
    (["--num-envs", "10", "--rollout-length", "10", "--minibatch-size", "30"],
     "minibatch-size 30 does not divide the batch num-envs x rollout-length = 10 x 10 = 100"),
    (["--scene", "attic"], "unknown scene 'attic'"),
    (["--modality", "sonar"], "unknown modality 'sonar'"),
    (["--preset", "huge"], "unknown preset 'huge'"),
    (["--seed-loop", "pmap"], "unknown seed-loop 'pmap'; choose vmap or map"),
    (["--seed-loop", "map", "--shard", "seeds", "--devices", "2", "--num-seeds", "2"],
     "seed-loop map computes the seeds one after the other"),
])
def test_bad_options_fail_before_compiling(args, message, capsys, tmp_path):
  assert train.main(["--run-dir", str(tmp_path / "r"), *args]) == 2
  assert message in capsys.readouterr().err
  assert not (tmp_path / "r").exists()


def test_cli_help_and_exit_code_without_traceback():
  out = subprocess.run([sys.executable, "-m", "eden_jax.train", "--help"], capture_output=True, text=True)
  assert out.returncode == 0 and "--num-seeds" in out.stdout and "Independent seeds" in out.stdout
  bad = subprocess.run([sys.executable, "-m", "eden_jax.train", "--minibatch-size", "1000"], capture_output=True,
                       text=True)
  assert bad.returncode == 2 and "does not divide" in bad.stderr and "Traceback" not in bad.stderr


def test_non_finite_loss_stops_and_keeps_the_last_good_checkpoint(tmp_path, monkeypatch, capsys):
  real = api.build_trainer

  class Poisoned(Trainer):
    def iteration(self, ts, hp=None):
      new, m = super().iteration(ts, hp)
      m["loss/total"] = jnp.where(ts.iteration >= 4, jnp.nan, m["loss/total"])
      return new, m

  monkeypatch.setattr(api, "build_trainer", lambda cfg: Poisoned(real(cfg).env, cfg))
  run = tmp_path / "run"
  assert train.main(["--run-dir", str(run), "--total-steps", str(20 * 64), *TINY]) == 3
  err = capsys.readouterr().err
  assert "non-finite loss at iteration 5" in err and "last good checkpoint (step 256)" in err
  assert checkpoint.manager(run).latest_step() == 256
