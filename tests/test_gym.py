"""eden_jax.gym: Gymnasium's checks pass, and the Gymnasium envs give the numbers of the JAX env stepped by hand with
the same keys and actions (the reference: eden_jax.make_env, jitted and vmapped here, not through eden_jax.gym)."""

import gymnasium
import jax
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import eden_jax.gym as eg
from eden_jax.config_checks import ConfigError
from eden_jax.envs import make_env

N, MAX_STEPS, STEPS = 4, 12, 40


def _actions(seed, n=N, steps=STEPS):
  return np.random.default_rng(seed).uniform(-1, 1, (steps, n, 2)).astype(np.float32)


def test_the_single_env_passes_gymnasiums_checker_and_names_bad_use():
  import warnings

  env = eg.NavGymEnv("open_room", max_steps=MAX_STEPS)
  with warnings.catch_warnings(record=True) as seen:
    warnings.simplefilter("always")
    check_env(env, skip_render_check=True)  # spaces, reset/step signatures, seeding determinism, dtypes
  # Its only remarks: the observation's bounds are infinite (the sensors' ranges differ; none is clipped).
  remarks = {str(w.message) for w in seen}
  assert all("infinity" in m for m in remarks), remarks
  assert env.observation_space.shape == (76,) and env.action_space.shape == (2,)
  with pytest.raises(gymnasium.error.ResetNeeded):
    eg.NavGymEnv("open_room", max_steps=MAX_STEPS).step(np.zeros(2))
  env.reset(seed=0)
  with pytest.raises(ValueError, match=r"action must have shape \(2,\)"):
    env.step(np.zeros(3))
  with pytest.raises(ConfigError, match="unknown env option"):
    eg.NavGymEnv("open_room", image_sise=36)
  with pytest.raises(ConfigError, match="image-size applies to the image modality only"):
    eg.NavGymEnv("open_room", image_size=36)
  with pytest.raises(ConfigError, match="num_envs must be >= 1"):
    eg.VectorNavEnv("open_room", 0)


def test_the_single_env_steps_as_the_jax_env_does():
  env = eg.NavGymEnv("complex_room", max_steps=MAX_STEPS)
  ref = make_env("complex_room", auto_reset=False, max_steps=MAX_STEPS)
  reset, step = jax.jit(ref.reset), jax.jit(ref.step)
  key = jax.random.PRNGKey(5)
  key, k = jax.random.split(key)
  obs, info = env.reset(seed=5)
  s = reset(k)
  np.testing.assert_array_equal(obs, np.asarray(s.obs))
  for t, a in enumerate(_actions(1, 1, MAX_STEPS)[:, 0]):
    obs, reward, terminated, truncated, info = env.step(a)
    s = step(s, a)
    np.testing.assert_array_equal(obs, np.asarray(s.obs))
    assert reward == float(s.reward) and info["success"] == bool(s.metrics["success"] > 0)
    assert terminated == bool(s.metrics["success"] > 0)
    assert truncated == (t + 1 == MAX_STEPS and not terminated)
    if terminated or truncated:
      break
  assert terminated or truncated  # the episode ended within max_steps
  # A reset without a seed takes the next key of the stream.
  key, k = jax.random.split(key)
  np.testing.assert_array_equal(env.reset()[0], np.asarray(reset(k).obs))


def test_the_vector_env_steps_as_the_vmapped_jax_env_and_resets_in_the_same_step():
  envs = eg.VectorNavEnv("open_room", N, max_steps=MAX_STEPS)
  assert envs.metadata["autoreset_mode"] == gymnasium.vector.AutoresetMode.SAME_STEP
  assert envs.observation_space.shape == (N, 76) and envs.action_space.shape == (N, 2)
  ref = make_env("open_room", max_steps=MAX_STEPS)  # auto-resetting, as the vector env's
  reset, step = jax.jit(jax.vmap(ref.reset)), jax.jit(jax.vmap(ref.step))
  _, k = jax.random.split(jax.random.PRNGKey(3))
  obs, info = envs.reset(seed=3)
  s = reset(jax.random.split(k, N))
  np.testing.assert_array_equal(obs, np.asarray(s.obs))
  assert envs.observation_space.contains(obs)
  ended, lengths = 0, []
  for a in _actions(2):
    obs, reward, terminated, truncated, info = envs.step(a)
    s = step(s, a)
    np.testing.assert_array_equal(obs, np.asarray(s.obs))  # where an episode ended: the next one's first
    np.testing.assert_array_equal(reward, np.asarray(s.reward))
    done = np.asarray(s.done) > 0
    np.testing.assert_array_equal(terminated | truncated, done)
    np.testing.assert_array_equal(terminated, np.asarray(s.metrics["success"]) > 0)
    np.testing.assert_array_equal(info["_final_obs"], done)
    np.testing.assert_array_equal(info["final_obs"][done], np.asarray(s.info["terminal_obs"])[done])
    np.testing.assert_array_equal(info["steps"][done], 0)  # the fresh episode has taken no step
    ended += int(done.sum())
    lengths += list(info["episode_steps"][done])
  # Every env ran at least three episodes of at most MAX_STEPS steps in 40 steps.
  assert ended >= 3 * N and max(lengths) <= MAX_STEPS


def test_the_image_modality_has_a_dict_space_of_uint8_images():
  envs = eg.VectorNavEnv("open_room", 2, "image", image_size=36, max_steps=MAX_STEPS)
  obs, _ = envs.reset(seed=0)
  assert set(obs) == {"image", "vector"} and obs["image"].shape == (2, 36, 36, 3) and obs["image"].dtype == np.uint8
  assert envs.observation_space.contains(obs)
  obs, *_ = envs.step(np.zeros((2, 2), np.float32))
  assert envs.observation_space.contains(obs) and obs["image"].max() > obs["image"].min()


def test_render_draws_the_top_view_and_the_camera():
  from eden_jax.envs.frames import RenderError

  env = eg.NavGymEnv("open_room", max_steps=MAX_STEPS, render_mode="rgb_array", render_size=48)
  assert env.render_mode == "rgb_array"
  env.reset(seed=0)
  try:
    frame = env.render()
  except RenderError as e:
    pytest.skip(f"no OpenGL backend here: {e}")
  assert frame.shape == (48, 96, 3) and frame.dtype == np.uint8
  top = frame[:, :48].astype(int)
  assert ((top[..., 0] > 120) & (top[..., 1] < 80) & (top[..., 2] < 80)).any()  # the red agent, seen from above
  env.close()
  assert eg.NavGymEnv("open_room", max_steps=MAX_STEPS).render() is None  # no render_mode: no frames
