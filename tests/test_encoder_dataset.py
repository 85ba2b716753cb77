"""Encoder datasets: what collection records, and clear errors for unusable files."""

import jax
import numpy as np
import pytest

from eden_jax import gridcode
from eden_jax.encoder.dataset import DatasetError, collect, load_dataset, save_dataset


@pytest.fixture(scope="module")
def windows():
  return collect("open_room", num_windows=20, length=60, key=jax.random.PRNGKey(0), max_steps=25, batch=20)


def test_collected_windows_hold_inputs_targets_and_episode_starts(windows):
  assert windows["inputs"].shape == (20, 60, 40) and windows["targets"].shape == (20, 60, 74)
  assert np.all(windows["starts"][:, 0] == 1)
  # Episodes are at most 25 steps long: at least two new starts per 60-step window.
  assert np.all(windows["starts"].sum(1) >= 3)
  # Targets are the ideal grid code of the recorded pose.
  cells = gridcode.make_grid_cells()
  g = np.asarray(gridcode.grid_code(windows["poses"][..., :2], cells))
  np.testing.assert_allclose(windows["targets"][..., :72], g, atol=1e-5)
  # Velocity is the last two inputs; landmarks were seen in a good share of steps.
  assert np.abs(windows["inputs"][..., 38:]).max() <= 1.0
  assert 0.2 < (windows["inputs"][..., :22].sum(-1) > 0).mean() <= 1.0


def test_roundtrip_and_bad_files(windows, tmp_path):
  path = save_dataset(tmp_path / "d.npz", {"random": windows}, "open_room")
  arrays, meta = load_dataset(path, "open_room")
  np.testing.assert_array_equal(arrays["inputs"], windows["inputs"])
  assert meta["sources"] == {"random": 20} and meta["length"] == 60
  with pytest.raises(DatasetError, match="does not exist"):
    load_dataset(tmp_path / "missing.npz", "open_room")
  with pytest.raises(DatasetError, match="collected in 'open_room', not in 'complex_room'"):
    load_dataset(path, "complex_room")
  cut = tmp_path / "cut.npz"
  cut.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
  with pytest.raises(DatasetError, match="cut.npz is truncated"):
    load_dataset(cut, "open_room")


def test_a_recurrent_policy_drives_collection_with_its_carry_reset_at_episode_starts():
  """collect's scan against a plain Python loop over the same env, keys and recurrent policy."""
  import jax.numpy as jnp

  from eden_jax.envs import make_env
  from eden_jax.ppo.config import preset
  from eden_jax.ppo.training import Trainer

  cfg = preset("fast", "cpu", scene="open_room", policy="recurrent", num_envs=4, rollout_length=8,
               minibatch_size=16, max_steps=6)
  tr = Trainer(make_env("open_room", max_steps=6), cfg)
  ts = tr.init(jax.random.PRNGKey(3))
  act = jax.jit(lambda c, obs, start, k: tr.act(ts.params, ts.normalizer, c, obs, start, k))
  n, length = 4, 14
  key = jax.random.PRNGKey(7)
  got = collect("open_room", n, length, key, act, max_steps=6, batch=n, policy_carry=tr.initial_policy_carry)

  env = make_env("open_room", max_steps=6, extra_sensors=("landmarks", "velocity", "grid", "head_direction"))
  k_reset, k_steps = jax.random.split(jax.random.fold_in(key, 0))
  s = jax.vmap(env.reset)(jax.random.split(k_reset, n))
  step = jax.jit(jax.vmap(env.step))
  start, carry, starts, inputs = jnp.ones(n), tr.initial_policy_carry(n), [], []
  for k in jax.random.split(k_steps, length):
    inputs.append(np.concatenate([s.info["sensors"]["landmarks"], s.info["sensors"]["velocity"]], -1))
    starts.append(np.asarray(start))
    carry, a = act(carry, s.obs, start, k)
    s = step(s, a)
    start = s.done
  np.testing.assert_array_equal(got["starts"], np.stack(starts, 1))
  np.testing.assert_allclose(got["inputs"], np.stack(inputs, 1), atol=1e-5)
  assert got["starts"][:, 1:].sum() >= n  # episodes of 6 steps: the carry was reset inside the windows
