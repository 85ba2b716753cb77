"""Host-side (NumPy) geometry of a scene: distances to obstacles and free space.

Used once at env construction (the table of collision-free start cells) and by
tests and evaluation as an analytic reference independent of MJX.
"""

from __future__ import annotations

import mujoco
import numpy as np

from eden_jax.scenes.scene import Scene


def obstacle_distance(scene: Scene, xy: np.ndarray) -> np.ndarray:
  """Distance (m) from the agent's sphere centre at each (x, y) to the nearest obstacle.

  Args:
    scene: the scene.
    xy: (N, 2) agent positions; the centre height is the agent radius.

  Returns:
    (N,) Euclidean distance to the nearest obstacle surface (0 inside one).
    The agent collides where this is below `scene.agent_radius`.
  """
  xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
  pts = np.concatenate([xy, np.full((xy.shape[0], 1), scene.agent_radius)], axis=1)
  best = np.full(xy.shape[0], np.inf)
  for gtype, pos, mat, size in scene.obstacle_boxes:
    local = (pts - pos) @ mat  # world -> geom frame (mat columns are geom axes)
    if gtype == mujoco.mjtGeom.mjGEOM_BOX:
      d = np.linalg.norm(np.maximum(np.abs(local) - size, 0.0), axis=1)
    elif gtype == mujoco.mjtGeom.mjGEOM_SPHERE:
      d = np.maximum(np.linalg.norm(local, axis=1) - size[0], 0.0)
    else:  # capsule along local z, half length size[1]
      q = local.copy()
      q[:, 2] = np.clip(q[:, 2], -size[1], size[1])
      d = np.maximum(np.linalg.norm(local - q, axis=1) - size[0], 0.0)
    best = np.minimum(best, d)
  return best


def free_cells(scene: Scene, resolution: float = 0.05, goal_clearance: float | None = None,
               radius: float | None = None) -> np.ndarray:
  """Centres of grid cells where the agent fits anywhere inside the cell.

  A cell of side `resolution` is kept when its centre is at least
  `radius + resolution / sqrt(2)` from every obstacle (`radius`: the agent's,
  or e.g. a robot's circumscribed radius; so every point of the cell is
  collision-free), inside the arena, and farther than
  `goal_clearance + resolution / sqrt(2)` from the goal centre (default: the
  success radius, so no episode starts already solved).

  Returns:
    (M, 2) float32 cell centres; a start drawn uniformly from a cell and
    uniformly inside it is uniform over the union of the cells.
  """
  xmin, ymin, xmax, ymax = scene.arena
  half_diag = resolution / np.sqrt(2.0)
  xs = np.arange(xmin + resolution / 2, xmax, resolution)
  ys = np.arange(ymin + resolution / 2, ymax, resolution)
  gx, gy = np.meshgrid(xs, ys, indexing="ij")
  centres = np.stack([gx.ravel(), gy.ravel()], axis=1)
  clearance = scene.success_radius if goal_clearance is None else goal_clearance
  radius = scene.agent_radius if radius is None else radius
  ok = obstacle_distance(scene, centres) >= radius + half_diag + 1e-6
  ok &= np.linalg.norm(centres - scene.goal_xy, axis=1) > clearance + half_diag
  inset = radius + half_diag
  ok &= (centres[:, 0] >= xmin + inset) & (centres[:, 0] <= xmax - inset)
  ok &= (centres[:, 1] >= ymin + inset) & (centres[:, 1] <= ymax - inset)
  if not ok.any():
    raise ValueError(f"scene {scene.name}: no collision-free start cell at resolution {resolution}")
  return centres[ok].astype(np.float32)
