"""Top-view pictures of a scene: walls, tags, doors, goal, and agent trajectories."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from eden_jax.scenes import Scene  # noqa: E402


def draw_floorplan(ax, scene: Scene) -> None:
  """Obstacles (grey), tags (coloured ticks), doors (dashed), goal box and success disc."""
  for gtype, pos, mat, size in scene.obstacle_boxes:
    if gtype == mujoco.mjtGeom.mjGEOM_BOX:
      corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * size[:2]
      pts = corners @ mat[:2, :2].T + pos[:2]
      ax.add_patch(plt.Polygon(pts, color="0.45", lw=0))
    else:
      ax.add_patch(plt.Circle(pos[:2], size[0], color="0.45", lw=0))
  for i, c in enumerate(scene.landmark_corners):
    ax.plot(c[[0, 1], 0], c[[0, 1], 1], color=plt.cm.tab20(i % 20), lw=3, solid_capstyle="butt")
  for name, d in zip(scene.door_names, scene.door_centres):
    ax.annotate(name, d, color="0.3", fontsize=7, ha="center", va="center")
  g = scene.goal_xy
  ax.add_patch(plt.Circle(g, scene.success_radius, color="tab:blue", alpha=0.15, lw=0))
  ax.add_patch(plt.Rectangle(g - 0.25, 0.5, 0.5, color="tab:blue"))
  xmin, ymin, xmax, ymax = scene.arena
  ax.set_xlim(xmin - 0.3, xmax + 0.3)
  ax.set_ylim(ymin - 0.3, ymax + 0.3)
  ax.set_aspect("equal")
  ax.set_xlabel("x (m)")
  ax.set_ylabel("y (m)")


def plot_trajectories(scene: Scene, paths: list[np.ndarray], successes: list[bool], out: str | Path,
                      title: str = "") -> None:
  """PNG of trajectories (each (T_i, 2)) over the floorplan; failures dashed."""
  fig, ax = plt.subplots(figsize=(5, 5), dpi=120)
  draw_floorplan(ax, scene)
  for k, (p, ok) in enumerate(zip(paths, successes)):
    color = plt.cm.tab10(k % 10)
    ax.plot(p[:, 0], p[:, 1], color=color, lw=1.2, ls="-" if ok else "--")
    ax.plot(p[0, 0], p[0, 1], "o", color=color, ms=4)
  ax.set_title(title, fontsize=9)
  fig.tight_layout()
  fig.savefig(out)
  plt.close(fig)


def draw_layout(ax, layout, success_radius: float) -> None:
  """One procedural layout (`eden_jax.scenes.procedural.Layout` as numpy arrays): walls (grey), doors (dotted
  gaps), tags (coloured ticks), the goal and its success disc."""
  for (cx, cy, hx, hy), on in zip(layout.walls, layout.wall_mask):
    if on:
      ax.add_patch(plt.Rectangle((cx - hx, cy - hy), 2 * hx, 2 * hy, color="0.45", lw=0))
  for (x0, y0, x1, y1), on in zip(layout.doors, layout.door_mask):
    if on:
      ax.plot(*_door_line(x0, y0, x1, y1), color="0.6", lw=0.8, ls=":")
  for k, (corners, on) in enumerate(zip(layout.tag_corners, layout.tag_mask)):
    if on:
      ax.plot(corners[[0, 1], 0], corners[[0, 1], 1], color=plt.cm.tab20(k % 20), lw=2.5, solid_capstyle="butt")
  g = np.asarray(layout.goal)
  ax.add_patch(plt.Circle(g, success_radius, color="tab:blue", alpha=0.15, lw=0))
  ax.add_patch(plt.Rectangle(g - 0.15, 0.3, 0.3, color="tab:blue"))
  w, h = float(layout.arena[2]), float(layout.arena[3])
  ax.set_xlim(-0.4, w + 0.4)
  ax.set_ylim(-0.4, h + 0.4)
  ax.set_aspect("equal")
  ax.tick_params(labelsize=6)


def _door_line(x0, y0, x1, y1):
  """The door's gap as the line along its wall's centre."""
  if x1 - x0 < y1 - y0:  # a gap in a vertical wall: along y
    return [(x0 + x1) / 2] * 2, [y0, y1]
  return [x0, x1], [(y0 + y1) / 2] * 2


def plot_layout_trajectories(layouts: list, paths: list[np.ndarray], successes: list[bool], success_radius: float,
                             out: str | Path, title: str = "") -> None:
  """PNG of one panel per episode: its layout and its trajectory (failures dashed)."""
  n = len(paths)
  cols = min(4, n)
  rows = -(-n // cols)
  fig, axes = plt.subplots(rows, cols, figsize=(2.6 * cols, 2.6 * rows + 0.3), dpi=110, squeeze=False)
  for k, ax in enumerate(axes.ravel()):
    if k >= n:
      ax.axis("off")
      continue
    draw_layout(ax, layouts[k], success_radius)
    p, ok = paths[k], successes[k]
    ax.plot(p[:, 0], p[:, 1], color="tab:green" if ok else "tab:red", lw=1.1, ls="-" if ok else "--")
    ax.plot(p[0, 0], p[0, 1], "o", color="k", ms=3)
  fig.suptitle(title, fontsize=9)
  fig.tight_layout()
  fig.savefig(out)
  plt.close(fig)
