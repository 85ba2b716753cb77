"""An egocentric RGB camera rendered in JAX by ray casting, exact for floorplans of vertical boxes.

Every geom the camera can see in these scenes (walls and objects, tags, the
goal box) is a box standing upright (rotated about z only), between a floor
plane and a ceiling. For such a scene a pinhole image can be cast column by
column: the ray of image column u, d = forward + u tan(fov/2) right, runs
through each box's footprint (a 2-d slab test) for depths t in [t_in, t_out],
t being exactly the depth along the camera's forward axis; pixel row v of that
column is at height z = camera_height + t v tan(fov/2) at depth t, so it
hits the box where that height lies in the box's range for some t of the
interval (through a side face, or the top or bottom face), and shows the
nearest box hit, else the floor (v < 0) or the ceiling (v > 0). This is the
image a 3-d ray caster gives, at the cost of boxes x columns slab tests plus
an interval intersection per pixel and box.

Colours are flat: each geom's rgba from the model, x-facing faces darker than
y-facing ones (a fixed light direction), so walls, floor, ceiling, the goal box
and every tag are told apart. Pixel (0, 0) is the top-left; `geom_ids` gives
the geom seen at each pixel (-1 floor, -2 ceiling), as mujoco's segmentation
rendering does.

`Caster` renders any `Boxes` table, traced arrays included (a floorplan drawn inside the program:
`eden_jax.envs.procedural_env`), boxes masked off never seen; `Camera` is a fixed scene's, its table read once from
the MuJoCo model.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from eden_jax.scenes import GROUP_GOAL, GROUP_OBSTACLE, GROUP_TAG, Scene

FLOOR, CEILING = -1, -2
_X_FACE_SHADE = 0.75  # brightness of faces whose normal is along the box's local x axis
_TOP_SHADE = 0.9  # ... and of top and bottom faces
_SKY = np.array([0.9, 0.9, 0.9])  # ceiling colour when the scene has no ceiling geom


@dataclasses.dataclass(frozen=True)
class CameraConfig:
  """The egocentric camera (defaults: the paper's 96 x 96 RGB, 60 degrees)."""

  width: int = 96
  """Image columns."""
  height: int = 96
  """Image rows."""
  fov_deg: float | None = None
  """Field of view (degrees, both axes of a square image; the vertical one otherwise); None: the scene camera's."""


class Boxes(NamedTuple):
  """The caster's scene: B upright boxes (arrays; traced ones for a floorplan drawn inside the program).

  centre (B, 2), yaw (B,) about z, half (B, 2) half sizes along the box's own x and y, zlo and zhi (B,) its bottom
  and top, rgb (B, 3) in [0, 1], mask (B,) bool: which boxes exist (a padded table's others are never seen)."""

  centre: jax.Array
  yaw: jax.Array
  half: jax.Array
  zlo: jax.Array
  zhi: jax.Array
  rgb: jax.Array
  mask: jax.Array


class Caster:
  """Renders uint8 images [H, W, 3] from an agent pose (x, y, theta) of any `Boxes` table, at a fixed camera
  height between a floor and a ceiling of fixed colours; one env, vmap for more."""

  def __init__(self, width: int, height: int, fov: float, camera_height: float, floor_rgb=(0.35, 0.35, 0.38),
               ceiling_rgb=_SKY):
    if width < 1 or height < 1:
      raise ValueError(f"camera image must be at least 1 x 1, got {width} x {height}")
    self.camera_height = float(camera_height)
    self._floor_rgb = np.asarray(floor_rgb, np.float32)
    self._ceiling_rgb = np.asarray(ceiling_rgb, np.float32)
    self._tan_v = float(np.tan(fov / 2))
    self._tan_u = self._tan_v * width / height  # square pixels
    self._u = ((2 * np.arange(width) + 1) / width - 1).astype(np.float32)  # left to right
    self._v = (1 - (2 * np.arange(height) + 1) / height).astype(np.float32)  # top to bottom

  def _footprints(self, pose, boxes: Boxes):
    """Per column and box: the depth interval [t_in, t_out] of the ray inside the box's footprint
    (t_in > t_out if it misses) and whether it enters through an x face. [W, B] each."""
    x, y, th = pose[0], pose[1], pose[2]
    f = jnp.stack([jnp.cos(th), jnp.sin(th)])
    r = jnp.stack([jnp.sin(th), -jnp.cos(th)])  # the camera's right
    d = f[None, :] + (self._u * self._tan_u)[:, None] * r[None, :]  # [W, 2], forward component 1
    c, s = jnp.cos(boxes.yaw), jnp.sin(boxes.yaw)
    rel = jnp.stack([x, y]) - boxes.centre  # [B, 2] camera relative to box centre, world frame
    o = jnp.stack([c * rel[:, 0] + s * rel[:, 1], -s * rel[:, 0] + c * rel[:, 1]], -1)  # [B, 2] box frame
    dl = jnp.stack([c[None] * d[:, None, 0] + s[None] * d[:, None, 1],
                    -s[None] * d[:, None, 0] + c[None] * d[:, None, 1]], -1)  # [W, B, 2]
    parallel = jnp.abs(dl) < 1e-9
    safe = jnp.where(parallel, 1.0, dl)
    t1 = (-boxes.half[None] - o[None]) / safe
    t2 = (boxes.half[None] - o[None]) / safe
    inside = jnp.abs(o[None]) <= boxes.half[None]  # parallel to a slab: inside it for all t, or never
    lo = jnp.where(parallel, jnp.where(inside, -jnp.inf, jnp.inf), jnp.minimum(t1, t2))
    hi = jnp.where(parallel, jnp.where(inside, jnp.inf, -jnp.inf), jnp.maximum(t1, t2))
    t_in = jnp.maximum(lo[..., 0], lo[..., 1])
    t_out = jnp.minimum(hi[..., 0], hi[..., 1])
    return t_in, t_out, lo[..., 0] >= lo[..., 1]

  def render_ids(self, pose, boxes: Boxes):
    """(index into the box table, or -1 floor / -2 ceiling, [H, W]; shade code [H, W]: 0 a y face,
    1 an x face, 2 a top or bottom face)."""
    t_in, t_out, x_face = self._footprints(pose, boxes)  # [W, B]
    t_in = jnp.maximum(t_in, 1e-6)  # only what lies in front of the camera
    k = (self._v * self._tan_v)[:, None, None]  # [H, 1, 1] height gained per unit of depth
    h = self.camera_height
    # Depths where the ray is within the box's height range: [a, b] (all depths when level and inside).
    flat = jnp.abs(k) < 1e-9
    ks = jnp.where(flat, 1.0, k)
    za, zb = (boxes.zlo - h) / ks, (boxes.zhi - h) / ks
    in_height = (boxes.zlo <= h) & (h <= boxes.zhi)
    a = jnp.where(flat, jnp.where(in_height, -jnp.inf, jnp.inf), jnp.minimum(za, zb))
    b = jnp.where(flat, jnp.where(in_height, jnp.inf, -jnp.inf), jnp.maximum(za, zb))
    enter = jnp.maximum(t_in[None], a)  # [H, W, B]
    leave = jnp.minimum(t_out[None], b)
    depth = jnp.where((enter <= leave) & boxes.mask, enter, jnp.inf)
    idx = jnp.argmin(depth, axis=-1)  # [H, W]
    nearest = jnp.take_along_axis(depth, idx[..., None], -1)[..., 0]
    seen = jnp.isfinite(nearest)
    up = (self._v > 0)[:, None]
    ids = jnp.where(seen, idx, jnp.where(up, CEILING, FLOOR))
    side = jnp.take_along_axis(jnp.broadcast_to(t_in[None], depth.shape), idx[..., None], -1)[..., 0] >= nearest
    xf = jnp.take_along_axis(jnp.broadcast_to(x_face[None], depth.shape), idx[..., None], -1)[..., 0]
    shade = jnp.where(side, xf.astype(jnp.int32), 2)
    return ids, jnp.where(seen, shade, 0)

  def render(self, pose, boxes: Boxes) -> jax.Array:
    """uint8 RGB image [H, W, 3] of `boxes` seen from `pose` (x, y, theta)."""
    ids, shade = self.render_ids(pose, boxes)
    table = jnp.concatenate([jnp.asarray(boxes.rgb, jnp.float32), self._ceiling_rgb[None], self._floor_rgb[None]])
    # ids -2 / -1 index the ceiling / floor rows at the end of the table.
    light = jnp.asarray([1.0, _X_FACE_SHADE, _TOP_SHADE])[shade]
    rgb = table[ids] * light[..., None]
    return jnp.clip(jnp.round(rgb * 255.0), 0, 255).astype(jnp.uint8)


class Camera:
  """The camera of a fixed scene: its MuJoCo model's boxes as a static `Boxes` table, rendered by `Caster`."""

  def __init__(self, scene: Scene, cfg: CameraConfig = CameraConfig()):
    if cfg.width < 1 or cfg.height < 1:
      raise ValueError(f"camera image must be at least 1 x 1, got {cfg.width} x {cfg.height}")
    self.cfg = cfg
    self.scene = scene
    model = scene.model
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    boxes, ids = [], []
    ceiling_z, ceiling_rgb = np.inf, _SKY
    floor_rgb = np.array([0.35, 0.35, 0.38])
    for g in range(model.ngeom):
      rgba = model.mat_rgba[model.geom_matid[g]] if model.geom_matid[g] >= 0 else model.geom_rgba[g]
      if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE:
        floor_rgb = rgba[:3]
        continue
      if model.geom_type[g] != mujoco.mjtGeom.mjGEOM_BOX or g == scene.agent_geom:
        continue
      group = model.geom_group[g]
      pos, mat, size = data.geom_xpos[g], data.geom_xmat[g].reshape(3, 3), model.geom_size[g]
      if group not in (GROUP_OBSTACLE, GROUP_TAG, GROUP_GOAL):
        # A thin horizontal box above the walls is the ceiling.
        if pos[2] - size[2] >= scene.camera_height:
          ceiling_z, ceiling_rgb = min(ceiling_z, pos[2] - size[2]), rgba[:3]
        continue
      if abs(mat[2, 2] - 1.0) > 1e-6:
        raise ValueError(f"camera: geom {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g)!r} is not upright "
                         "(rotated about z only); the column caster needs vertical boxes")
      yaw = np.arctan2(mat[1, 0], mat[0, 0])
      boxes.append([pos[0], pos[1], yaw, size[0], size[1], pos[2] - size[2], pos[2] + size[2], *rgba[:3]])
      ids.append(g)
    b = np.asarray(boxes, np.float32)
    self.geom_ids_table = np.asarray(ids, np.int32)
    self.boxes = Boxes(b[:, 0:2], b[:, 2], b[:, 3:5], b[:, 5], b[:, 6], b[:, 7:10], np.ones(len(b), bool))
    fov = np.deg2rad(cfg.fov_deg) if cfg.fov_deg is not None else scene.fovy
    self.caster = Caster(cfg.width, cfg.height, fov, scene.camera_height, floor_rgb, ceiling_rgb)

  def render_ids(self, pose):
    """`Caster.render_ids` of the scene's boxes (indices into its table, `geom_ids_table`)."""
    return self.caster.render_ids(pose, self.boxes)

  def render(self, pose) -> jax.Array:
    """uint8 RGB image [H, W, 3] seen from `pose` (x, y, theta)."""
    return self.caster.render(pose, self.boxes)

  def geom_ids(self, pose) -> jax.Array:
    """MuJoCo geom id seen at each pixel [H, W] (-1 floor, -2 ceiling)."""
    ids, _ = self.render_ids(pose)
    return jnp.where(ids >= 0, jnp.asarray(self.geom_ids_table)[jnp.maximum(ids, 0)], ids)
