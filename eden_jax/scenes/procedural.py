"""Floorplans generated inside the jitted program: `generate(key, options)` draws an arena, partitions it into
rooms by walls with one door each, and places a start and a goal in free space; `path_lengths(layout)` gives the
shortest collision-free path length from every cell of an occupancy grid to the goal, for SPL.

Everything is a pure function of the key with static shapes (padded to the options' maxima, masked), so that
`jax.vmap(generate, (0, None))` draws one layout per env at every reset, and a seed gives the same layout on any
backend up to float rounding.

The partition is a guillotine one (a binary space partition): `rooms` starts as the arena; each split takes a room
(drawn with weight proportional to its area among those wide enough to halve) and divides it across its longer
side by a wall with one door of a width drawn from the options' range. The rooms form a tree whose edges are the
doors, so every room reaches every other; a split is placed so that its wall's ends stay clear of the doors of the
walls they meet (each door keeps its whole width), and where no such place exists among the candidates drawn, the
layout has fewer rooms than drawn (`Layout.num_rooms` says how many). Walls are axis-aligned boxes of the options'
thickness centred on the split lines; the arena's outer walls lie outside [0, width] x [0, height].

Why not MuJoCo geometry: MJX compiles one model per program, so per-env walls are arrays here, and the kinematic
tier's sensors and collision read them as boxes (the slab test in the plane); the physics tier places them into the
geom arrays of one MJX model per env step (`eden_jax.envs.physics.place_walls`).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import ClassVar, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from eden_jax.config_checks import ConfigError, positive

# The 16-connected moves of the shortest-path grid, as `eden_jax.scenes.shortest_path` (the 8 others reverse them).
MOVES = ((1, 0), (0, 1), (1, 1), (1, -1), (1, 2), (2, 1), (2, -1), (1, -2))
SPLIT_CANDIDATES = 16
SCENE_NAME = "procedural"  # the scene name that draws a layout per episode (`eden_jax.envs.procedural_env`)


@dataclasses.dataclass(frozen=True)
class LayoutOptions:
  """The distribution of procedural floorplans (lengths in metres)."""

  arena_min: float = 8.0
  """Smallest side of the rectangular arena."""
  arena_max: float = 14.0
  """Largest side of the arena."""
  rooms_min: int = 2
  """Fewest rooms drawn."""
  rooms_max: int = 6
  """Most rooms (the padding of the arrays)."""
  door_min: float = 1.0
  """Narrowest door."""
  door_max: float = 1.6
  """Widest door."""
  min_room_side: float = 3.5
  """No room is narrower than this (between wall centre lines)."""
  wall_thickness: float = 0.1
  """Thickness of the interior walls (the outer walls: twice it)."""
  agent_radius: float = 0.25
  """The agent's radius: the free space keeps its centre this far from every wall."""
  goal_clearance: float = 0.5
  """The start and the goal keep this far from every wall (at least the agent's radius)."""
  resolution: float = 0.1
  """Cell size of the occupancy grid of `path_lengths`."""
  tags_per_face: int = 2
  """Tag slots on each face of each wall (0: no tags): the most tags a face can carry."""
  tag_density: float = 0.5
  """Probability that a tag slot holds a tag (where it fits: clear of the face's ends and of other walls)."""
  scene: str = ""
  """A fixed floorplan instead of drawn ones (a scene of upright axis-aligned boxes with its arena at the origin,
  e.g. complex_room): its walls, doors and tags in every episode, the start and the goal drawn per episode, the
  goal from its stream's cells of a checkerboard (`goal_cell`): goals held out, not layouts."""
  goal_cell: float = 1.0
  """With a fixed scene: the side (m) of the checkerboard cells that split the goals between the streams (training:
  cells whose column + row is even, held-out: odd)."""

  FLAG_PREFIX: ClassVar[str] = "layout_"

  @property
  def max_walls(self) -> int:
    """4 outer walls and two segments (either side of the door) per split; a fixed scene's boxes."""
    if self.scene:
      return len(_scene_boxes(self.scene))
    return 4 + 2 * (self.rooms_max - 1)

  @property
  def max_tags(self) -> int:
    """Tag slots of a layout: two faces of every wall, `tags_per_face` each (the one-hot size of a tag's id); a
    fixed scene's tags."""
    if self.scene:
      from eden_jax.scenes import load_scene

      return load_scene(self.scene).num_landmarks
    return 2 * self.max_walls * self.tags_per_face

  @property
  def grid_shape(self) -> tuple[int, int]:
    """Cells of the occupancy grid over the largest arena."""
    n = int(math.ceil(self.arena_max / self.resolution - 1e-9))
    return n, n

  def validate(self) -> None:
    """ConfigError naming the option, before anything is compiled."""
    positive(self, "arena_min", "arena_max", "rooms_min", "rooms_max", "door_min", "door_max", "min_room_side",
             "wall_thickness", "agent_radius", "goal_clearance", "resolution")
    if self.tags_per_face < 0:
      raise ConfigError(f"layout-tags-per-face must be >= 0, got {self.tags_per_face}")
    if not 0.0 <= self.tag_density <= 1.0:
      raise ConfigError(f"layout-tag-density must lie in [0, 1], got {self.tag_density}")
    if self.arena_min > self.arena_max:
      raise ConfigError(f"layout-arena-min {self.arena_min} is larger than layout-arena-max {self.arena_max}")
    if self.rooms_min > self.rooms_max:
      raise ConfigError(f"layout-rooms-min {self.rooms_min} is larger than layout-rooms-max {self.rooms_max}")
    if self.door_min > self.door_max:
      raise ConfigError(f"layout-door-min {self.door_min} is larger than layout-door-max {self.door_max}")
    if self.door_min < 2 * self.agent_radius:
      raise ConfigError(f"layout-door-min {self.door_min} m does not let the agent (radius {self.agent_radius} m) "
                        f"through")
    clear = self.wall_thickness + self.agent_radius  # the wall kept at either end of a door (`_split`)
    if self.door_max + 2 * clear > self.min_room_side:
      raise ConfigError(f"doors up to layout-door-max {self.door_max} m do not fit in a wall of "
                        f"layout-min-room-side {self.min_room_side} m with {clear:.2f} m of wall either side")
    if self.goal_clearance < self.agent_radius:
      raise ConfigError(f"layout-goal-clearance {self.goal_clearance} must be at least the agent's radius "
                        f"{self.agent_radius}")
    if self.rooms_min * self.min_room_side > self.arena_min:
      raise ConfigError(f"no layout of layout-rooms-min {self.rooms_min} rooms of layout-min-room-side "
                        f"{self.min_room_side} m fits for sure in an arena of layout-arena-min {self.arena_min} m")
    if 2 * self.goal_clearance >= self.min_room_side:
      raise ConfigError(f"layout-goal-clearance {self.goal_clearance} leaves no free space in a room of "
                        f"layout-min-room-side {self.min_room_side} m")
    if self.scene:
      self._validate_scene()
    elif self.goal_cell != LayoutOptions.goal_cell:
      raise ConfigError("layout-goal-cell applies with layout-scene only")

  def _validate_scene(self) -> None:
    from eden_jax.scenes import SceneError, load_scene

    try:
      scene = load_scene(self.scene)
    except SceneError as e:
      raise ConfigError(f"layout-scene: {e}") from None
    if _scene_boxes(self.scene) is None:
      raise ConfigError(f"layout-scene {self.scene!r} has obstacles that are not upright axis-aligned boxes")
    x0, y0, x1, y1 = scene.arena
    if (x0, y0) != (0.0, 0.0) or max(x1, y1) > self.arena_max:
      raise ConfigError(f"layout-scene {self.scene!r}'s arena {scene.arena} must start at the origin and fit in "
                        f"layout-arena-max {self.arena_max} m")
    if len(scene.door_centres) > self.rooms_max - 1:
      raise ConfigError(f"layout-scene {self.scene!r} has {len(scene.door_centres)} doors: layout-rooms-max must be "
                        f"at least {len(scene.door_centres) + 1}")
    if not self.goal_cell > 0:
      raise ConfigError(f"layout-goal-cell must be positive, got {self.goal_cell}")
    _ = scene_points(self)  # raises where a stream has no goal


class Layout(NamedTuple):
  """One floorplan (arrays; a batch of them under vmap).

  arena: (4,) xmin, ymin, xmax, ymax of the free space (0, 0, width, height).
  walls: (max_walls, 4) axis-aligned boxes as centre x, y and half sizes x, y; wall_mask (max_walls,) which exist.
  rooms: (rooms_max, 4) each room's x0, y0, x1, y1 between wall centre lines; room_mask (rooms_max,).
  doors: (rooms_max - 1, 4) each door's gap as x0, y0, x1, y1 (its width along the wall, the wall's thickness
    across); door_mask (rooms_max - 1,). door_width: (rooms_max - 1,).
  num_rooms: () rooms made; start: (3,) pose x, y, theta; goal: (2,).
  tag_corners: (max_tags, 4, 3) each tag's corners TL, TR, BR, BL as seen facing it (the fixed scenes' order);
    tag_normals (max_tags, 3): the way each faces; tag_mask (max_tags,): which exist. A tag's id is its slot.
  """

  arena: jax.Array
  walls: jax.Array
  wall_mask: jax.Array
  rooms: jax.Array
  room_mask: jax.Array
  doors: jax.Array
  door_mask: jax.Array
  door_width: jax.Array
  num_rooms: jax.Array
  start: jax.Array
  goal: jax.Array
  tag_corners: jax.Array
  tag_normals: jax.Array
  tag_mask: jax.Array

  def without_tags(self) -> "Layout":
    """This layout with one empty tag slot instead of its tags: what an env state carries where no sensor reads
    the tags, since every env step moves the state's layout and the tags are most of it (`layout_for_id` gives
    them back). One slot, not none: orbax cannot checkpoint arrays of zero size."""
    lead = self.tag_mask.shape[:-1]
    return self._replace(tag_corners=jnp.zeros(lead + (1, 4, 3), self.tag_corners.dtype),
                         tag_normals=jnp.zeros(lead + (1, 3), self.tag_normals.dtype),
                         tag_mask=jnp.zeros(lead + (1,), bool))


# The tags: squares of TAG_SIZE m, their centre TAG_HEIGHT m up, TAG_OFFSET m in front of their wall's face (the
# fixed scenes' tags: 0.5 m, 0.75-1.25 m high, 0.01 m off the wall).
TAG_SIZE, TAG_HEIGHT, TAG_OFFSET = 0.5, 1.0, 0.01
# What the camera sees (`eden_jax.envs.procedural_env`): walls WALL_HEIGHT m high under a ceiling, and the goal as a
# cube of GOAL_SIZE m on the floor (the MiniWorld scenes' 1.5 m walls and 0.5 m goal box).
WALL_HEIGHT, GOAL_SIZE = 1.5, 0.5


def tag_palette(n: int) -> np.ndarray:
  """(n, 3) distinct flat colours in [0, 1] of tags 0..n-1 (hues a golden ratio apart; the fixed scenes' tags)."""
  h = (np.arange(n) * 0.61803398875) % 1.0
  return np.stack([0.5 + 0.5 * np.cos(2 * np.pi * (h + s)) for s in (0.0, 1 / 3, 2 / 3)], -1)


def place_tags(key: jax.Array, walls: jax.Array, wall_mask: jax.Array, arena: jax.Array, opts: "LayoutOptions"):
  """(tag_corners, tag_normals, tag_mask) of `Layout`: on each face of each wall (the face inside the arena, for
  the outer walls) `tags_per_face` slots, each at a uniform place along the face and kept with probability
  `tag_density` where the whole tag fits on the face and stands clear of every other wall."""
  n = opts.tags_per_face
  W = walls.shape[0]
  if n == 0:
    return jnp.zeros((0, 4, 3)), jnp.zeros((0, 3)), jnp.zeros((0,), bool)
  k_pos, k_keep = jax.random.split(key)
  c, h = walls[:, :2], walls[:, 2:]
  along_x = h[:, 0] >= h[:, 1]  # a wall longer in x carries its faces at y = c_y +- h_y
  axis = jnp.where(along_x, 0, 1)  # the face's direction of extent
  across = 1 - axis
  half_len = jnp.where(along_x, h[:, 0], h[:, 1])  # [W]
  half_thick = jnp.where(along_x, h[:, 1], h[:, 0])
  sign = jnp.array([1.0, -1.0])  # the two faces: +normal, -normal
  normal = jnp.zeros((W, 2, 2)).at[jnp.arange(W)[:, None], jnp.arange(2)[None], across[:, None]].set(sign[None])
  face_c = c[:, None] + normal * half_thick[:, None, None]  # [W, 2, 2] centre of each face
  direction = jnp.zeros((W, 2)).at[jnp.arange(W), axis].set(1.0)  # along the face
  margin = TAG_SIZE / 2 + 0.05
  reach = jnp.maximum(half_len - margin, 0.0)[:, None, None]
  u = jax.random.uniform(k_pos, (W, 2, n), minval=-1.0, maxval=1.0) * reach
  centre = face_c[:, :, None] + normal[:, :, None] * TAG_OFFSET + u[..., None] * direction[:, None, None]  # [W,2,n,2]
  fits = (half_len[:, None, None] >= margin) & wall_mask[:, None, None]
  inside = jnp.all((centre >= arena[:2]) & (centre <= arena[2:]), axis=-1)
  # Clear of other walls: the tag's footprint (its width along the face, from 5 mm to 55 mm in front of the face)
  # overlaps no wall box (a wall meeting the face there would cut through the tag).
  foot_c = centre + 0.02 * normal[:, :, None]  # [W, 2, n, 2]
  foot_h = TAG_SIZE / 2 * direction + 0.025 * (1.0 - direction)  # [W, 2] half sizes
  overlap = jnp.all(jnp.abs(foot_c[..., None, :] - c) < foot_h[:, None, None, None] + h, axis=-1)  # [W, 2, n, W]
  clear = ~jnp.any(overlap & wall_mask, axis=-1)
  keep = jax.random.uniform(k_keep, (W, 2, n)) < opts.tag_density
  mask = fits & inside & clear & keep
  # Corners as seen facing the tag: a viewer looking along f = -normal has its right at (f_y, -f_x) = (-n_y, n_x)
  # (the camera's convention, `Sensors._camera`).
  n3 = jnp.concatenate([normal, jnp.zeros((W, 2, 1))], -1)[:, :, None].repeat(n, 2)  # [W, 2, n, 3]
  right = jnp.stack([-n3[..., 1], n3[..., 0], jnp.zeros_like(n3[..., 0])], -1)
  ctr = jnp.concatenate([centre, jnp.full(centre.shape[:-1] + (1,), TAG_HEIGHT)], -1)
  up = jnp.array([0.0, 0.0, 1.0])
  s = TAG_SIZE / 2
  corners = jnp.stack([ctr - s * right + s * up, ctr + s * right + s * up, ctr + s * right - s * up,
                       ctr - s * right - s * up], -2)  # TL, TR, BR, BL
  T = opts.max_tags
  return corners.reshape(T, 4, 3), n3.reshape(T, 3), mask.reshape(T)


@functools.lru_cache(maxsize=8)
def _scene_boxes(name: str) -> np.ndarray | None:
  """(B, 4) the scene's obstacle boxes as centre x, y and half sizes x, y; None when one is not an upright
  axis-aligned box (walls are taken as full height)."""
  import mujoco

  from eden_jax.scenes import load_scene

  boxes = []
  for gtype, pos, mat, size in load_scene(name).obstacle_boxes:
    if gtype != mujoco.mjtGeom.mjGEOM_BOX or not np.allclose(np.abs(mat), np.eye(3), atol=1e-6):
      return None
    boxes.append([pos[0], pos[1], size[0], size[1]])
  return np.asarray(boxes, np.float32).reshape(-1, 4)


@functools.lru_cache(maxsize=8)
def scene_points(opts: "LayoutOptions") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
  """A fixed scene's candidate (starts, training goals, held-out goals), each (K, 2): the centres of the
  occupancy-grid cells at least `goal_clearance` from every wall (inside the arena), the goals split by the parity
  of their `goal_cell` checkerboard cell."""
  from eden_jax.scenes import load_scene

  boxes = _scene_boxes(opts.scene)
  scene = load_scene(opts.scene)
  xy = cell_centres(opts).reshape(-1, 2).astype(np.float64)
  d = np.maximum(np.abs(xy[:, None] - boxes[None, :, :2]) - boxes[None, :, 2:], 0.0)
  clear = np.linalg.norm(d, axis=-1).min(axis=1) >= opts.goal_clearance + opts.resolution
  inside = (xy[:, 0] < scene.arena[2]) & (xy[:, 1] < scene.arena[3])
  pts = xy[clear & inside]
  parity = (np.floor(pts[:, 0] / opts.goal_cell) + np.floor(pts[:, 1] / opts.goal_cell)).astype(int) % 2
  train, held = pts[parity == 0], pts[parity == 1]
  if len(train) == 0 or len(held) == 0:
    raise ConfigError(f"layout-goal-cell {opts.goal_cell} m leaves a goal stream of layout-scene {opts.scene!r} "
                      f"empty")
  return pts.astype(np.float32), train.astype(np.float32), held.astype(np.float32)


def _scene_layout(key: jax.Array, layout_id: jax.Array, opts: "LayoutOptions") -> "Layout":
  """The fixed scene's floorplan with a start drawn from `key` and the goal from `layout_id`'s stream."""
  from eden_jax.scenes import load_scene

  scene = load_scene(opts.scene)
  boxes = _scene_boxes(opts.scene)
  starts, train, held = scene_points(opts)
  k_goal, k_start, k_theta = jax.random.split(key, 3)
  i_train = jax.random.randint(k_goal, (), 0, len(train))
  i_held = jax.random.randint(k_goal, (), 0, len(held))
  goal = jnp.where((layout_id & 1) == 1, jnp.asarray(held)[i_held], jnp.asarray(train)[i_train])
  # The start: the first of 4 draws outside the goal's disc of 1.2 m (a start in it would end the episode at once).
  cand = jnp.asarray(starts)[jax.random.randint(k_start, (4,), 0, len(starts))]
  far = jnp.linalg.norm(cand - goal, axis=-1) > 1.2
  start = cand[jnp.argmax(far)]
  theta = jax.random.uniform(k_theta, (), minval=-jnp.pi, maxval=jnp.pi)
  R = opts.rooms_max
  doors = np.zeros((R - 1, 4), np.float32)
  doors[:len(scene.door_centres)] = np.tile(scene.door_centres, 2)  # zero-size gaps at the door centres
  door_mask = np.arange(R - 1) < len(scene.door_centres)
  x0, y0, x1, y1 = scene.arena
  return Layout(arena=jnp.array([x0, y0, x1, y1], jnp.float32), walls=jnp.asarray(boxes),
                wall_mask=jnp.ones(len(boxes), bool), rooms=jnp.zeros((R, 4)), room_mask=jnp.zeros(R, bool),
                doors=jnp.asarray(doors), door_mask=jnp.asarray(door_mask), door_width=jnp.zeros(R - 1),
                num_rooms=jnp.zeros((), jnp.int32), start=jnp.concatenate([start, theta[None]]), goal=goal,
                tag_corners=jnp.asarray(scene.landmark_corners, jnp.float32),
                tag_normals=jnp.asarray(scene.landmark_normals, jnp.float32),
                tag_mask=jnp.ones(scene.num_landmarks, bool))


def layout_for_id(layout_id: jax.Array, opts: "LayoutOptions") -> "Layout":
  """The layout a layout id names: drawn by `generate` from `layout_key(layout_id)`, or with a fixed scene
  (`LayoutOptions.scene`) that scene with the start and a goal of the id's stream."""
  if opts.scene:
    return _scene_layout(layout_key(layout_id), layout_id, opts)
  return generate(layout_key(layout_id), opts)


def _box(x0, y0, x1, y1):
  """An axis-aligned box from its corners, as (centre x, centre y, half x, half y)."""
  return jnp.stack([(x0 + x1) / 2, (y0 + y1) / 2, jnp.abs(x1 - x0) / 2, jnp.abs(y1 - y0) / 2])


def _split(carry, key, opts: LayoutOptions, active):
  """One guillotine split of a room by a wall with a door (nothing where `active` is False or no place fits)."""
  rooms, room_mask, walls, wall_mask, doors, door_mask, door_width, n = carry
  k_room, k_pos, k_width, k_door = jax.random.split(key, 4)
  t, s_min = opts.wall_thickness, opts.min_room_side
  w, h = rooms[:, 2] - rooms[:, 0], rooms[:, 3] - rooms[:, 1]
  splittable = room_mask & (jnp.maximum(w, h) >= 2 * s_min)
  area = jnp.where(splittable, w * h, 0.0)
  idx = jax.random.categorical(k_room, jnp.where(splittable, jnp.log(jnp.maximum(area, 1e-9)), -jnp.inf))
  room = rooms[idx]
  vertical = (room[2] - room[0]) >= (room[3] - room[1])  # a wall at x = s across the room's y-range, or y = s
  lo, hi = jnp.where(vertical, room[0], room[1]), jnp.where(vertical, room[2], room[3])
  a0, a1 = jnp.where(vertical, room[1], room[0]), jnp.where(vertical, room[3], room[2])  # the wall's extent
  cands = jax.random.uniform(k_pos, (SPLIT_CANDIDATES,), minval=lo + s_min, maxval=hi - s_min)
  # A candidate is clear when no door on the two walls the new one meets (at a0 and a1) lies within reach of it.
  margin = t + opts.agent_radius
  d_along = jnp.where(vertical, doors[:, [0, 2]], doors[:, [1, 3]])  # the doors' spans along the split axis
  d_across = jnp.where(vertical, (doors[:, 1] + doors[:, 3]) / 2, (doors[:, 0] + doors[:, 2]) / 2)
  d_parallel = jnp.where(vertical, doors[:, 3] - doors[:, 1] < doors[:, 2] - doors[:, 0],
                         doors[:, 2] - doors[:, 0] < doors[:, 3] - doors[:, 1])  # in a wall across the new one
  on_end = door_mask & d_parallel & ((jnp.abs(d_across - a0) < 1e-4) | (jnp.abs(d_across - a1) < 1e-4))
  blocked = on_end[None] & (cands[:, None] > d_along[None, :, 0] - margin) & \
      (cands[:, None] < d_along[None, :, 1] + margin)
  clear = ~jnp.any(blocked, axis=1)
  s = cands[jnp.argmax(clear)]
  do = active & jnp.any(splittable) & jnp.any(clear)
  # The door: a width in range, centred so that a wall of `margin` (at least) stays at either end.
  width = jax.random.uniform(k_width, (), minval=opts.door_min, maxval=opts.door_max)
  centre = jax.random.uniform(k_door, (), minval=a0 + margin + width / 2, maxval=a1 - margin - width / 2)
  g0, g1 = centre - width / 2, centre + width / 2
  half_t = t / 2
  if_v = lambda v_val, h_val: jnp.where(vertical, v_val, h_val)
  seg_a = if_v(_box(s - half_t, a0, s + half_t, g0), _box(a0, s - half_t, g0, s + half_t))
  seg_b = if_v(_box(s - half_t, g1, s + half_t, a1), _box(g1, s - half_t, a1, s + half_t))
  door = if_v(jnp.stack([s - half_t, g0, s + half_t, g1]), jnp.stack([g0, s - half_t, g1, s + half_t]))
  first = if_v(jnp.stack([room[0], room[1], s, room[3]]), jnp.stack([room[0], room[1], room[2], s]))
  second = if_v(jnp.stack([s, room[1], room[2], room[3]]), jnp.stack([room[0], s, room[2], room[3]]))
  wi, di = 4 + 2 * (n - 1), n - 1  # slots of this split (n rooms so far)
  upd = lambda arr, i, val: jnp.where(do, arr.at[i].set(val), arr)
  rooms = upd(upd(rooms, idx, first), n, second)
  room_mask = upd(room_mask, n, True)
  walls = upd(upd(walls, wi, seg_a), wi + 1, seg_b)
  wall_mask = upd(upd(wall_mask, wi, True), wi + 1, True)
  doors, door_mask, door_width = upd(doors, di, door), upd(door_mask, di, True), upd(door_width, di, width)
  return rooms, room_mask, walls, wall_mask, doors, door_mask, door_width, n + do.astype(n.dtype)


def _point_in_rooms(key, rooms, room_mask, clearance):
  """A uniform point of the rooms' free interior (each room shrunk by `clearance`), rooms weighted by that area."""
  k_room, k_xy = jax.random.split(key)
  inner = rooms + jnp.array([1.0, 1.0, -1.0, -1.0]) * clearance
  area = jnp.maximum(inner[:, 2] - inner[:, 0], 0) * jnp.maximum(inner[:, 3] - inner[:, 1], 0)
  i = jax.random.categorical(k_room, jnp.where(room_mask & (area > 0), jnp.log(jnp.maximum(area, 1e-9)), -jnp.inf))
  u = jax.random.uniform(k_xy, (2,))
  return inner[i, :2] + u * (inner[i, 2:] - inner[i, :2])


def generate(key: jax.Array, opts: LayoutOptions) -> Layout:
  """One layout drawn from `opts` (validate them first: `LayoutOptions.validate`). Jittable and vmappable over
  `key`; `opts` is static."""
  k_size, k_rooms, k_splits, k_start, k_theta, k_goal = jax.random.split(key, 6)
  width, height = jax.random.uniform(k_size, (2,), minval=opts.arena_min, maxval=opts.arena_max)
  R, W = opts.rooms_max, opts.max_walls
  target = jax.random.randint(k_rooms, (), opts.rooms_min, opts.rooms_max + 1)
  T = 2 * opts.wall_thickness  # the outer walls' thickness, outside the arena
  outer = jnp.stack([_box(-T, -T, width + T, 0.0), _box(-T, height, width + T, height + T),
                     _box(-T, 0.0, 0.0, height), _box(width, 0.0, width + T, height)])
  walls = jnp.zeros((W, 4)).at[:4].set(outer)
  wall_mask = jnp.zeros((W,), bool).at[:4].set(True)
  rooms = jnp.zeros((R, 4)).at[0].set(jnp.stack([0.0, 0.0, width, height]))
  room_mask = jnp.zeros((R,), bool).at[0].set(True)
  doors, door_mask, door_width = jnp.zeros((R - 1, 4)), jnp.zeros((R - 1,), bool), jnp.zeros((R - 1,))
  carry = (rooms, room_mask, walls, wall_mask, doors, door_mask, door_width, jnp.ones((), jnp.int32))
  for i, k in enumerate(jax.random.split(k_splits, R - 1)):  # rooms_max - 1 splits at most (a few: unrolled)
    carry = _split(carry, k, opts, active=i + 1 < target)
  rooms, room_mask, walls, wall_mask, doors, door_mask, door_width, n = carry
  clearance = opts.goal_clearance + opts.wall_thickness / 2
  start_xy = _point_in_rooms(k_start, rooms, room_mask, clearance)
  theta = jax.random.uniform(k_theta, (), minval=-jnp.pi, maxval=jnp.pi)
  goal = _point_in_rooms(k_goal, rooms, room_mask, clearance)
  arena = jnp.stack([0.0, 0.0, width, height])
  tag_corners, tag_normals, tag_mask = place_tags(jax.random.fold_in(key, 7), walls, wall_mask, arena, opts)
  return Layout(arena=arena, walls=walls, wall_mask=wall_mask, rooms=rooms, room_mask=room_mask, doors=doors,
                door_mask=door_mask, door_width=door_width, num_rooms=n, start=jnp.concatenate([start_xy, theta[None]]),
                goal=goal, tag_corners=tag_corners, tag_normals=tag_normals, tag_mask=tag_mask)


def wall_distance(layout: Layout, xy: jax.Array) -> jax.Array:
  """Distance from each point of `xy` (..., 2) to the nearest wall box of `layout` (0 inside one)."""
  c, half = layout.walls[:, :2], layout.walls[:, 2:]
  d = jnp.maximum(jnp.abs(xy[..., None, :] - c) - half, 0.0)  # [..., W, 2]
  dist = jnp.linalg.norm(d, axis=-1)
  return jnp.min(jnp.where(layout.wall_mask, dist, jnp.inf), axis=-1)


def cell_centres(opts: LayoutOptions) -> np.ndarray:
  """(nx, ny, 2) centres of the occupancy grid's cells over [0, arena_max]^2."""
  nx, ny = opts.grid_shape
  xs = (np.arange(nx) + 0.5) * opts.resolution
  ys = (np.arange(ny) + 0.5) * opts.resolution
  return np.stack(np.meshgrid(xs, ys, indexing="ij"), axis=-1).astype(np.float32)


def free_cells(layout: Layout, opts: LayoutOptions) -> jax.Array:
  """(nx, ny) bool: the cells where the agent's centre may stand (inside the arena, `agent_radius` from walls)."""
  xy = jnp.asarray(cell_centres(opts))
  inside = (xy[..., 0] < layout.arena[2]) & (xy[..., 1] < layout.arena[3])
  return inside & (wall_distance(layout, xy) >= opts.agent_radius)


def _shift(a, dx: int, dy: int, fill):
  """b[i, j] = a[i + dx, j + dy] (fill outside)."""
  nx, ny = a.shape
  out = jnp.full((nx + 2 * abs(dx), ny + 2 * abs(dy)), fill, a.dtype)
  out = out.at[abs(dx):abs(dx) + nx, abs(dy):abs(dy) + ny].set(a)
  return out[abs(dx) + dx:abs(dx) + dx + nx, abs(dy) + dy:abs(dy) + dy + ny]


def path_lengths(layout: Layout, opts: LayoutOptions, goal_radius: float = 0.0) -> jax.Array:
  """(nx, ny) shortest collision-free path length (m) from each free cell to the goal's cell, or with
  `goal_radius` into the goal disc (every free cell whose centre lies within it), over the grid's 16-connected
  moves (a move only where every cell of its bounding box is free, as `shortest_path` does for the fixed scenes);
  inf where the goal is not reached or the cell is not free. A Bellman-Ford relaxation of all cells at once, run
  until nothing changes."""
  free = free_cells(layout, opts)
  res = opts.resolution
  gi = jnp.clip((layout.goal / res).astype(jnp.int32), 0, jnp.array(opts.grid_shape) - 1)
  in_disc = jnp.linalg.norm(jnp.asarray(cell_centres(opts)) - layout.goal, axis=-1) <= goal_radius
  dist = jnp.where(in_disc, 0.0, jnp.inf).at[gi[0], gi[1]].set(0.0)
  dist = jnp.where(free, dist, jnp.inf)
  moves = []
  for dx, dy in MOVES:
    for sx, sy in ((dx, dy), (-dx, -dy)):
      # The move from a cell to cell + (sx, sy) needs the cells of their bounding box free.
      ok = free
      for bx in range(min(0, sx), max(0, sx) + 1):
        for by in range(min(0, sy), max(0, sy) + 1):
          ok = ok & _shift(free, bx, by, False)
      moves.append((sx, sy, ok, res * math.hypot(sx, sy)))

  def relax(state):
    d, _ = state
    new = d
    for sx, sy, ok, cost in moves:
      new = jnp.minimum(new, jnp.where(ok, _shift(d, sx, sy, jnp.inf) + cost, jnp.inf))
    return new, jnp.any(new < d)

  dist, _ = jax.lax.while_loop(lambda s: s[1], relax, (dist, jnp.ones((), bool)))
  return dist


def path_length_from(layout: Layout, opts: LayoutOptions, xy: jax.Array, lengths: jax.Array | None = None,
                     goal_radius: float = 0.0):
  """The shortest path length from `xy` (2,) to the goal (`goal_radius`: into its disc, 0 from inside it): that
  of its cell (`path_lengths`)."""
  lengths = path_lengths(layout, opts, goal_radius) if lengths is None else lengths
  i = jnp.clip((xy / opts.resolution).astype(jnp.int32), 0, jnp.array(opts.grid_shape) - 1)
  inside = jnp.linalg.norm(xy - layout.goal) <= goal_radius
  return jnp.where(inside, 0.0, lengths[i[0], i[1]])


# -- the layout streams: training and held-out --------------------------------------------------------------------
#
# A layout is a function of its id, a uint32 (`layout_key`). Training draws ids with the lowest bit 0, the held-out
# evaluation ids with the lowest bit 1 (`draw_layout_id`), so that no held-out layout is one trained on: the two
# streams are disjoint by construction, whatever the seeds, and a record can name the stream it was tested on.

LAYOUT_STREAMS = ("train", "held_out")
_LAYOUT_ROOT = 0x1A7017  # the root key of every layout id


def draw_layout_id(key: jax.Array, stream: str = "train") -> jax.Array:
  """A uniformly drawn layout id of `stream` (train: even ids, held_out: odd), uint32."""
  if stream not in LAYOUT_STREAMS:
    raise ConfigError(f"unknown layout stream {stream!r}; choose {' or '.join(LAYOUT_STREAMS)}")
  bits = jax.random.bits(key, (), jnp.uint32)
  return (bits & jnp.uint32(0xFFFFFFFE)) | jnp.uint32(LAYOUT_STREAMS.index(stream))


def layout_stream(layout_id) -> str:
  """Which stream an id belongs to (its lowest bit)."""
  return LAYOUT_STREAMS[int(layout_id) & 1]


def layout_key(layout_id: jax.Array) -> jax.Array:
  """The key `generate` draws layout `layout_id` from."""
  return jax.random.fold_in(jax.random.PRNGKey(_LAYOUT_ROOT), layout_id)
