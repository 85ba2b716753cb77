"""The grid-cell encoder network and the analysis pieces it will be judged by."""

import jax
import jax.numpy as jnp
import numpy as np
from scipy import ndimage

from eden_jax import gridcode
from eden_jax.analysis.decoding import code_table, decode
from eden_jax.analysis.gridness import gridness
from eden_jax.networks.grid_encoder import (GAZEBO_ENCODER, count_params, init_encoder, initial_carry, reset_carry,
                                            unroll)
from eden_jax.scenes import geometry

CELLS = gridcode.make_grid_cells()


def test_parameter_count_by_hand():
  _, params = init_encoder(jax.random.PRNGKey(0), input_size=40)
  dense = lambda i, o: i * o + o
  lstm = 4 * (128 * 72 + 72 * 72 + 72)  # input and recurrent kernels of 4 gates, one bias per gate
  expected = dense(40, 128) + dense(128, 128) + lstm + dense(72, 256) + dense(256, 256) + dense(256, 74)
  assert count_params(params) == expected
  enc, gz = init_encoder(jax.random.PRNGKey(0), GAZEBO_ENCODER, input_size=386)
  assert count_params(gz) > count_params(params)


def test_initial_carry_is_the_papers_h0():
  g0 = jnp.linspace(0, 1, 72)[None]
  hd0 = jnp.array([[0.6, 0.8]])
  c, h = initial_carry(g0, hd0)
  np.testing.assert_array_equal(np.asarray(c), 0.0)
  expected = 0.8 * np.linspace(0, 1, 72) + 0.2 * np.tile([0.6, 0.8], 36)
  np.testing.assert_allclose(np.asarray(h)[0], expected, atol=1e-6)


def test_carry_reset_on_done_equals_a_fresh_carry():
  enc, params = init_encoder(jax.random.PRNGKey(1))
  T, B = 12, 3
  k = jax.random.split(jax.random.PRNGKey(2), 4)
  x = jax.random.normal(k[0], (T, B, 40))
  g0 = jax.random.uniform(k[1], (T, B, 72))
  hd0 = jax.random.normal(k[2], (T, B, 2))
  dones = jnp.zeros((T, B)).at[0].set(1.0).at[7, 1].set(1.0)
  carry = (jax.random.normal(k[3], (B, 72)), jax.random.normal(k[3], (B, 72)))
  _, pred = unroll(enc, params, carry, x, dones, g0, hd0)
  # Env 1 restarts at t = 7: from there its predictions equal a fresh unroll from the initial carry.
  fresh = initial_carry(g0[7, 1:2], hd0[7, 1:2])
  _, pred_fresh = unroll(enc, params, fresh, x[7:, 1:2], jnp.zeros((T - 7, 1)), g0[7:, 1:2], hd0[7:, 1:2])
  np.testing.assert_allclose(np.asarray(pred[7:, 1:2]), np.asarray(pred_fresh), atol=1e-6)
  # ... and before t = 7 it differs from what a restart would give (the test can fail).
  assert not np.allclose(np.asarray(pred[6, 1]), np.asarray(pred_fresh[0, 0]))
  # reset_carry leaves envs that are not done untouched.
  c = (jnp.ones((2, 72)), 2 * jnp.ones((2, 72)))
  out = reset_carry(c, jnp.array([1.0, 0.0]), jnp.zeros((2, 72)), jnp.zeros((2, 2)))
  np.testing.assert_array_equal(np.asarray(out[1][1]), 2.0)
  np.testing.assert_array_equal(np.asarray(out[1][0]), 0.0)


def test_unroll_equals_stepping_the_encoder_through_time():
  # unroll runs the MLPs on the whole sequence and scans only the LSTM cell; a Python loop of
  # whole encoder steps (the rollout's path) must give the same predictions and final carry.
  for cfg in (None, GAZEBO_ENCODER):
    enc, params = init_encoder(jax.random.PRNGKey(4), *(() if cfg is None else (cfg,)), input_size=40)
    T, B = 9, 2
    k = jax.random.split(jax.random.PRNGKey(5), 4)
    x = jax.random.normal(k[0], (T, B, 40))
    g0 = jax.random.uniform(k[1], (T, B, 72))
    hd0 = jax.random.normal(k[2], (T, B, 2))
    dones = jnp.zeros((T, B)).at[4, 0].set(1.0)
    carry = (jax.random.normal(k[3], (B, 72)), jnp.zeros((B, 72)))
    final, pred = unroll(enc, params, carry, x, dones, g0, hd0)
    c, preds = carry, []
    for t in range(T):
      c = reset_carry(c, dones[t], g0[t], hd0[t])
      c, p = enc.apply(params, c, x[t])
      preds.append(p)
    np.testing.assert_allclose(np.asarray(pred), np.stack([np.asarray(p) for p in preds]), atol=1e-5)
    np.testing.assert_allclose(np.asarray(final[1]), np.asarray(c[1]), atol=1e-5)
    # Dropout (the Gazebo tier) changes the training-mode output; evaluation mode has none.
    if cfg is not None:
      _, noisy = unroll(enc, params, carry, x, dones, g0, hd0, dropout_key=jax.random.PRNGKey(6))
      assert not np.allclose(np.asarray(noisy), np.asarray(pred))


def test_ideal_grid_cells_score_high_gridness_and_smoothed_noise_low():
  xs = (np.arange(50) + 0.5) * 0.2  # 10 m in 20 cm bins
  gx, gy = np.meshgrid(xs, xs, indexing="ij")
  g = np.asarray(gridcode.grid_code(jnp.asarray(np.stack([gx, gy], -1), jnp.float32), CELLS))
  for c in (0, 24, 48, 71):
    assert gridness(g[..., c])["score"] > 1.0, c
  # Gridness of a single noise map is itself noisy (the max over annuli picks up
  # chance symmetries now and then), so check the typical score of 20 maps.
  rng = np.random.default_rng(0)
  scores = [gridness(ndimage.gaussian_filter(rng.normal(size=(50, 50)), 2.0))["score"] for _ in range(20)]
  assert np.median(scores) < 0.3 and np.mean(np.array(scores) > 0.3) <= 0.25
  # A single bump (place cell) is not a grid either.
  bump = np.exp(-((gx - 5) ** 2 + (gy - 5) ** 2) / 2.0)
  assert gridness(bump)["score"] < 0.3


def test_decoding_ground_truth_codes_recovers_positions_within_the_lattice_step(scenes):
  scene = scenes["complex_room"]
  table = code_table(scene, CELLS, resolution=0.05)
  rng = np.random.default_rng(3)
  cand = rng.uniform(0, 10, (3000, 2))
  pts = cand[geometry.obstacle_distance(scene, cand) >= 0.25][:1000].astype(np.float32)
  codes = np.asarray(gridcode.grid_code(jnp.asarray(pts), CELLS))
  err = np.linalg.norm(decode(codes, table) - pts, axis=1)
  assert err.max() <= 0.05  # one lattice step (near walls the nearest free lattice point can be a bit off-cell)


def test_a_shorter_supervised_call_equals_a_shorter_program_and_shares_its_compilation():
  from eden_jax.encoder.supervised import SupervisedConfig, SupervisedState, make_optimizer, train_steps

  cfg = SupervisedConfig(batch=4, min_length=5, max_length=10)
  enc, params = init_encoder(jax.random.PRNGKey(3))
  tx = make_optimizer(cfg)
  k = jax.random.split(jax.random.PRNGKey(4), 3)
  data = {"inputs": jax.random.normal(k[0], (6, 20, 40)), "targets": jax.random.uniform(k[1], (6, 20, 74)),
          "starts": (jax.random.uniform(k[2], (6, 20)) < 0.1).astype(jnp.float32)}
  fresh = lambda: SupervisedState(params, tx.init(params), jax.random.PRNGKey(5), jnp.int32(0))
  opts = dict(encoder=enc, cfg=cfg, tx=tx, grid_cells=72)
  ref_state, ref_losses = train_steps(fresh(), data, **opts, num_steps=3)
  before = train_steps._cache_size()
  state, losses = train_steps(fresh(), data, np.int32(3), **opts, num_steps=5)
  full_state, _ = train_steps(fresh(), data, np.int32(5), **opts, num_steps=5)
  assert train_steps._cache_size() == before + 1  # both counts ran in one compiled program
  assert int(state.step) == 3 and int(full_state.step) == 5
  np.testing.assert_allclose(np.asarray(losses[:3]), np.asarray(ref_losses), rtol=1e-5)
  assert np.all(np.isnan(np.asarray(losses[3:])))  # the skipped steps say so
  for a, b in zip(jax.tree.leaves(state.params), jax.tree.leaves(ref_state.params)):
    np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-5, atol=1e-6)
  # ... and the two steps more of the full call did change the parameters (the comparison can fail).
  assert not all(np.allclose(np.asarray(a), np.asarray(b))
                 for a, b in zip(jax.tree.leaves(full_state.params), jax.tree.leaves(state.params)))
