"""The movement scheme against the paper's appendix formulas, evaluated here by hand."""

import math

import jax.numpy as jnp
import numpy as np
import pytest

from eden_jax.envs import motion


def appendix_arc(x0, y0, th0, v, w):
  """The appendix: r = v / w, x = x0 + r (sin(th0 + w) - sin th0), y = y0 - r (cos(th0 + w) - cos th0)."""
  if w == 0.0:
    return x0 + v * math.cos(th0), y0 + v * math.sin(th0), th0
  r = v / w
  return x0 + r * (math.sin(th0 + w) - math.sin(th0)), y0 - r * (math.cos(th0 + w) - math.cos(th0)), th0 + w


def wrap(a):
  return (a + math.pi) % (2 * math.pi) - math.pi


def test_arc_matches_appendix_for_random_poses_and_actions():
  rng = np.random.default_rng(0)
  for _ in range(200):
    x0, y0 = rng.uniform(0, 10, 2)
    th0 = rng.uniform(-math.pi, math.pi)
    v = rng.uniform(-1, 1) * 0.5
    w = rng.uniform(-1, 1) * math.pi / 4
    got = np.asarray(motion.arc_move(jnp.array([x0, y0, th0]), jnp.float32(v), jnp.float32(w)))
    ex, ey, eth = appendix_arc(x0, y0, th0, v, w)
    assert got[0] == pytest.approx(ex, abs=2e-5)
    assert got[1] == pytest.approx(ey, abs=2e-5)
    assert wrap(got[2] - eth) == pytest.approx(0.0, abs=2e-5)


def test_chord_form_equals_the_appendix_chord():
  # d = 2 r sin(w/2) along theta0 + w/2: the appendix's first form.
  x0, y0, th0, v, w = 1.0, 2.0, 0.3, 0.4, 0.7
  r = v / w
  d = 2 * r * math.sin(w / 2)
  got = np.asarray(motion.arc_move(jnp.array([x0, y0, th0]), jnp.float32(v), jnp.float32(w)))
  assert got[0] == pytest.approx(x0 + d * math.cos(th0 + w / 2), abs=1e-6)
  assert got[1] == pytest.approx(y0 + d * math.sin(th0 + w / 2), abs=1e-6)


@pytest.mark.parametrize("w", [0.0, 1e-12, -1e-9, 1e-6])
def test_zero_angular_velocity_is_a_straight_line(w):
  got = np.asarray(motion.arc_move(jnp.array([3.0, 4.0, 1.1]), jnp.float32(0.5), jnp.float32(w)))
  assert np.all(np.isfinite(got))
  assert got[0] == pytest.approx(3.0 + 0.5 * math.cos(1.1), abs=1e-6)
  assert got[1] == pytest.approx(4.0 + 0.5 * math.sin(1.1), abs=1e-6)


def test_velocity_update_smooths_and_clips():
  vel = jnp.array([0.8, -0.9])
  out = np.asarray(motion.update_velocity(vel, jnp.array([1.0, -1.0]), (0.5, 0.5)))
  assert out.tolist() == [1.0, -1.0]  # 0.8 + 0.5 and -0.9 - 0.5, clipped
  out = np.asarray(motion.update_velocity(jnp.array([0.1, 0.2]), jnp.array([0.5, -1.0]), (0.5, 0.5)))
  np.testing.assert_allclose(out, [0.35, -0.3], atol=1e-7)
