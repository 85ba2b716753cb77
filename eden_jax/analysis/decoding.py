"""Position decoding from a grid code: nearest neighbour in a table of ground-truth codes.

The table holds the ideal code at every point of a lattice (default 5 cm) over
the scene's free space (where the agent's centre may stand). A predicted
code decodes to the lattice point whose ideal code is nearest in Euclidean
distance; the error is the distance from there to the true position.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from eden_jax import gridcode
from eden_jax.scenes import Scene
from eden_jax.scenes.geometry import obstacle_distance


@dataclasses.dataclass(frozen=True, eq=False)
class CodeTable:
  """positions (M, 2) in metres and their ideal codes (M, C)."""

  positions: np.ndarray
  codes: np.ndarray
  resolution: float


def code_table(scene: Scene, cells: gridcode.GridCells, resolution: float = 0.05) -> CodeTable:
  xmin, ymin, xmax, ymax = scene.arena
  xs = np.arange(xmin + resolution / 2, xmax, resolution)
  ys = np.arange(ymin + resolution / 2, ymax, resolution)
  gx, gy = np.meshgrid(xs, ys, indexing="ij")
  pts = np.stack([gx.ravel(), gy.ravel()], axis=1)
  pts = pts[obstacle_distance(scene, pts) >= scene.agent_radius].astype(np.float32)
  codes = np.asarray(jax.jit(lambda p: gridcode.grid_code(p, cells))(jnp.asarray(pts)))
  return CodeTable(pts, codes, resolution)


@jax.jit
def _nearest(queries, table, table_sq):
  d = table_sq[None, :] - 2.0 * queries @ table.T  # |q|^2 is the same for every table row
  return jnp.argmin(d, axis=1)


def decode(codes: np.ndarray, table: CodeTable, chunk: int = 4096) -> np.ndarray:
  """Decoded positions (N, 2) of codes (N, C), in chunks of `chunk` queries."""
  codes = np.asarray(codes, dtype=np.float32).reshape(-1, table.codes.shape[1])
  t = jnp.asarray(table.codes)
  t_sq = jnp.sum(t * t, axis=1)
  out = np.empty((codes.shape[0], 2), np.float32)
  for i in range(0, codes.shape[0], chunk):
    q = codes[i:i + chunk]
    pad = chunk - q.shape[0]
    idx = np.asarray(_nearest(jnp.asarray(np.pad(q, ((0, pad), (0, 0)))), t, t_sq))[:q.shape[0]]
    out[i:i + q.shape[0]] = table.positions[idx]
  return out
