"""Pictures of an env's pose with MuJoCo's renderer: the top view of the floorplan with the agent, the agent's
camera view (the MJCF camera `eye`) and the ground-truth grid code as a grey image. `python -m eden_jax.render`
draws episodes with it, and `eden_jax.gym`'s `render()` draws the current pose.

MuJoCo's renderer needs an OpenGL backend, picked by ``MUJOCO_GL`` before mujoco is imported: ``egl`` on a GPU
machine (and with Mesa's software EGL on a CPU one), ``osmesa`` on a CPU machine with libOSMesa (Debian:
libosmesa6). `eden_jax/__init__.py` sets ``egl`` when ``MUJOCO_GL`` is unset and there is no display.
"""

from __future__ import annotations

import os

import jax
import numpy as np

PANELS = ("top", "eye", "grid_code")


class RenderError(RuntimeError):
  """Rendering cannot run here (no OpenGL backend, no MP4 writer); the message says what to install or set."""


def _renderer(model, size: int):
  import mujoco

  try:
    return mujoco.Renderer(model, size, size)
  except Exception as e:  # noqa: BLE001 (mujoco raises several types when no GL context can be made)
    raise RenderError(f"mujoco.Renderer could not start with MUJOCO_GL={os.environ.get('MUJOCO_GL')!r} ({e}); "
                      "use MUJOCO_GL=egl (GPU, or Mesa's EGL) or MUJOCO_GL=osmesa (CPU, needs libosmesa6)") from None


def grid_panel(pose: np.ndarray, cells, size: int) -> np.ndarray:
  """The grid code of `pose` under `cells` as a grey RGB image [size, size, 3] (6 rows of cells where they
  divide by 6; -1 black, +1 white)."""
  from eden_jax import gridcode

  g = np.asarray(gridcode.grid_code(jax.numpy.asarray(pose[:2]), cells))
  rows = 6 if g.size % 6 == 0 else 1
  img = ((g.reshape(rows, -1) + 1.0) / 2.0 * 255).astype(np.uint8)  # tanh-range code -> grey
  cell = max(1, size // max(img.shape))
  big = np.kron(img, np.ones((cell, cell), np.uint8))
  out = np.full((size, size), 255, np.uint8)
  top = (size - big.shape[0]) // 2
  out[top:top + big.shape[0], :big.shape[1]] = big[:, :size]
  return np.repeat(out[..., None], 3, axis=-1)


class FrameRenderer:
  """Draws poses of `scene`'s agent: `frame(pose)` is an RGB image [size, k * size, 3] of the `panels` asked for,
  side by side (top | eye | grid_code; the grid code needs `cells`). Holds one GL context: `close()` it, or use it
  as a context manager. RenderError where no OpenGL backend starts."""

  def __init__(self, scene, size: int = 240, panels: tuple[str, ...] = ("top", "eye"), cells=None):
    import mujoco

    unknown = [p for p in panels if p not in PANELS]
    if unknown or not panels:
      raise ValueError(f"panels are some of {', '.join(PANELS)}; got {panels}")
    if "grid_code" in panels and cells is None:
      raise ValueError("the grid_code panel needs the env's grid cells")
    self.scene, self.size, self.panels, self.cells = scene, size, tuple(panels), cells
    model = scene.model
    self._data = mujoco.MjData(model)
    self._mocap = int(model.body_mocapid[scene.agent_body])
    top = mujoco.MjvCamera()
    xmin, ymin, xmax, ymax = scene.arena
    top.type = mujoco.mjtCamera.mjCAMERA_FREE
    top.lookat[:] = [(xmin + xmax) / 2, (ymin + ymax) / 2, 0.0]
    top.distance = 1.25 * max(xmax - xmin, ymax - ymin)
    top.elevation, top.azimuth = -90.0, 90.0
    self._top = top
    # MuJoCo shows geom groups 0-2 by default; the goal is group 3 and the ceiling group 4 (hidden from above).
    self._from_above, self._from_eye = mujoco.MjvOption(), mujoco.MjvOption()
    self._from_above.geomgroup[3] = self._from_eye.geomgroup[3] = self._from_eye.geomgroup[4] = 1
    self._from_above.geomgroup[4] = 0
    self._r = _renderer(model, size) if set(panels) & {"top", "eye"} else None

  def frame(self, pose) -> np.ndarray:
    """The panels at `pose` (x, y, theta)."""
    import mujoco

    pose = np.asarray(pose, np.float64)
    out = []
    if self._r is not None:
      self._data.mocap_pos[self._mocap] = [pose[0], pose[1], self.scene.agent_radius]
      self._data.mocap_quat[self._mocap] = [np.cos(pose[2] / 2), 0.0, 0.0, np.sin(pose[2] / 2)]
      mujoco.mj_forward(self.scene.model, self._data)
    for p in self.panels:
      if p == "top":
        self._r.update_scene(self._data, camera=self._top, scene_option=self._from_above)
        out.append(self._r.render().copy())
      elif p == "eye":
        self._r.update_scene(self._data, camera="eye", scene_option=self._from_eye)
        out.append(self._r.render().copy())
      else:
        out.append(grid_panel(pose, self.cells, self.size))
    return np.concatenate(out, axis=1)

  def close(self) -> None:
    if self._r is not None:
      self._r.close()
      self._r = None

  def __enter__(self):
    return self

  def __exit__(self, *exc):
    self.close()


class LayoutFrameRenderer:
  """Draws poses on procedural layouts (`eden_jax.envs.procedural_env`), no OpenGL needed: `frame(pose, layout)` is
  an RGB image [size, k * size, 3] of the `panels` asked for: the top view of the layout (walls, tags, the goal's
  success disc, the agent's disc and heading) rasterized in numpy, the agent's camera view cast by the env's own
  camera (`ProceduralNavEnv.boxes` through a `Caster` of `size` pixels), the grid code of the pose."""

  def __init__(self, env, size: int = 240, panels: tuple[str, ...] = ("top", "eye")):
    from eden_jax.envs.camera import Caster

    unknown = [p for p in panels if p not in PANELS]
    if unknown or not panels:
      raise ValueError(f"panels are some of {', '.join(PANELS)}; got {panels}")
    self.env, self.size, self.panels = env, size, tuple(panels)
    cfg = env.config
    caster = Caster(size, size, np.deg2rad(cfg.fov_deg), cfg.camera_height)
    self._eye = jax.jit(lambda pose, layout: caster.render(pose, env.boxes(layout)))

  def top(self, pose: np.ndarray, layout) -> np.ndarray:
    """The top view [size, size, 3] of the layout's arena (x right, y up), 0.5 m of margin around it."""
    from eden_jax.envs.procedural_env import GOAL_RGB, WALL_RGB
    from eden_jax.scenes import procedural

    arena = np.asarray(layout.arena, np.float64)
    lo, span = arena[:2] - 0.5, max(arena[2] - arena[0], arena[3] - arena[1]) + 1.0
    px = (np.arange(self.size) + 0.5) / self.size * span
    x, y = np.meshgrid(lo[0] + px, lo[1] + px[::-1])  # row 0 at the top (largest y)
    img = np.empty((self.size, self.size, 3))
    img[:] = (0.35, 0.35, 0.38)
    radius = self.env.config.success_radius
    goal = np.asarray(layout.goal)
    img[np.hypot(x - goal[0], y - goal[1]) <= radius] = np.asarray(GOAL_RGB) * 0.6 + 0.4 * 0.35
    cell = span / self.size  # a tag is drawn at least 2 pixels deep, to be seen
    for (cx, cy, hx, hy), on in zip(np.asarray(layout.walls), np.asarray(layout.wall_mask), strict=True):
      if on:
        img[(np.abs(x - cx) <= max(hx, cell / 2)) & (np.abs(y - cy) <= max(hy, cell / 2))] = WALL_RGB
    palette = procedural.tag_palette(len(np.asarray(layout.tag_mask)))
    for corners, on, rgb in zip(np.asarray(layout.tag_corners), np.asarray(layout.tag_mask), palette, strict=True):
      if on:
        (x0, y0), (x1, y1) = corners[0, :2], corners[1, :2]
        hx, hy = max(abs(x1 - x0) / 2, cell), max(abs(y1 - y0) / 2, cell)
        img[(np.abs(x - (x0 + x1) / 2) <= hx) & (np.abs(y - (y0 + y1) / 2) <= hy)] = rgb
    p = np.asarray(pose, np.float64)
    agent = self.env.config.layout.agent_radius
    img[np.hypot(x - p[0], y - p[1]) <= agent] = (0.9, 0.1, 0.1)
    along = (x - p[0]) * np.cos(p[2]) + (y - p[1]) * np.sin(p[2])
    across = -(x - p[0]) * np.sin(p[2]) + (y - p[1]) * np.cos(p[2])
    img[(along >= 0) & (along <= 2 * agent) & (np.abs(across) <= max(cell, agent / 5))] = (1.0, 1.0, 1.0)
    return np.clip(np.round(img * 255), 0, 255).astype(np.uint8)

  def frame(self, pose, layout) -> np.ndarray:
    """The panels at `pose` (x, y, theta) on `layout` (one `procedural.Layout`, numpy or jax arrays)."""
    out = []
    for p in self.panels:
      if p == "top":
        out.append(self.top(pose, layout))
      elif p == "eye":
        out.append(np.asarray(self._eye(jax.numpy.asarray(pose, jax.numpy.float32),
                                        jax.tree.map(jax.numpy.asarray, layout))))
      else:
        out.append(grid_panel(np.asarray(pose), self.env.cells, self.size))
    return np.concatenate(out, axis=1)
