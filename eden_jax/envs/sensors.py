"""Sensors: pure functions of the scene and the agent's pose (one env; batch with vmap).

Frames and units: world x right, y up, z up from the floor; pose = (x, y, theta)
in metres and radians, theta measured from +x counter-clockwise. The camera
sits at the agent centre, `camera_height` above the floor, looking along
theta, with a square image and `fovy` field of view in both directions.
Normalized image coordinates (u, v) lie in [-1, 1]: u to the image's right,
v up; a point at camera coordinates (right, up, forward) = (xc, yc, zc) maps to
u = xc / (zc tan(fov / 2)), v = yc / (zc tan(fov / 2)).

All ray casts run on a reduced model that holds only the geoms a ray can hit
(obstacles and the goal box), so each ray tests a handful of boxes instead of
every tag and the floor: by the slab test of `eden_jax.envs.raycast` where all
of them are boxes (every shipped scene), else by `mjx.ray`.
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from eden_jax import gridcode
from eden_jax.envs.camera import Camera, CameraConfig
from eden_jax.envs.raycast import BoxCaster
from eden_jax.envs import visual_features as features
from eden_jax.scenes import GROUP_GOAL, GROUP_OBSTACLE, Scene

# Observation pieces and their sizes (landmark size depends on the scene).
POSITION_ENCODINGS = ("heading", "appendix")  # SensorConfig.position_encoding
SENSOR_NAMES = ("grid", "head_direction", "position", "detector", "landmarks", "velocity", "lidar", "image", "visual")
_OCCLUSION_EPS = 5e-3  # m: a hit closer than the target by more than this occludes it
_NEAR = 1e-2  # m: points closer than this in front of the camera are not projected
OBJECT_FEATURES = 6  # per object, besides its class one-hot: seen, sin/cos of bearing, width, height, visible fraction
_OBJECT_SPREAD = 0.6  # the sight-line points sit this fraction of the half extent from the object's centre


def encode_position(pose: jnp.ndarray, lo, span, reading: str) -> jnp.ndarray:
  """The position baseline's 4 numbers of `pose` (x, y, theta) over the box [lo, lo + span] in one of its two
  readings (`POSITION_ENCODINGS`; `Sensors.position` says which is which)."""
  u = 2.0 * (pose[:2] - lo) / span - 1.0
  if reading == "appendix":
    a = jnp.pi * u / 2
    return jnp.stack([jnp.sin(a[0]), jnp.cos(a[0]), jnp.sin(a[1]), jnp.cos(a[1])])
  return jnp.concatenate([u, gridcode.head_direction(pose[2])])


def encode_detection(u: jnp.ndarray, seen: jnp.ndarray) -> jnp.ndarray:
  """The goal detector's reading (2,): (sin(pi u / 2), cos(pi u / 2)) of the goal's normalized image x `u`
  (clipped to [-1, 1]); zeros where not `seen`."""
  u = jnp.clip(u, -1.0, 1.0)
  return jnp.stack([jnp.sin(jnp.pi * u / 2), jnp.cos(jnp.pi * u / 2)]) * seen.astype(jnp.float32)


def encode_tag(vis: jnp.ndarray, centre_uv: jnp.ndarray, corners_uv) -> jnp.ndarray:
  """The tag features (L + 16,) of `Sensors.tags` from each tag's visibility (L,) and centre's image coordinates
  (L, 2): the visible tag nearest the image centre, as its one-hot id and the image coordinates of its corners
  (`corners_uv(i)`: (4, 2) of tag i) clipped to [-1, 1] and encoded [sin(pi c / 2), cos(pi c / 2)]; zeros when
  none is visible."""
  idx = jnp.argmin(jnp.where(vis, jnp.sum(centre_uv**2, axis=-1), jnp.inf))
  c = jnp.clip(corners_uv(idx).reshape(-1), -1.0, 1.0)
  enc = jnp.concatenate([jnp.sin(jnp.pi * c / 2), jnp.cos(jnp.pi * c / 2)])
  onehot = jax.nn.one_hot(idx, vis.shape[0], dtype=jnp.float32)
  return jnp.concatenate([onehot, enc]) * vis[idx].astype(jnp.float32)


def _ray_model(scene: Scene) -> tuple[mjx.Model, mjx.Data, BoxCaster | None]:
  """MJX model/data holding only obstacles and the goal (what rays can hit), and their slab-test caster (None
  unless every one is a box)."""
  spec = mujoco.MjSpec.from_file(str(scene.mjcf_path))
  for g in list(spec.geoms):
    if g.group not in (GROUP_OBSTACLE, GROUP_GOAL):
      spec.delete(g)
  model = spec.compile()
  data = mujoco.MjData(model)
  mujoco.mj_kinematics(model, data)
  return mjx.put_model(model), mjx.put_data(model, data), BoxCaster.from_model(model, data)


@dataclasses.dataclass(frozen=True)
class SensorConfig:
  """Sensor settings (defaults: docs/design.md)."""

  lidar_beams: int = 36
  """LiDAR beams, evenly spaced over 360 degrees starting straight ahead, counter-clockwise."""
  lidar_range: float = 5.0
  """LiDAR clip distance (m); readings are distance / range in [0, 1]."""
  lidar_rays_per_beam: int = 1
  """Rays per beam, spread evenly over the beam's 360 / beams degree sector; the beam reads their mean clipped
  distance (a real LiDAR's many rays averaged into sectors, as the paper's Gazebo agent reads it)."""
  lidar_noise: float = 0.0
  """Std (m) of Gaussian noise on each beam's distance (then clipped to [0, range])."""
  detector_miss_rate: float = 0.0
  """Probability that the goal detector misses a visible goal."""
  detector_noise: float = 0.0
  """Std of Gaussian noise on the detected normalized image x."""
  camera: CameraConfig = CameraConfig()
  """The egocentric RGB camera (the image modality)."""
  visual_extractor: str = "random_patches"
  """Image-feature extractor of the `visual` sensor (camera image -> vector; the paper's DINOv2 path):
  a name registered in eden_jax.envs.visual_features (DINOv2 weights are not shipped)."""
  position_encoding: str = "appendix"
  """The position sensor, in one of the paper's two readings (both 4 numbers; `POSITION_ENCODINGS`):
  appendix (its RL-policies appendix: "normalized with respect to environment bounds and encoded using sine and
  cosine, yielding a final 4-dimensional input vector", no orientation; the default, the reading that
  reproduces the paper's position result at its budget: experiments/REPORT.md) or heading (its Baselines
  section: "the raw [x, y] position of the agent, normalized by the scenario's maximum bounds, ... alongside a
  sine and cosine encoding of the agent's orientation")."""


class Sensors:
  """The scene's sensors, with their constants precomputed once.

  Every method maps one pose (3,) (and, for velocity, the normalized velocity)
  to a float32 vector; none touches the host, so all are jittable and vmappable.
  """

  def __init__(self, scene: Scene, grid: gridcode.GridCodeConfig, cfg: SensorConfig):
    self.scene, self.cfg = scene, cfg
    self.cells = gridcode.make_grid_cells(grid)
    self._rm, self._rd, self._boxes = _ray_model(scene)
    self._group_obstacle = tuple(int(i == GROUP_OBSTACLE) for i in range(mujoco.mjNGROUP))
    self._group_lidar = tuple(int(i in (GROUP_OBSTACLE, GROUP_GOAL)) for i in range(mujoco.mjNGROUP))
    self._tan = float(np.tan(scene.fovy / 2))
    self._lm_centres = scene.landmark_centres.astype(np.float32)
    self._lm_corners = scene.landmark_corners.astype(np.float32)
    self._lm_normals = scene.landmark_normals.astype(np.float32)
    self._goal = np.array([*scene.goal_xy, scene.goal_z], dtype=np.float32)
    self._ob_centres = scene.object_centres.astype(np.float32)
    self._ob_half = scene.object_half_sizes.astype(np.float32)
    self._ob_onehot = np.eye(max(len(scene.object_classes), 1), dtype=np.float32)[scene.object_class]
    xmin, ymin, xmax, ymax = scene.arena
    self._lo = np.array([xmin, ymin], np.float32)
    self._span = np.array([xmax - xmin, ymax - ymin], np.float32)
    if cfg.position_encoding not in POSITION_ENCODINGS:
      raise ValueError(f"unknown position encoding {cfg.position_encoding!r}; choose {' or '.join(POSITION_ENCODINGS)}")
    if cfg.lidar_beams < 1 or cfg.lidar_rays_per_beam < 1 or cfg.lidar_noise < 0 or cfg.lidar_range <= 0:
      raise ValueError(f"LiDAR needs beams >= 1, rays per beam >= 1, noise >= 0 and range > 0, got "
                       f"{cfg.lidar_beams}, {cfg.lidar_rays_per_beam}, {cfg.lidar_noise}, {cfg.lidar_range}")
    sector = 2 * np.pi / cfg.lidar_beams
    offsets = ((np.arange(cfg.lidar_rays_per_beam) + 0.5) / cfg.lidar_rays_per_beam - 0.5) * sector
    ang = sector * np.arange(cfg.lidar_beams)[:, None] + offsets[None, :]  # [beams, rays per beam]
    self._lidar_angles = ang.astype(np.float32)

  @functools.cached_property
  def camera(self) -> Camera:
    return Camera(self.scene, self.cfg.camera)

  @functools.cached_property
  def extractor(self) -> features.Extractor:
    return features.make(self.cfg.visual_extractor)

  def visual(self, pose: jnp.ndarray) -> jnp.ndarray:
    """Image features (extractor size,) of the camera's image: the paper's DINO path (`features`)."""
    return self.extractor(self.image(pose)).astype(jnp.float32)

  def shape(self, name: str) -> tuple[int, ...]:
    """Shape of one reading: (size,) for vectors, (height, width, 3) uint8 for the image."""
    if name == "image":
      return (self.cfg.camera.height, self.cfg.camera.width, 3)
    return (self.size(name),)

  def image(self, pose: jnp.ndarray) -> jnp.ndarray:
    """uint8 RGB image (height, width, 3) of the egocentric camera (`eden_jax.envs.camera`)."""
    return self.camera.render(pose)

  def size(self, name: str) -> int:
    if name == "image":
      return int(np.prod(self.shape("image")))
    return {
        "grid": self.cells.spacing.shape[0],
        "head_direction": 2,
        "position": 4,
        "detector": 2,
        "landmarks": ((self.scene.num_landmarks + 16) if self.scene.num_landmarks else 0)
                     + self.scene.num_objects * (len(self.scene.object_classes) + OBJECT_FEATURES),
        "velocity": 2,
        "lidar": self.cfg.lidar_beams,
        "visual": self.extractor.size,
    }[name]

  # -- ray casting ---------------------------------------------------------------

  def ray_distance(self, origin: jnp.ndarray, direction: jnp.ndarray, lidar: bool = False) -> jnp.ndarray:
    """Distance (m) along unit `direction` (N, 3) from `origin` (3,) to the first hit; inf if none."""
    group = self._group_lidar if lidar else self._group_obstacle
    if self._boxes is not None:
      return self._boxes.distance(origin, direction, group)
    cast = lambda vec: mjx.ray(self._rm, self._rd, origin, vec, geomgroup=group)[0]
    dist = jax.vmap(cast)(direction)
    return jnp.where(dist < 0, jnp.inf, dist)

  def _camera(self, pose):
    x, y, th = pose[0], pose[1], pose[2]
    c, s = jnp.cos(th), jnp.sin(th)
    cam = jnp.stack([x, y, jnp.full_like(x, self.scene.camera_height)])
    forward = jnp.stack([c, s, jnp.zeros_like(c)])
    right = jnp.stack([s, -c, jnp.zeros_like(c)])
    return cam, forward, right

  def project(self, pose: jnp.ndarray, points: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray]:
    """Normalized image coordinates (..., 2) of world points (..., 3), and their depth zc (...)."""
    cam, forward, right = self._camera(pose)
    d = points - cam
    zc = d @ forward
    uv = jnp.stack([d @ right, d[..., 2]], axis=-1) / (jnp.maximum(zc, _NEAR)[..., None] * self._tan)
    return uv, zc

  # -- sensors -------------------------------------------------------------------

  def grid(self, pose: jnp.ndarray) -> jnp.ndarray:
    return gridcode.grid_code(pose[:2], self.cells)

  def head_direction(self, pose: jnp.ndarray) -> jnp.ndarray:
    return gridcode.head_direction(pose[2])

  def position(self, pose: jnp.ndarray) -> jnp.ndarray:
    """The position baseline's 4 numbers, u = [x, y] scaled to [-1, 1] over the arena:
    heading: [u_x, u_y, sin theta, cos theta];
    appendix: [sin(pi u_x / 2), cos(pi u_x / 2), sin(pi u_y / 2), cos(pi u_y / 2)] (each coordinate an angle
    in [-pi/2, pi/2], so that the pair tells every position apart, as the detector's encoding of its image x)."""
    return encode_position(pose, self._lo, self._span, self.cfg.position_encoding)

  def lidar(self, pose: jnp.ndarray, key: jax.Array | None = None) -> jnp.ndarray:
    """(beams,) distances clipped at `lidar_range` and divided by it, beam 0 straight ahead, counter-clockwise.

    Each beam averages the clipped distances of its `lidar_rays_per_beam` rays; with `key` and
    `lidar_noise`, Gaussian noise is added before the final clip.
    """
    cfg = self.cfg
    origin = jnp.stack([pose[0], pose[1], jnp.full_like(pose[0], self.scene.lidar_height)])
    a = (pose[2] + self._lidar_angles).reshape(-1)
    dirs = jnp.stack([jnp.cos(a), jnp.sin(a), jnp.zeros_like(a)], axis=-1)
    dist = jnp.minimum(self.ray_distance(origin, dirs, lidar=True), cfg.lidar_range)
    dist = jnp.mean(dist.reshape(self._lidar_angles.shape), axis=-1)
    if key is not None and cfg.lidar_noise > 0:
      dist = jnp.clip(dist + cfg.lidar_noise * jax.random.normal(key, dist.shape), 0.0, cfg.lidar_range)
    return dist / cfg.lidar_range

  def visible(self, pose: jnp.ndarray, points: jnp.ndarray, normals: jnp.ndarray | None = None,
              vertical: bool = True) -> jnp.ndarray:
    """(N,) bool: in front, inside the field of view, facing the camera, not occluded."""
    cam, _, _ = self._camera(pose)
    uv, zc = self.project(pose, points)
    ok = zc > _NEAR
    ok &= jnp.abs(uv[..., 0]) <= 1.0
    if vertical:
      ok &= jnp.abs(uv[..., 1]) <= 1.0
    if normals is not None:
      ok &= jnp.sum(normals * (cam - points), axis=-1) > 0.0
    d = points - cam
    dist = jnp.linalg.norm(d, axis=-1)
    hit = self.ray_distance(cam, d / dist[..., None])
    return ok & (hit > dist - _OCCLUSION_EPS)

  def landmarks(self, pose: jnp.ndarray) -> jnp.ndarray:
    """The encoder's landmark features: the tags' part (`tags`, where the scene has tags), then the objects'
    (`objects`, where it has object landmarks)."""
    parts = []
    if self.scene.num_landmarks:
      parts.append(self.tags(pose))
    if self.scene.num_objects:
      parts.append(self.objects(pose))
    return jnp.concatenate(parts)

  def tags(self, pose: jnp.ndarray) -> jnp.ndarray:
    """Tag features (L + 16,): the visible tag nearest the image centre.

    One-hot id (L), then its corners TL, TR, BR, BL projected to normalized
    image coordinates c = (u1, v1, ..., u4, v4) clipped to [-1, 1] and
    encoded as [sin(pi c / 2) (8), cos(pi c / 2) (8)]. All zeros when no tag
    is visible (a zero pair is never a valid (sin, cos) encoding).
    """
    vis = self.visible(pose, self._lm_centres, self._lm_normals)
    uv, _ = self.project(pose, self._lm_centres)
    return encode_tag(vis, uv, lambda i: self.project(pose, jnp.asarray(self._lm_corners)[i])[0])

  def object_sight(self, pose: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray, jnp.ndarray, jnp.ndarray]:
    """Per object, the image coordinates (K, 5, 2) and depths (K, 5) of its 5 sight-line points (the bounding
    box's centre and the points `_OBJECT_SPREAD` of its half extent to the camera's left, right, up and
    down); whether each is seen
    (K, 5): in the image and not occluded (the ray cast from the camera hits nothing before the ray enters
    the object's box: the object's own parts are not occluders); and the extent of the box across the
    view (K,) (half width along the camera's right)."""
    cam, _, right = self._camera(pose)
    c, h = jnp.asarray(self._ob_centres), jnp.asarray(self._ob_half)
    across = jnp.abs(right[0]) * h[:, 0] + jnp.abs(right[1]) * h[:, 1]  # [K]
    zero = jnp.zeros_like(across)
    up = jnp.stack([zero, zero, h[:, 2]], -1)
    side = across[:, None] * right[None]
    offsets = jnp.stack([jnp.zeros_like(up), -side, side, up, -up], 1) * _OBJECT_SPREAD  # [K, 5, 3]
    points = c[:, None] + offsets
    uv, zc = self.project(pose, points)
    in_image = (zc > _NEAR) & jnp.all(jnp.abs(uv) <= 1.0, axis=-1)
    d = points - cam
    dist = jnp.linalg.norm(d, axis=-1)
    dirs = d / jnp.maximum(dist, 1e-9)[..., None]
    hit = self.ray_distance(cam, dirs.reshape(-1, 3)).reshape(dist.shape)
    # Where the ray enters the object's box (a slab test; 0 from inside it).
    lo, hi = (c - h)[:, None], (c + h)[:, None]
    par = jnp.abs(dirs) < 1e-9
    safe = jnp.where(par, 1.0, dirs)
    t1, t2 = (lo - cam) / safe, (hi - cam) / safe
    inside = (cam >= lo) & (cam <= hi)
    t_lo = jnp.where(par, jnp.where(inside, -jnp.inf, jnp.inf), jnp.minimum(t1, t2))
    enter = jnp.maximum(jnp.max(t_lo, axis=-1), 0.0)
    return uv, zc, in_image & (hit >= enter - _OCCLUSION_EPS), across

  def objects(self, pose: jnp.ndarray) -> jnp.ndarray:
    """Object-landmark features (K * (C + 6),), object after object in the table's order.

    For each object: seen (1 when any of its 5 sight-line points is in the image and unoccluded), its class
    one-hot (C), the bearing of its seen points' mean image x u as (sin(pi u / 2), cos(pi u / 2)), its
    apparent size (the box's half width across the view and half height over depth, in units of the image's
    half width, clipped to [0, 1]), and the fraction of its sight-line points seen (occlusion). All zeros for
    an object not seen.
    """
    uv, zc, seen_pts, across = self.object_sight(pose)
    frac = jnp.mean(seen_pts.astype(jnp.float32), axis=-1)  # [K]
    seen = frac > 0
    n = jnp.maximum(jnp.sum(seen_pts, axis=-1), 1)
    u = jnp.clip(jnp.sum(jnp.where(seen_pts, uv[..., 0], 0.0), axis=-1) / n, -1.0, 1.0)
    depth = jnp.maximum(zc[:, 0], _NEAR)
    width = jnp.clip(across / (depth * self._tan), 0.0, 1.0)
    height = jnp.clip(jnp.asarray(self._ob_half)[:, 2] / (depth * self._tan), 0.0, 1.0)
    feats = jnp.concatenate([seen[:, None].astype(jnp.float32), jnp.asarray(self._ob_onehot),
                             jnp.stack([jnp.sin(jnp.pi * u / 2), jnp.cos(jnp.pi * u / 2), width, height, frac], -1)],
                            axis=-1)
    return (feats * seen[:, None]).reshape(-1)

  def detector(self, pose: jnp.ndarray, key: jax.Array | None = None) -> jnp.ndarray:
    """Ideal goal detector (2,): (sin(pi u / 2), cos(pi u / 2)) of the goal centre's image x.

    The goal counts as detected when its centre is in front, inside the
    horizontal field of view and not occluded by an obstacle. With `key`, a
    detection is dropped with probability `detector_miss_rate` and u gets
    Gaussian noise of std `detector_noise`. Zeros when not detected.
    """
    goal = jnp.asarray(self._goal)
    seen = self.visible(pose, goal[None], vertical=False)[0]
    u = self.project(pose, goal)[0][0]
    if key is not None and (self.cfg.detector_miss_rate > 0 or self.cfg.detector_noise > 0):
      k1, k2 = jax.random.split(key)
      seen &= jax.random.uniform(k1) >= self.cfg.detector_miss_rate
      u = u + self.cfg.detector_noise * jax.random.normal(k2)
    return encode_detection(u, seen)

  def read(self, name: str, pose: jnp.ndarray, velocity: jnp.ndarray, key: jax.Array) -> jnp.ndarray:
    """Sensor `name` at `pose`; `velocity` is the normalized (v, w)."""
    if name == "velocity":
      return velocity
    if name == "detector":
      return self.detector(pose, key)
    if name == "lidar":
      return self.lidar(pose, jax.random.fold_in(key, 3))
    return getattr(self, name)(pose)
