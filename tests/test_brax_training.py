"""brax's own PPO trainer (brax 0.14) on eden_jax's env, through `eden_jax.envs.brax_training`."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import eden_jax
from eden_jax.envs import brax_training


def test_the_env_keeps_the_metrics_keys_a_wrapper_adds_at_reset():
  # brax's EvalWrapper puts metrics["reward"] in at reset and scans over steps: the keys must stay.
  env = eden_jax.make_env("open_room", auto_reset=False)
  s = env.reset(jax.random.PRNGKey(0))
  s = s.replace(metrics={**s.metrics, "reward": jnp.zeros(())})
  n = jax.jit(env.step)(s, jnp.zeros(2))
  assert set(n.metrics) == set(s.metrics) and "reward" in n.metrics


def test_under_braxs_wrappers_an_ended_episode_restarts_from_its_first_state_and_steps_count_once():
  from brax.envs.wrappers.training import wrap

  base = eden_jax.make_env("open_room", auto_reset=False, max_steps=5)
  env = brax_training.for_brax(base)
  assert env.episode_length == 5
  w = wrap(env, episode_length=env.episode_length)
  s = jax.jit(w.reset)(jax.random.split(jax.random.PRNGKey(1), 4))
  first_pose = np.asarray(s.pipeline_state["pose"])
  step = jax.jit(w.step)
  for t in range(5):
    s = step(s, jnp.zeros((4, 2)))
    if t < 4:  # the agent moves or stays, but its own step counter and brax's agree
      assert np.all(np.asarray(s.pipeline_state["steps"]) == t + 1)
      assert np.all(np.asarray(s.info["steps"]) == t + 1)
  # The time limit: a truncation for brax (bootstrapped), not a termination, and the first state restored.
  assert np.all(np.asarray(s.done) == 1) and np.all(np.asarray(s.info["truncation"]) == 1)
  np.testing.assert_array_equal(np.asarray(s.pipeline_state["pose"]), first_pose)
  np.testing.assert_array_equal(np.asarray(s.obs), np.asarray(jax.vmap(base.reset)(
      jax.random.split(jax.random.PRNGKey(1), 4)).obs))
  with pytest.raises(ValueError, match="auto_reset=False"):
    brax_training.for_brax(eden_jax.make_env("open_room"))


def test_the_jax_patch_gives_a_replicated_array_per_device():
  brax_training.patch_jax()
  x = {"a": jnp.arange(3.0), "b": jnp.ones(())}
  r = jax.device_put_replicated(x, jax.local_devices())
  n = len(jax.local_devices())
  assert r["a"].shape == (n, 3) and r["b"].shape == (n,)
  np.testing.assert_array_equal(np.asarray(r["a"][0]), np.arange(3.0))


@pytest.mark.o3  # bound by training: 43 s at -O3 in its own process against 70 s at the suite's -O0 (2-core EPYC)
def test_braxs_own_ppo_trains_the_env_to_a_rising_evaluation_reward():
  # brax 0.14's ppo.train, its own wrappers and evaluation, on open_room: 300 k env steps, 64 envs, minibatches of
  # 16 x 64 steps (eden_jax's fast CPU preset's 1,024), 4 passes, lr 1e-3. On the 2-core AMD EPYC: evaluation
  # reward -4.55 -> +0.16, success 44 % -> 100 % (100 % from 233 k steps on): wide margins below.
  from brax.training.agents.ppo import train as brax_ppo

  brax_training.patch_jax()
  env = brax_training.for_brax(eden_jax.make_env("open_room", auto_reset=False))
  evals = []
  brax_ppo.train(environment=env, num_timesteps=300_000, episode_length=env.episode_length, num_envs=64,
                 batch_size=16, num_minibatches=4, unroll_length=64, num_updates_per_batch=4, learning_rate=1e-3,
                 entropy_cost=1e-2, discounting=0.99, gae_lambda=0.95, normalize_observations=True, num_evals=5,
                 num_eval_envs=64, seed=0,
                 progress_fn=lambda step, m: evals.append((step, float(m["eval/episode_reward"]),
                                                           float(m["eval/episode_success"]))))
  (_, r0, s0), (last, r1, s1) = evals[0], evals[-1]
  assert last >= 300_000
  assert r1 > r0 + 2.0 and s1 >= 0.8, evals
