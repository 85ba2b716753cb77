"""load_run: a run directory opened the one way every tool opens it, its policy, its evaluation, its errors."""

import json
import shutil
from pathlib import Path

import jax
import numpy as np
import pytest

import eden_jax
from eden_jax import evaluate
from eden_jax.runs import RunError, load_run

COMMITTED_RUN = Path(__file__).resolve().parent / "data" / "run_9eeccd5"


def test_load_run_recomputes_the_runs_own_evaluation(tiny_run):
  run = eden_jax.load_run(tiny_run)
  stored = json.loads((tiny_run / "eval.json").read_text())
  assert run.step == stored["env_steps_per_seed"] and run.cfg.ppo.num_seeds == 2
  summaries, _ = evaluate.evaluate_seeds(run.trainer, run.state, evaluate.eval_key(run.cfg.ppo.seed),
                                         run.cfg.run.eval_episodes)
  for mine, theirs in zip(summaries, stored["per_seed"]):
    assert mine["success_rate"] == theirs["success_rate"]
    assert mine["mean_reward"]["mean"] == pytest.approx(theirs["mean_reward"]["mean"], abs=1e-6)


def test_the_policy_of_one_seed_acts_on_one_observation(tiny_run):
  run = load_run(tiny_run)
  state = run.env.reset(jax.random.PRNGKey(3))
  for seed in (0, 1):
    act = run.policy(seed)
    a = np.asarray(act(state.obs))
    params, normalizer = run.seed_params(seed)
    want = np.asarray(run.trainer.policy(params, normalizer, state.obs[None], jax.random.PRNGKey(0), True)[0])
    assert a.shape == (2,) and np.all(np.abs(a) <= 1)
    np.testing.assert_allclose(a, want, atol=1e-6)  # jitted on one observation: the batched policy's action
  assert not np.array_equal(np.asarray(run.policy(0)(state.obs)), np.asarray(run.policy(1)(state.obs)))
  with pytest.raises(RunError, match="numbered 0 to 1"):
    run.policy(2)


def test_bad_run_directories_are_named_errors(tmp_path, tiny_run):
  with pytest.raises(RunError, match="no config.json"):
    load_run(tmp_path)
  empty = tmp_path / "empty"
  empty.mkdir()
  (empty / "config.json").write_text((tiny_run / "config.json").read_text())
  with pytest.raises(RunError, match="no checkpoint"):
    load_run(empty)
  assert evaluate.main([str(empty)]) == 2


def test_a_committed_run_from_before_the_redesign_evaluates_to_its_record(tmp_path):
  """tests/data/run_9eeccd5: a tiny open_room grid run trained by commit 9eeccd5 (the flat config.json, before the
  config tree and the one PPO loop), kept with its checkpoint (~0.2 MB). It opens, and its own test episodes give
  its eval.json again."""
  run_dir = tmp_path / "run"
  shutil.copytree(COMMITTED_RUN, run_dir)
  stored = json.loads((run_dir / "eval.json").read_text())
  assert "env" not in json.loads((run_dir / "config.json").read_text())  # the flat form
  assert 0 < stored["success_rate_mean_over_seeds"] < 1  # a record with successes and failures to reproduce
  run = load_run(run_dir)
  assert run.cfg.network.hidden == (32, 32) and run.step == stored["env_steps_per_seed"]
  record = eden_jax.evaluate(run)  # its own starts and episode count
  assert record["success_rate_mean_over_seeds"] == stored["success_rate_mean_over_seeds"]
  for got, want in zip(record["per_seed"], stored["per_seed"]):
    assert (got["success_rate"], got["episodes"]) == (want["success_rate"], want["episodes"])
    assert got["mean_reward"]["mean"] == pytest.approx(want["mean_reward"]["mean"], rel=1e-5)
