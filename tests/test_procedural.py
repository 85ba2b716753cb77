"""Procedural floorplans (eden_jax.scenes.procedural), checked against references computed here in numpy and
scipy from the walls alone: connected free space, doors of their width, starts and goals clear of walls, the same
layout from the same key, shortest paths equal to scipy's Dijkstra on the same grid."""

import collections
import math

import jax
import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from eden_jax.config_checks import ConfigError
from eden_jax.scenes import procedural as pr

OPTS = pr.LayoutOptions(arena_min=6.0, arena_max=9.0, rooms_min=2, rooms_max=4, min_room_side=2.5,
                        door_min=1.0, door_max=1.4, resolution=0.15)
N = 24


@pytest.fixture(scope="module")
def layouts():
  keys = jax.random.split(jax.random.PRNGKey(0), N)
  batch = jax.jit(jax.vmap(pr.generate, (0, None)), static_argnums=1)(keys, OPTS)
  return keys, jax.tree.map(np.asarray, batch)


def _one(batch, i):
  return pr.Layout(*[np.asarray(x[i]) for x in batch])


def _wall_distance(walls, mask, xy):
  """Distance from points (M, 2) to the nearest box (centre, half size): by hand, per box."""
  best = np.full(len(xy), np.inf)
  for (cx, cy, hx, hy), m in zip(walls, mask):
    if m:
      dx = np.maximum(np.abs(xy[:, 0] - cx) - hx, 0)
      dy = np.maximum(np.abs(xy[:, 1] - cy) - hy, 0)
      best = np.minimum(best, np.hypot(dx, dy))
  return best


def _free_grid(lay):
  res, (nx, ny) = OPTS.resolution, OPTS.grid_shape
  xs, ys = (np.arange(nx) + 0.5) * res, (np.arange(ny) + 0.5) * res
  xy = np.stack(np.meshgrid(xs, ys, indexing="ij"), -1).reshape(-1, 2)
  inside = (xy[:, 0] < lay.arena[2]) & (xy[:, 1] < lay.arena[3])
  return (inside & (_wall_distance(lay.walls, lay.wall_mask, xy) >= OPTS.agent_radius)).reshape(nx, ny)


def test_bad_layout_options_are_named_before_anything_compiles():
  for kw, says in ((dict(arena_min=-1.0), "layout-arena-min must be positive"),
                   (dict(rooms_min=5, rooms_max=3), "layout-rooms-min 5 is larger than layout-rooms-max 3"),
                   (dict(door_max=3.0), "do not fit in a wall"),
                   (dict(door_min=0.3), "does not let the agent"),
                   (dict(rooms_min=4, arena_min=8.0), "no layout of layout-rooms-min 4 rooms")):
    with pytest.raises(ConfigError, match=says):
      pr.LayoutOptions(**kw).validate()
  OPTS.validate()
  pr.LayoutOptions().validate()


def test_every_free_cell_reaches_the_goal_and_the_rooms_tile_the_arena(layouts):
  _, batch = layouts
  rooms_made = []
  for i in range(N):
    lay = _one(batch, i)
    free = _free_grid(lay)
    goal = tuple((lay.goal / OPTS.resolution).astype(int))
    assert free[goal]
    seen = np.zeros_like(free)
    seen[goal] = True
    queue = collections.deque([goal])
    while queue:  # 4-connected breadth-first search over the free cells
      x, y = queue.popleft()
      for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1)):
        u, v = x + dx, y + dy
        if 0 <= u < free.shape[0] and 0 <= v < free.shape[1] and free[u, v] and not seen[u, v]:
          seen[u, v] = True
          queue.append((u, v))
    assert np.array_equal(seen, free), f"layout {i}: {int((free & ~seen).sum())} free cells cut off"
    w, h = lay.arena[2], lay.arena[3]
    assert OPTS.arena_min <= w <= OPTS.arena_max and OPTS.arena_min <= h <= OPTS.arena_max
    r = lay.rooms[lay.room_mask]
    assert math.isclose(float(np.sum((r[:, 2] - r[:, 0]) * (r[:, 3] - r[:, 1]))), float(w * h), rel_tol=1e-5)
    assert np.all(np.minimum(r[:, 2] - r[:, 0], r[:, 3] - r[:, 1]) >= OPTS.min_room_side - 1e-5)
    assert int(lay.num_rooms) == len(r) == int(lay.door_mask.sum()) + 1
    rooms_made.append(len(r))
  assert min(rooms_made) >= 1 and max(rooms_made) <= OPTS.rooms_max
  assert np.mean(np.array(rooms_made) >= OPTS.rooms_min) >= 0.9, rooms_made
  assert len(set(rooms_made)) >= 2  # the number of rooms varies


def test_doors_have_their_width_and_no_wall_crosses_them(layouts):
  _, batch = layouts
  for i in range(N):
    lay = _one(batch, i)
    for door, width, m in zip(lay.doors, lay.door_width, lay.door_mask):
      if not m:
        continue
      x0, y0, x1, y1 = door
      along, across = max(x1 - x0, y1 - y0), min(x1 - x0, y1 - y0)
      assert OPTS.door_min <= width <= OPTS.door_max
      assert math.isclose(along, width, abs_tol=1e-5) and math.isclose(across, OPTS.wall_thickness, abs_tol=1e-5)
      # No wall box overlaps the open gap (shrunk a hair: the flanking segments touch its ends).
      e = 1e-4
      for (cx, cy, hx, hy), wm in zip(lay.walls, lay.wall_mask):
        if wm:
          overlap = (cx - hx < x1 - e) and (cx + hx > x0 + e) and (cy - hy < y1 - e) and (cy + hy > y0 + e)
          assert not overlap, (i, door, (cx, cy, hx, hy))
      # The agent fits through the middle of the door: its centre there is clear of every wall.
      mid = np.array([[(x0 + x1) / 2, (y0 + y1) / 2]])
      assert _wall_distance(lay.walls, lay.wall_mask, mid)[0] >= min(width / 2, OPTS.agent_radius) - 1e-5


def test_starts_and_goals_are_clear_of_walls_and_the_same_key_gives_the_same_layout(layouts):
  keys, batch = layouts
  for i in range(N):
    lay = _one(batch, i)
    pts = np.stack([lay.start[:2], lay.goal])
    assert np.all(_wall_distance(lay.walls, lay.wall_mask, pts) >= OPTS.goal_clearance - 1e-5)
    assert np.all((pts > 0) & (pts < lay.arena[2:]))
    assert -np.pi <= lay.start[2] <= np.pi
  one = jax.jit(pr.generate, static_argnums=1)
  again = one(keys[3], OPTS)
  assert all(np.array_equal(np.asarray(a), np.asarray(b)) for a, b in zip(again, one(keys[3], OPTS)))
  assert all(np.allclose(np.asarray(a), b[3], atol=1e-6) for a, b in zip(again, batch))  # vmapped: the same
  other = one(keys[4], OPTS)
  assert not np.allclose(np.asarray(other.walls), np.asarray(again.walls))


def _dijkstra_reference(free, goal):
  """Path lengths to `goal` over 16-connected moves whose bounding box is free: scipy on a hand-built graph."""
  nx, ny = free.shape
  idx = np.arange(nx * ny).reshape(nx, ny)
  rows, cols, w = [], [], []
  for dx, dy in pr.MOVES:
    for x in range(nx):
      for y in range(ny):
        u, v = x + dx, y + dy
        if not (0 <= u < nx and 0 <= v < ny):
          continue
        bx, by = sorted((x, u)), sorted((y, v))
        if free[bx[0]:bx[1] + 1, by[0]:by[1] + 1].all():
          rows.append(idx[x, y])
          cols.append(idx[u, v])
          w.append(OPTS.resolution * math.hypot(dx, dy))
  g = coo_matrix((w, (rows, cols)), shape=(nx * ny, nx * ny)).tocsr()
  return dijkstra(g, directed=False, indices=idx[goal]).reshape(nx, ny)


def test_path_lengths_equal_scipys_dijkstra_on_the_same_grid(layouts):
  _, batch = layouts
  lengths = jax.jit(jax.vmap(pr.path_lengths, (0, None)), static_argnums=1)(
      jax.tree.map(lambda x: x[:3], pr.Layout(*batch)), OPTS)
  for i in range(3):
    lay = _one(batch, i)
    free = _free_grid(lay)
    goal = tuple((lay.goal / OPTS.resolution).astype(int))
    ref = np.where(free, _dijkstra_reference(free, goal), np.inf)
    got = np.asarray(lengths[i])
    np.testing.assert_allclose(got, ref, rtol=1e-5, atol=1e-5)
    start = np.asarray(lay.start[:2])
    d = float(pr.path_length_from(lay, OPTS, start, lengths[i]))
    assert np.isfinite(d) and d >= np.linalg.norm(start - lay.goal) - 2 * OPTS.resolution


def test_the_training_and_held_out_layout_streams_are_disjoint():
  keys = jax.random.split(jax.random.PRNGKey(7), 4096)
  draw = jax.jit(jax.vmap(pr.draw_layout_id, (0, None)), static_argnums=1)
  train, held = np.asarray(draw(keys, "train")), np.asarray(draw(keys, "held_out"))
  assert (train % 2 == 0).all() and (held % 2 == 1).all()  # the ids' parity
  assert not set(train.tolist()) & set(held.tolist())
  assert len(set(train.tolist())) > 4000  # ids are drawn from 2^31 a stream: repeats are rare
  assert {pr.layout_stream(i) for i in held[:50]} == {"held_out"}
  # The layouts themselves: a held-out layout is none of the training ones (arena sizes and walls compared), and
  # an id gives the same layout whenever it is drawn.
  gen = jax.jit(jax.vmap(lambda i: pr.generate(pr.layout_key(i), OPTS)))
  lt, lh = gen(train[:64]), gen(held[:64])
  sig = lambda lay: {tuple(np.round(np.asarray(w).ravel(), 4)) for w in lay.walls}
  assert not sig(lt) & sig(lh)
  again = gen(train[:64])
  np.testing.assert_array_equal(np.asarray(again.walls), np.asarray(lt.walls))
  with pytest.raises(ConfigError, match="layout stream"):
    pr.draw_layout_id(keys[0], "test")


def test_tags_hang_on_wall_faces_backed_by_wall_inside_the_arena_facing_free_space(layouts):
  _, batch = layouts
  seen = 0
  for i in range(N):
    lay = _one(batch, i)
    m = lay.tag_mask
    seen += int(m.sum())
    corners, normals = lay.tag_corners[m], lay.tag_normals[m]
    centres = corners.mean(1)
    # 0.01 m in front of a wall face, 0.5 m squares from 0.75 to 1.25 m high, inside the arena
    np.testing.assert_allclose(_wall_distance(lay.walls, lay.wall_mask, centres[:, :2]), pr.TAG_OFFSET, atol=1e-4)
    np.testing.assert_allclose(np.linalg.norm(corners[:, 0] - corners[:, 1], axis=-1), 0.5, atol=1e-5)
    assert np.allclose(corners[:, :2, 2], 1.25) and np.allclose(corners[:, 2:, 2], 0.75)
    assert (corners[..., :2] >= lay.arena[:2] - 1e-5).all() and (corners[..., :2] <= lay.arena[2:] + 1e-5).all()
    # backed by wall over its whole width (no tag over a door): 2 cm behind each top corner is inside a wall
    behind = corners[:, :2, :2] - 0.02 * normals[:, None, :2]
    assert (_wall_distance(lay.walls, lay.wall_mask, behind.reshape(-1, 2)) == 0).all()
    # facing free space: 0.2 m in front of the centre is 0.2 m (or more) from every wall
    front = centres[:, :2] + 0.2 * normals[:, :2]
    assert (_wall_distance(lay.walls, lay.wall_mask, front) > 0.2 - 1e-4).all()
  assert seen > 5 * N  # the default density puts several tags in every layout
  with pytest.raises(ConfigError, match="layout-tag-density"):
    pr.LayoutOptions(tag_density=1.5).validate()


def test_a_fixed_scene_holds_its_goals_out_by_checkerboard_cell_and_its_paths_match_the_scenes_dijkstra():
  from eden_jax.scenes import load_scene
  from eden_jax.scenes.shortest_path import shortest_path_length

  opts = pr.LayoutOptions(scene="complex_room", resolution=0.1)
  opts.validate()
  scene = load_scene("complex_room")
  starts, train, held = pr.scene_points(opts)
  cell = lambda p: (np.floor(p[:, 0]) + np.floor(p[:, 1])).astype(int) % 2  # 1 m checkerboard cells
  assert (cell(train) == 0).all() and (cell(held) == 1).all()
  assert not {tuple(p) for p in train.tolist()} & {tuple(p) for p in held.tolist()}
  boxes = np.array([[p[0], p[1], h[0], h[1]] for _, p, _, h in scene.obstacle_boxes])
  for pts in (starts, train, held):  # clear of every wall by the goal clearance
    assert (_wall_distance(boxes, np.ones(len(boxes), bool), pts) >= opts.goal_clearance).all()
  ids = np.arange(64, dtype=np.uint32) * 2 + np.array([0, 1] * 32, np.uint32)
  lays = jax.jit(jax.vmap(lambda i: pr.layout_for_id(i, opts)))(ids)
  goals = np.asarray(lays.goal)
  assert (cell(goals) == ids % 2).all()  # each id's goal from its own stream
  np.testing.assert_allclose(np.asarray(lays.walls[0]), boxes, atol=1e-6)
  # With the scene's own goal, the path lengths equal the scene's Dijkstra (0.05 m grid) within the grids' ~3 %.
  lay = jax.tree.map(lambda x: x[0], lays)._replace(goal=jax.numpy.asarray(scene.goal_xy, jax.numpy.float32))
  lengths = pr.path_lengths(lay, opts, goal_radius=scene.success_radius)
  pts = starts[:: max(1, len(starts) // 40)]
  ours = np.array([float(pr.path_length_from(lay, opts, jax.numpy.asarray(p), lengths, scene.success_radius))
                   for p in pts])
  ref = shortest_path_length(scene, pts)
  np.testing.assert_allclose(ours, ref, rtol=0.05, atol=0.15)
  with pytest.raises(ConfigError, match="layout-goal-cell applies"):
    pr.LayoutOptions(goal_cell=2.0).validate()
  with pytest.raises(ConfigError, match="layout-scene"):
    pr.LayoutOptions(scene="no_such_scene").validate()
