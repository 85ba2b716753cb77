"""Shortest collision-free path lengths to the goal, for SPL.

The free space is an occupancy grid inflated by the agent radius (a cell is
free when the agent's centre may stand there). Distances come from one
Dijkstra search out of the goal disc over a 16-connected grid (the 8
neighbours plus the 8 knight moves, each allowed only when every cell of its
bounding box is free). That is A* with a zero heuristic for every start at
once; 16-connectivity keeps the length within about 3 % of the true
any-angle shortest path.
"""

from __future__ import annotations

import functools

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from eden_jax.scenes.geometry import obstacle_distance
from eden_jax.scenes.scene import Scene

_MOVES = [(1, 0), (0, 1), (1, 1), (1, -1), (1, 2), (2, 1), (2, -1), (1, -2)]  # the other 8 are reverses


@functools.lru_cache(maxsize=8)
def _field(scene: Scene, resolution: float):
  xmin, ymin, xmax, ymax = scene.arena
  nx, ny = int(round((xmax - xmin) / resolution)), int(round((ymax - ymin) / resolution))
  xs = xmin + (np.arange(nx) + 0.5) * resolution
  ys = ymin + (np.arange(ny) + 0.5) * resolution
  gx, gy = np.meshgrid(xs, ys, indexing="ij")
  centres = np.stack([gx.ravel(), gy.ravel()], axis=1)
  free = (obstacle_distance(scene, centres) >= scene.agent_radius).reshape(nx, ny)
  idx = np.arange(nx * ny).reshape(nx, ny)
  rows, cols, w = [], [], []
  for dx, dy in _MOVES:
    lx, hx, ly, hy = max(0, -dx), nx - max(0, dx), max(0, -dy), ny - max(0, dy)
    view = lambda sx, sy: free[lx + sx:hx + sx, ly + sy:hy + sy]
    # Allowed when every cell of the move's bounding box is free (no corner cutting).
    ok = np.ones((hx - lx, hy - ly), dtype=bool)
    for sx in range(min(0, dx), max(0, dx) + 1):
      for sy in range(min(0, dy), max(0, dy) + 1):
        ok &= view(sx, sy)
    src = idx[lx:hx, ly:hy][ok]
    dst = idx[lx + dx:hx + dx, ly + dy:hy + dy][ok]
    rows += [src, dst]
    cols += [dst, src]
    w += [np.full(src.size, resolution * np.hypot(dx, dy))] * 2
  graph = coo_matrix((np.concatenate(w), (np.concatenate(rows), np.concatenate(cols))), shape=(nx * ny,) * 2)
  goal = np.nonzero(free.ravel() & (np.linalg.norm(centres - scene.goal_xy, axis=1) <= scene.success_radius))[0]
  dist = dijkstra(graph.tocsr(), directed=False, indices=goal, min_only=True)
  return dist.reshape(nx, ny), (xmin, ymin), free


def shortest_path_length(scene: Scene, starts: np.ndarray, resolution: float = 0.05) -> np.ndarray:
  """Shortest collision-free path length (m) from each start (N, 2) into the goal disc; inf if cut off."""
  dist, (x0, y0), _ = _field(scene, resolution)
  starts = np.asarray(starts, dtype=np.float64).reshape(-1, 2)
  i = np.clip(((starts[:, 0] - x0) / resolution).astype(int), 0, dist.shape[0] - 1)
  j = np.clip(((starts[:, 1] - y0) / resolution).astype(int), 0, dist.shape[1] - 1)
  inside = np.linalg.norm(starts - scene.goal_xy, axis=1) <= scene.success_radius
  return np.where(inside, 0.0, dist[i, j])
