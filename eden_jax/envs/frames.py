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
