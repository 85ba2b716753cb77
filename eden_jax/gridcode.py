"""Ideal grid cells and head-direction cells: the ground-truth code EDEN learns.

Each cell is the standard symmetric three-cosine grid cell

    g(p) = max(0, sum_k cos(k_k . (R p) - k_k . c)) / 3,     g in [0, 1],

with wave vectors k_k at 0, 60 and 120 degrees, |k| = 4 pi / (sqrt(3) lam),
so the firing peaks form a triangular lattice of spacing `lam` metres, rotated
by the module's orientation (R rotates world coordinates into the module's
frame) and shifted so that one peak sits at the phase offset `c`.

The paper writes the second cosine as cos((-x + phi_x)/2 + (y + phi_y) sqrt(3)/2):
the `+ phi_y` reads as a typo (it shifts that wave the opposite way to the
others, so the three waves no longer peak together and the pattern is not a
grid); here every wave is shifted by the same offset, k . c. The paper's
amplitude factor alpha is dropped: cells are normalized to [0, 1].

Cells are ordered module by module, a module being one (spacing, orientation)
pair, spacings largest first and orientations in the order given; inside a
module the phases run over the 4 x 3 tiling of the unit rhombus.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np


@dataclasses.dataclass(frozen=True)
class GridCodeConfig:
  """Layout of the grid-cell population (defaults: the paper's 72 cells)."""

  max_spacing: float = 5.0
  """Largest peak spacing (m): 5 in the MiniWorld tier, 10 in the Gazebo tier."""
  spacing_ratio: float = 1.4
  """Ratio between the spacings of consecutive modules."""
  num_spacings: int = 3
  """Number of spacings (modules per orientation)."""
  phases: tuple[int, int] = (4, 3)
  """Phase offsets per module: a (n1 x n2) tiling of the unit rhombus."""
  orientations_deg: tuple[float, ...] = (0.0, 30.0)
  """Lattice orientations (degrees)."""

  def __post_init__(self):
    if self.max_spacing <= 0 or self.spacing_ratio <= 0 or self.num_spacings < 1:
      raise ValueError(f"grid code needs max_spacing > 0, spacing_ratio > 0, num_spacings >= 1; got {self}")
    if len(self.phases) != 2 or min(self.phases) < 1 or not self.orientations_deg:
      raise ValueError(f"grid code needs phases=(n1, n2) >= 1 and at least one orientation; got {self}")

  @property
  def spacings(self) -> np.ndarray:
    return self.max_spacing / self.spacing_ratio ** np.arange(self.num_spacings)

  @property
  def num_cells(self) -> int:
    return self.num_spacings * len(self.orientations_deg) * self.phases[0] * self.phases[1]


@dataclasses.dataclass(frozen=True, eq=False)
class GridCells:
  """Precomputed cell parameters (NumPy, float32), world frame.

  Attributes:
    wave_vectors: (C, 3, 2) the three wave vectors of each cell, rad/m.
    offsets: (C, 3) k . c for each wave.
    peaks: (C, 2) one firing peak of each cell (m).
    lattice: (C, 2, 2) two lattice vectors of each cell's module (m), rows.
    spacing: (C,) peak spacing (m); orientation: (C,) radians; module: (C,) index.
  """

  wave_vectors: np.ndarray
  offsets: np.ndarray
  peaks: np.ndarray
  lattice: np.ndarray
  spacing: np.ndarray
  orientation: np.ndarray
  module: np.ndarray


def _rot(a: float) -> np.ndarray:
  c, s = np.cos(a), np.sin(a)
  return np.array([[c, -s], [s, c]])


def make_grid_cells(cfg: GridCodeConfig = GridCodeConfig()) -> GridCells:
  """Wave vectors, offsets and peaks of every cell, in the documented order."""
  wv, off, peaks, lat, sp, ori, mod = [], [], [], [], [], [], []
  n1, n2 = cfg.phases
  m = 0
  for lam in cfg.spacings:
    kmag = 4 * np.pi / (np.sqrt(3) * lam)
    k_local = kmag * np.array([[np.cos(a), np.sin(a)] for a in np.deg2rad([0.0, 60.0, 120.0])])
    # Lattice vectors of the peaks in the module frame: a1 is orthogonal to k2,
    # a2 to k1, both of length lam (k_i . a_j in 2 pi Z for every wave).
    a_local = lam * np.array([[np.sqrt(3) / 2, -0.5], [0.0, 1.0]])
    for odeg in cfg.orientations_deg:
      r = _rot(np.deg2rad(odeg))  # module frame -> world frame; R = r.T
      k_world = k_local @ r.T  # (R^T k) for each k
      a_world = a_local @ r.T
      for i in range(n1):
        for j in range(n2):
          c_world = (i / n1) * a_world[0] + (j / n2) * a_world[1]
          wv.append(k_world)
          off.append(k_world @ c_world)
          peaks.append(c_world)
          lat.append(a_world)
          sp.append(lam)
          ori.append(np.deg2rad(odeg))
          mod.append(m)
      m += 1
  f32 = lambda x: np.asarray(x, dtype=np.float32)
  return GridCells(f32(wv), f32(off), f32(peaks), f32(lat), f32(sp), f32(ori), np.asarray(mod, np.int32))


def grid_code(xy: jnp.ndarray, cells: GridCells) -> jnp.ndarray:
  """Ideal grid-cell activations at position `xy`.

  Args:
    xy: (..., 2) position in metres (world frame).
    cells: from `make_grid_cells`.

  Returns:
    (..., C) activations in [0, 1].
  """
  phase = jnp.einsum("ckd,...d->...ck", cells.wave_vectors, xy) - cells.offsets
  return jnp.maximum(jnp.sum(jnp.cos(phase), axis=-1), 0.0) / 3.0


def head_direction(theta: jnp.ndarray) -> jnp.ndarray:
  """Head-direction code [sin theta, cos theta], shape (..., 2)."""
  return jnp.stack([jnp.sin(theta), jnp.cos(theta)], axis=-1)
