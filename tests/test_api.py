"""The Python API (eden_jax.preset / train / load_run / evaluate): the same run as the CLI, the same named errors,
policies that drive the env one observation at a time, the recurrent policy's explicit carry."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import eden_jax
from eden_jax import api, train

TINY = dict(num_envs=8, rollout_length=8, minibatch_size=32, iterations_per_call=2, checkpoint_every=1,
            eval_episodes=8, max_steps=50, total_steps=256, hidden=(32, 32))
FLAGS = ["--num-envs", "8", "--rollout-length", "8", "--minibatch-size", "32", "--iterations-per-call", "2",
         "--checkpoint-every", "1", "--eval-episodes", "8", "--max-steps", "50", "--total-steps", "256",
         "--hidden", "32", "32"]


def _rows(run_dir):
  """metrics.jsonl without the wall-clock fields."""
  rows = [json.loads(l) for l in (run_dir / "metrics.jsonl").read_text().splitlines() if l]
  return [{k: v for k, v in r.items() if not k.startswith("perf/")} for r in rows]


@pytest.fixture(scope="module")
def result(tmp_path_factory):
  run_dir = tmp_path_factory.mktemp("api") / "run"
  seen = []
  res = eden_jax.train(eden_jax.preset("fast", run_dir=str(run_dir), **TINY),
                       progress_fn=lambda step, row: seen.append((step, row["train/success_rate"])))
  return res, seen


def test_train_through_the_api_and_the_cli_gives_the_same_run(result, tmp_path):
  res, seen = result
  assert train.main(["--run-dir", str(tmp_path / "cli"), *FLAGS]) == 0
  assert _rows(res.run_dir) == _rows(tmp_path / "cli")
  cli_eval = json.loads((tmp_path / "cli" / "eval.json").read_text())
  assert res.eval["per_seed"] == cli_eval["per_seed"]
  assert json.loads((res.run_dir / "eval.json").read_text()) == res.eval
  # The progress callback saw every log point of the training (2 calls of 2 iterations of 64 steps).
  assert [s for s, _ in seen] == [128, 256] and res.run.step == 256
  assert res.metrics["eval/success_rate"] == res.eval["success_rate_mean_over_seeds"]


def test_load_run_and_evaluate_recompute_the_training_evaluation(result):
  res, _ = result
  run = eden_jax.load_run(res.run_dir)
  assert run.step == 256 and run.cfg == res.run.cfg
  assert eden_jax.evaluate(run)["per_seed"] == res.eval["per_seed"]
  other = eden_jax.evaluate(res.run_dir, episodes=4, seed=123, stochastic=True)
  assert other["deterministic"] is False and other["per_seed"][0]["episodes"] == 4
  with pytest.raises(eden_jax.ConfigError, match="episodes must be positive"):
    eden_jax.evaluate(run, episodes=0)
  with pytest.raises(eden_jax.RunError, match="no config.json"):
    eden_jax.load_run(res.run_dir.parent / "nowhere")


def test_the_policy_of_one_observation_batches_with_vmap(result):
  res, _ = result
  act = res.policy()
  env = res.run.env
  states = jax.vmap(env.reset)(jax.random.split(jax.random.PRNGKey(1), 4))
  batched = jax.vmap(act)(states.obs)
  one_by_one = jnp.stack([act(jax.tree.map(lambda x: x[i], states.obs)) for i in range(4)])
  assert batched.shape == (4, env.action_size)
  np.testing.assert_allclose(batched, one_by_one, rtol=1e-6, atol=1e-6)
  assert np.all(np.abs(batched) <= 1.0)
  # The loaded run's policy is the trained one: the same actions.
  again = jax.vmap(eden_jax.load_run(res.run_dir).policy())(states.obs)
  np.testing.assert_allclose(batched, again, rtol=0, atol=0)


@pytest.mark.parametrize("overrides,message", [
    (dict(num_envs=0), "num-envs must be positive, got 0"),
    (dict(scene="attic"), "unknown scene 'attic'"),
    (dict(modality="sonar"), "unknown modality 'sonar'"),
    (dict(num_envz=8), "unknown fields ['num_envz']"),
])
def test_bad_input_is_the_cli_s_named_error(overrides, message, capsys, tmp_path):
  with pytest.raises(eden_jax.ConfigError) as e:
    eden_jax.preset("fast", **overrides)
  assert message in str(e.value)
  if "num_envz" not in overrides:  # the same message from the command line
    flag, value = next(iter(overrides.items()))
    assert train.main(["--run-dir", str(tmp_path / "r"), f"--{flag.replace('_', '-')}", str(value)]) == 2
    assert message in capsys.readouterr().err
  with pytest.raises(eden_jax.ConfigError, match="unknown preset 'huge'"):
    eden_jax.preset("huge")


def test_the_recurrent_policy_carries_its_state(tmp_path):
  res = eden_jax.train(eden_jax.preset("fast", run_dir=str(tmp_path / "rec"), policy="recurrent",
                                       **{**TINY, "total_steps": 128, "eval_episodes": 4}))
  run = res.run
  act = run.policy()
  c0 = run.initial_carry()
  obs = run.env.reset(jax.random.PRNGKey(0)).obs
  a1, c1 = act(obs, c0)
  a1_again, _ = act(obs, c0)
  a2, c2 = act(obs, c1)
  assert a1.shape == (run.env.action_size,)
  np.testing.assert_array_equal(a1, a1_again)  # a pure function of (obs, carry)
  assert not all(np.array_equal(x, y) for x, y in zip(jax.tree.leaves(c0), jax.tree.leaves(c1)))  # it remembers
  # The carry is the trainer's own, for a batch of one: the same action as the batched policy step.
  carry, want = run.trainer.act(*run.seed_params(0), jax.tree.map(lambda x: x[None], c1),
                                jax.tree.map(lambda x: x[None], obs), jnp.zeros((1,)), jax.random.PRNGKey(0),
                                deterministic=True)
  np.testing.assert_allclose(a2, want[0], rtol=1e-6, atol=1e-6)
  assert api.TrainResult is eden_jax.TrainResult


def test_resume_through_the_api_goes_on_from_the_checkpoint(result, tmp_path):
  import shutil

  res, _ = result
  run_dir = tmp_path / "copy"
  shutil.copytree(res.run_dir, run_dir)
  more = eden_jax.train(eden_jax.resume_config(run_dir, total_steps=512), resume=True)
  assert more.run.step == 512 and [r["step"] for r in _rows(run_dir)][:2] == [128, 256]
  assert [r["step"] for r in _rows(run_dir) if "loss/total" in r] == [128, 256, 384, 512]
  with pytest.raises(eden_jax.ConfigError, match="cannot resume with a different config"):
    eden_jax.resume_config(run_dir, num_envs=16)
