"""Ideal grid cells: range, periodicity, 60-degree symmetry, distinctness, a hand-evaluated value."""

import math

import jax.numpy as jnp
import numpy as np
import pytest

from eden_jax import gridcode

CFG = gridcode.GridCodeConfig()
CELLS = gridcode.make_grid_cells(CFG)


def code(xy):
  return np.asarray(gridcode.grid_code(jnp.asarray(xy, jnp.float32), CELLS))


def rot(a):
  return np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])


def test_layout_is_72_cells_with_the_paper_spacings():
  assert CFG.num_cells == 72 and CELLS.wave_vectors.shape == (72, 3, 2)
  np.testing.assert_allclose(sorted(set(CELLS.spacing.tolist()), reverse=True), [5.0, 5 / 1.4, 5 / 1.96], rtol=1e-6)


def test_hand_evaluated_cell():
  # First cell: spacing 5 m, orientation 0, phase 0: g = (cos k1.p + cos k2.p + cos k3.p) / 3, clipped at 0.
  k = 4 * math.pi / (math.sqrt(3) * 5.0)
  p = np.array([0.7, -1.3])
  waves = [k * np.array([math.cos(a), math.sin(a)]) for a in (0.0, math.pi / 3, 2 * math.pi / 3)]
  expected = max(0.0, sum(math.cos(w @ p) for w in waves)) / 3
  assert code(p)[0] == pytest.approx(expected, abs=1e-6)


def test_range_is_zero_to_one_and_peaks_reach_one():
  pts = np.random.default_rng(1).uniform(-20, 20, (4000, 2))
  g = code(pts)
  assert g.min() >= 0.0 and g.max() <= 1.0 + 1e-6
  peak_vals = np.array([code(CELLS.peaks[c])[c] for c in range(72)])
  np.testing.assert_allclose(peak_vals, 1.0, atol=1e-5)


def test_periodic_under_lattice_vectors():
  pts = np.random.default_rng(2).uniform(-5, 15, (300, 2)).astype(np.float32)
  base = code(pts)
  for c in range(72):
    for a in CELLS.lattice[c]:
      assert np.linalg.norm(a) == pytest.approx(CELLS.spacing[c], rel=1e-5)
      shifted = code(pts + a)[:, c]
      np.testing.assert_allclose(shifted, base[:, c], atol=1e-4)


def test_each_module_symmetric_under_60_degree_rotation_about_a_peak():
  rng = np.random.default_rng(3)
  offs = rng.uniform(-4, 4, (200, 2))
  for c in range(72):
    peak = CELLS.peaks[c]
    a = code(peak + offs)[:, c]
    b = code(peak + offs @ rot(math.pi / 3).T)[:, c]
    np.testing.assert_allclose(a, b, atol=1e-4)
    # A 30-degree rotation is not a symmetry: the test can fail.
  c30 = code(CELLS.peaks[0] + offs @ rot(math.pi / 6).T)[:, 0]
  assert np.max(np.abs(c30 - code(CELLS.peaks[0] + offs)[:, 0])) > 0.1


def test_cells_are_distinct():
  pts = np.random.default_rng(4).uniform(0, 10, (2000, 2))
  g = code(pts).T  # (72, N)
  d = np.linalg.norm(g[:, None] - g[None], axis=-1)
  np.fill_diagonal(d, np.inf)
  assert d.min() > 1.0


def test_head_direction():
  np.testing.assert_allclose(np.asarray(gridcode.head_direction(jnp.float32(0.5))), [math.sin(0.5), math.cos(0.5)],
                             atol=1e-7)


def test_bad_config_is_rejected():
  with pytest.raises(ValueError, match="max_spacing"):
    gridcode.GridCodeConfig(max_spacing=-1.0)
