"""Scenes: an MJCF floorplan plus a JSON table of landmarks, doors and goal.

A scene named ``S`` is the pair ``S.json`` + the MJCF file it names, found in
this package's folder (or anywhere, by passing the path of the ``.json``). The
loader parses both and checks the table against the compiled MJCF, so a typo
in either fails at load with a message naming the element, never later as a
silently wrong sensor. Conventions are in ``scenes/README.md``.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

SCENE_DIR = Path(__file__).parent

# Geom groups (MJCF `group` attribute) with a meaning for the env.
GROUP_OBSTACLE = 1  # walls and objects: collide with the agent, stop rays
GROUP_TAG = 2  # landmark tags: seen by the camera, no collision
GROUP_GOAL = 3  # the goal box: seen by LiDAR and the detector, no collision

_RAY_TYPES = tuple(int(t) for t in (mujoco.mjtGeom.mjGEOM_BOX, mujoco.mjtGeom.mjGEOM_SPHERE,
                                     mujoco.mjtGeom.mjGEOM_CAPSULE))
_TOL = 1e-4  # metres: agreement needed between table and MJCF


class SceneError(ValueError):
  """A scene name, file, or table is wrong; the message says which and how."""


@dataclasses.dataclass(frozen=True, eq=False)
class Scene:
  """A loaded, validated scene. Lengths in metres, angles in radians.

  Attributes:
    name: scene name (the JSON file's stem).
    json_path, mjcf_path: where it was read from.
    model: the compiled `mujoco.MjModel`.
    arena: (xmin, ymin, xmax, ymax) of the walkable area.
    goal_xy: (2,) goal box centre; goal_z its centre height.
    success_radius: success when the agent centre is this close to goal_xy.
    v_max: linear speed scale (m per env step); w_max: angular (rad per step).
    grid_max_spacing: largest grid-cell spacing (m) for this scene.
    door_names: names of the doors; door_centres: (D, 2), possibly D = 0.
    landmark_centres: (L, 3) centre of each tag's visible face.
    landmark_corners: (L, 4, 3) corners TL, TR, BR, BL as seen from the front.
    landmark_normals: (L, 3) outward unit normals (pointing into the room); L may be 0 where objects are
      the landmarks.
    object_classes: the class vocabulary of the scene's object landmarks (the one-hot order).
    object_class: (K,) index into object_classes of each object; object_geoms: its geom ids.
    object_centres, object_half_sizes: (K, 3) each object's axis-aligned bounding box (K may be 0).
    max_steps: the scene's episode length (400 in MiniWorld, 1,000 in the office scenes).
    agent_radius, camera_height, lidar_height: agent geometry (from the MJCF).
    fovy: camera vertical field of view (rad); the image is square.
    obstacle_geoms: ids of the geoms in GROUP_OBSTACLE.
    goal_geom, agent_geom, agent_body: ids in `model`.
  """

  name: str
  json_path: Path
  mjcf_path: Path
  tier: str
  model: Any
  arena: tuple[float, float, float, float]
  goal_xy: np.ndarray
  goal_z: float
  success_radius: float
  v_max: float
  w_max: float
  grid_max_spacing: float
  door_names: tuple[str, ...]
  door_centres: np.ndarray
  landmark_centres: np.ndarray
  landmark_corners: np.ndarray
  landmark_normals: np.ndarray
  object_classes: tuple[str, ...]
  object_class: np.ndarray
  object_geoms: tuple[tuple[int, ...], ...]
  object_centres: np.ndarray
  object_half_sizes: np.ndarray
  max_steps: int
  agent_radius: float
  camera_height: float
  lidar_height: float
  fovy: float
  obstacle_geoms: np.ndarray
  goal_geom: int
  agent_geom: int
  agent_body: int

  @property
  def num_landmarks(self) -> int:
    """Number of tags (the MiniWorld landmarks)."""
    return int(self.landmark_centres.shape[0])

  @property
  def num_objects(self) -> int:
    """Number of object landmarks (the office scenes')."""
    return int(self.object_centres.shape[0])

  @functools.cached_property
  def obstacle_boxes(self) -> list[tuple[int, np.ndarray, np.ndarray, np.ndarray]]:
    """(geom type, centre (3,), rotation (3, 3), size (3,)) of each obstacle."""
    data = mujoco.MjData(self.model)
    mujoco.mj_kinematics(self.model, data)
    return [
        (int(self.model.geom_type[g]), data.geom_xpos[g].copy(), data.geom_xmat[g].reshape(3, 3).copy(),
         self.model.geom_size[g].copy())
        for g in self.obstacle_geoms
    ]


def list_scenes() -> list[str]:
  """Names of the scenes shipped in the package."""
  return sorted(p.stem for p in SCENE_DIR.glob("*.json"))


def _resolve(name_or_path: str | Path) -> Path:
  p = Path(name_or_path)
  if p.suffix == ".json":
    if not p.is_file():
      raise SceneError(f"scene table {p} does not exist")
    return p
  candidate = SCENE_DIR / f"{name_or_path}.json"
  if not candidate.is_file():
    raise SceneError(
        f"unknown scene {str(name_or_path)!r}; shipped scenes: {', '.join(list_scenes())} "
        "(or pass the path of a scene .json)"
    )
  return candidate


def _need(table: dict, key: str, where: Path) -> Any:
  if key not in table:
    raise SceneError(f"{where}: missing key {key!r}")
  return table[key]


def _named(model, kind: mujoco.mjtObj, name: str, path: Path) -> int:
  i = mujoco.mj_name2id(model, kind, name)
  if i < 0:
    raise SceneError(f"{path}: MJCF has no {kind.name[6:].lower()} named {name!r} (required by eden_jax)")
  return i


def _box_faces(pos: np.ndarray, mat: np.ndarray, size: np.ndarray, normal: np.ndarray):
  """Front-face centre and TL, TR, BR, BL corners of a box's face along `normal`."""
  axes = mat.T  # rows: box axes in world frame
  dots = axes @ normal
  k = int(np.argmax(np.abs(dots)))
  if abs(abs(dots[k]) - 1.0) > 1e-6:
    return None
  n = axes[k] * np.sign(dots[k])
  front = pos + n * size[k]
  up = np.array([0.0, 0.0, 1.0])
  right = np.cross(-n, up)
  others = [j for j in range(3) if j != k]
  # Half extents along the viewer's right and up directions.
  half_r = sum(size[j] * abs(axes[j] @ right) for j in others)
  half_u = sum(size[j] * abs(axes[j] @ up) for j in others)
  corners = np.stack([
      front - right * half_r + up * half_u,
      front + right * half_r + up * half_u,
      front + right * half_r - up * half_u,
      front - right * half_r - up * half_u,
  ])
  return front, corners, size[k]


def _objects(table: dict, model, data, json_path: Path, mjcf_path: Path):
  """(classes, class index (K,), geom ids per object, centres (K, 3), half sizes (K, 3)) of the object landmarks:
  each an obstacle made of boxes whose union's bounding box is the table's."""
  entries = table.get("objects", [])
  classes = tuple(str(c) for c in table.get("object_classes", []))
  if entries and not classes:
    raise SceneError(f"{json_path}: objects need an object_classes list (the order of the class one-hot)")
  if len(set(classes)) != len(classes):
    raise SceneError(f"{json_path}: object_classes has duplicates: {list(classes)}")
  cls, geoms, centres, halves = [], [], [], []
  for k, ob in enumerate(entries):
    if ob.get("id") != k:
      raise SceneError(f"{json_path}: object #{k} has id {ob.get('id')!r}; ids must be 0, 1, 2, ... in order")
    if ob.get("class") not in classes:
      raise SceneError(f"{json_path}: object {k} has class {ob.get('class')!r}, not one of {list(classes)}")
    try:
      c = np.asarray(ob["centre"], dtype=np.float64)
      h = np.asarray(ob["half_size"], dtype=np.float64)
      names = list(ob["geoms"])
    except (KeyError, ValueError, TypeError) as e:
      raise SceneError(f"{json_path}: object {k} needs geoms (names), centre (3) and half_size (3)") from e
    if c.shape != (3,) or h.shape != (3,) or not names or np.any(h <= 0):
      raise SceneError(f"{json_path}: object {k}: centre (3), positive half_size (3) and >= 1 geom expected")
    ids = []
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for name in names:
      g = _named(model, mujoco.mjtObj.mjOBJ_GEOM, str(name), mjcf_path)
      if model.geom_type[g] != mujoco.mjtGeom.mjGEOM_BOX or model.geom_group[g] != GROUP_OBSTACLE:
        raise SceneError(f"{mjcf_path}: object {k}'s geom {name!r} must be a box in group {GROUP_OBSTACLE}")
      ext = np.abs(data.geom_xmat[g].reshape(3, 3)) @ model.geom_size[g]  # half extents of its world AABB
      lo, hi = np.minimum(lo, data.geom_xpos[g] - ext), np.maximum(hi, data.geom_xpos[g] + ext)
      ids.append(int(g))
    if np.max(np.abs((lo + hi) / 2 - c)) > _TOL or np.max(np.abs((hi - lo) / 2 - h)) > _TOL:
      raise SceneError(
          f"{json_path}: object {k} ({ob['class']}): table box centre {c.tolist()}, half_size {h.tolist()} but its "
          f"geoms span centre {np.round((lo + hi) / 2, 6).tolist()}, half_size {np.round((hi - lo) / 2, 6).tolist()}")
    cls.append(classes.index(ob["class"]))
    geoms.append(tuple(ids))
    centres.append(c)
    halves.append(h)
  return (classes, np.asarray(cls, np.int32), tuple(geoms), np.asarray(centres, np.float64).reshape(-1, 3),
          np.asarray(halves, np.float64).reshape(-1, 3))


_LOADED: dict[tuple, Scene] = {}  # load_scene's cache: (json path, json bytes, MJCF bytes) -> Scene


def load_scene(name_or_path: str | Path) -> Scene:
  """Loads and validates a scene by name (shipped) or by the path of its .json.

  A process parses each scene once: later calls with the same files (the same path, the same bytes of the
  table and of its MJCF) return the same `Scene`, which callers treat as read-only; a file changed on disk is
  parsed again.

  Raises:
    SceneError: unknown name, missing or malformed file, or a table that
      disagrees with its MJCF; the message names the file and element.
  """
  json_path = _resolve(name_or_path)
  key = _cache_key(json_path)
  if key is not None and key in _LOADED:
    return _LOADED[key]
  scene = _parse_scene(json_path)
  if key is not None:
    _LOADED[key] = scene
  return scene


def _cache_key(json_path: Path) -> tuple | None:
  """The files' identity for the cache, or None where they do not read (parsing then names the problem)."""
  try:
    raw = json_path.read_bytes()
    mjcf = json_path.parent / str(json.loads(raw)["mjcf"])
    return (str(json_path.resolve()), hashlib.sha256(raw).hexdigest(), hashlib.sha256(mjcf.read_bytes()).hexdigest())
  except (OSError, ValueError, KeyError, TypeError):
    return None


def _parse_scene(json_path: Path) -> Scene:
  try:
    table = json.loads(json_path.read_text())
  except json.JSONDecodeError as e:
    raise SceneError(f"{json_path}: malformed JSON: {e}") from e
  if not isinstance(table, dict):
    raise SceneError(f"{json_path}: top level must be an object")

  mjcf_path = json_path.parent / str(_need(table, "mjcf", json_path))
  if not mjcf_path.is_file():
    raise SceneError(f"{json_path}: MJCF file {mjcf_path} does not exist")
  try:
    model = mujoco.MjModel.from_xml_path(str(mjcf_path))
  except ValueError as e:
    raise SceneError(f"malformed MJCF {mjcf_path}: {e}") from e
  if model.nmat == 0:
    raise SceneError(f"{mjcf_path}: declare at least one <material> (mjx.ray needs one)")
  data = mujoco.MjData(model)
  mujoco.mj_forward(model, data)

  agent_body = _named(model, mujoco.mjtObj.mjOBJ_BODY, "agent", mjcf_path)
  if model.body_mocapid[agent_body] < 0:
    raise SceneError(f"{mjcf_path}: body 'agent' must be mocap='true' (the env places it kinematically)")
  agent_geom = _named(model, mujoco.mjtObj.mjOBJ_GEOM, "agent", mjcf_path)
  if model.geom_type[agent_geom] != mujoco.mjtGeom.mjGEOM_SPHERE:
    raise SceneError(f"{mjcf_path}: geom 'agent' must be a sphere")
  radius = float(model.geom_size[agent_geom, 0])
  cam = _named(model, mujoco.mjtObj.mjOBJ_CAMERA, "eye", mjcf_path)
  lidar = _named(model, mujoco.mjtObj.mjOBJ_SITE, "lidar", mjcf_path)
  agent_z = float(data.xpos[agent_body, 2])
  camera_height = float(data.cam_xpos[cam, 2])
  lidar_height = float(data.site_xpos[lidar, 2])
  cam_forward = -data.cam_xmat[cam].reshape(3, 3)[:, 2]
  if not np.allclose(cam_forward, data.xmat[agent_body].reshape(3, 3)[:, 0], atol=1e-6):
    raise SceneError(f"{mjcf_path}: camera 'eye' must look along the agent's +x axis (xyaxes='0 -1 0 0 0 1')")
  if abs(agent_z - radius) > _TOL:
    raise SceneError(f"{mjcf_path}: agent body must stand on the floor (z = radius = {radius}), got z = {agent_z}")

  obstacle = np.nonzero(model.geom_group == GROUP_OBSTACLE)[0]
  if obstacle.size == 0:
    raise SceneError(f"{mjcf_path}: no obstacle geoms (group={GROUP_OBSTACLE})")
  for g in obstacle:
    if int(model.geom_type[g]) not in _RAY_TYPES:
      raise SceneError(
          f"{mjcf_path}: obstacle geom {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g)!r} has a type "
          "mjx.ray cannot intersect; build obstacles from boxes, spheres and capsules"
      )
    if model.body_weldid[model.geom_bodyid[g]] != 0:
      raise SceneError(f"{mjcf_path}: obstacle geoms must be static (children of the world body)")

  goal = _need(table, "goal", json_path)
  goal_geom = _named(model, mujoco.mjtObj.mjOBJ_GEOM, str(goal.get("geom", "goal")), mjcf_path)
  goal_xy = np.asarray(_need(goal, "centre", json_path), dtype=np.float64)
  if goal_xy.shape != (2,) or np.max(np.abs(data.geom_xpos[goal_geom, :2] - goal_xy)) > _TOL:
    raise SceneError(
        f"{json_path}: goal centre {goal_xy.tolist()} disagrees with MJCF geom at "
        f"{data.geom_xpos[goal_geom, :2].tolist()}"
    )

  arena = _need(table, "arena", json_path)
  try:
    bounds = tuple(float(arena[k]) for k in ("xmin", "ymin", "xmax", "ymax"))
  except (KeyError, TypeError) as e:
    raise SceneError(f"{json_path}: arena needs xmin, ymin, xmax, ymax") from e
  if not (bounds[0] < bounds[2] and bounds[1] < bounds[3]):
    raise SceneError(f"{json_path}: empty arena {bounds}")

  landmarks = _need(table, "landmarks", json_path)
  centres, corners, normals = [], [], []
  for k, lm in enumerate(landmarks):
    if lm.get("id") != k:
      raise SceneError(f"{json_path}: landmark #{k} has id {lm.get('id')!r}; ids must be 0, 1, 2, ... in order")
    gname = lm.get("geom", "")
    g = _named(model, mujoco.mjtObj.mjOBJ_GEOM, gname, mjcf_path)
    if model.geom_type[g] != mujoco.mjtGeom.mjGEOM_BOX or model.geom_group[g] != GROUP_TAG:
      raise SceneError(f"{mjcf_path}: landmark geom {gname!r} must be a box in group {GROUP_TAG}")
    try:
      c = np.asarray(lm["centre"], dtype=np.float64)
      cs = np.asarray(lm["corners"], dtype=np.float64)
      n = np.asarray(lm["normal"], dtype=np.float64)
    except (KeyError, ValueError) as e:
      raise SceneError(f"{json_path}: landmark {k} needs centre (3), corners (4 x 3), normal (3)") from e
    if c.shape != (3,) or cs.shape != (4, 3) or n.shape != (3,) or abs(np.linalg.norm(n) - 1) > 1e-6:
      raise SceneError(f"{json_path}: landmark {k}: centre (3), corners (4 x 3) and a unit normal (3) expected")
    faces = _box_faces(data.geom_xpos[g], data.geom_xmat[g].reshape(3, 3), model.geom_size[g], n)
    if faces is None:
      raise SceneError(f"{json_path}: landmark {k} ({gname}): normal {n.tolist()} is not a face normal of its box")
    front, mj_corners, half_t = faces
    if half_t > np.min(model.geom_size[g]) + 1e-12:
      raise SceneError(f"{json_path}: landmark {k} ({gname}): normal must be along the box's thin axis")
    if np.max(np.abs(front - c)) > _TOL:
      raise SceneError(
          f"{json_path}: landmark {k} ({gname}): table centre {c.tolist()} but MJCF front face centre "
          f"{np.round(front, 6).tolist()}"
      )
    if np.max(np.abs(mj_corners - cs)) > _TOL:
      raise SceneError(
          f"{json_path}: landmark {k} ({gname}): table corners {cs.tolist()} but MJCF gives "
          f"{np.round(mj_corners, 6).tolist()} (order TL, TR, BR, BL seen from the front)"
      )
    centres.append(c)
    corners.append(cs)
    normals.append(n)
  objects = _objects(table, model, data, json_path, mjcf_path)
  if not landmarks and not objects[0]:
    raise SceneError(f"{json_path}: at least one landmark (a tag, or an object) is needed")

  doors = _need(table, "doors", json_path)
  door_names = tuple(str(d.get("name", f"door{i}")) for i, d in enumerate(doors))
  door_centres = np.asarray([d["centre"] for d in doors], dtype=np.float64).reshape(-1, 2)

  max_steps = table.get("max_steps", 400)
  if not isinstance(max_steps, int) or max_steps < 1:
    raise SceneError(f"{json_path}: max_steps must be a positive integer, got {max_steps!r}")
  motion = table.get("motion", {})
  grid = table.get("grid", {})
  scene = Scene(
      name=json_path.stem,
      json_path=json_path,
      mjcf_path=mjcf_path,
      tier=str(table.get("tier", "miniworld")),
      model=model,
      arena=bounds,  # type: ignore[arg-type]
      goal_xy=goal_xy,
      goal_z=float(data.geom_xpos[goal_geom, 2]),
      success_radius=float(goal.get("success_radius", 0.6)),
      v_max=float(motion.get("v_max", 0.5)),
      w_max=float(motion.get("w_max", np.pi / 4)),
      grid_max_spacing=float(grid.get("max_spacing", 5.0)),
      door_names=door_names,
      door_centres=door_centres,
      landmark_centres=np.asarray(centres, np.float64).reshape(-1, 3),
      landmark_corners=np.asarray(corners, np.float64).reshape(-1, 4, 3),
      landmark_normals=np.asarray(normals, np.float64).reshape(-1, 3),
      object_classes=objects[0],
      object_class=objects[1],
      object_geoms=objects[2],
      object_centres=objects[3],
      object_half_sizes=objects[4],
      max_steps=max_steps,
      agent_radius=radius,
      camera_height=camera_height,
      lidar_height=lidar_height,
      fovy=float(np.deg2rad(model.cam_fovy[cam])),
      obstacle_geoms=obstacle,
      goal_geom=goal_geom,
      agent_geom=agent_geom,
      agent_body=agent_body,
  )
  # Doors must be open: their centres clear of every obstacle.
  from eden_jax.scenes import geometry  # local import: geometry needs Scene

  for name, centre in zip(door_names, door_centres):
    d = geometry.obstacle_distance(scene, np.array([centre]))[0]
    if d < radius:
      raise SceneError(f"{json_path}: door {name} at {centre.tolist()} is blocked (obstacle {d:.3f} m away)")
  return scene
