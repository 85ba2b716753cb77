"""Sensors against analytic geometry: LiDAR ranges, pinhole projection of tags, visibility, detector."""

import json
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from eden_jax.envs import SensorConfig, make_env

TAN30 = math.tan(math.radians(30))
CAM_H = 0.6


def ray_box(o, d, lo, hi):
  """Slab-method distance from o along unit d to an axis-aligned box [lo, hi]; inf if missed."""
  with np.errstate(divide="ignore", invalid="ignore"):
    t1, t2 = (lo - o) / d, (hi - o) / d
  inside = (o >= lo) & (o <= hi)  # for axes the ray runs parallel to
  t1 = np.where(d == 0, np.where(inside, -np.inf, np.inf), t1)
  t2 = np.where(d == 0, np.where(inside, np.inf, np.inf), t2)
  tmin, tmax = np.max(np.minimum(t1, t2)), np.min(np.maximum(t1, t2))
  if tmax < max(tmin, 0.0):
    return np.inf
  return tmin if tmin >= 0 else tmax


def analytic_lidar(scene, pose, beams=36, rng=5.0):
  boxes = [(p - s, p + s) for _, p, _, s in scene.obstacle_boxes]  # all axis-aligned here
  g = np.array([*scene.goal_xy, scene.goal_z])
  boxes.append((g - 0.25, g + 0.25))
  o = np.array([pose[0], pose[1], scene.lidar_height])
  out = []
  for k in range(beams):
    a = pose[2] + 2 * math.pi * k / beams
    d = np.array([math.cos(a), math.sin(a), 0.0])
    out.append(min(min(ray_box(o, d, lo, hi) for lo, hi in boxes), rng) / rng)
  return np.array(out)


@pytest.mark.parametrize("scene,pose", [
    ("open_room", (2.0, 3.0, 0.0)),
    ("open_room", (6.0, 2.5, 0.0)),
    ("open_room", (9.1, 9.3, 2.2)),
    ("complex_room", (2.0, 2.0, 0.3)),
    ("complex_room", (7.0, 7.0, -2.0)),
    ("complex_room", (4.5, 2.5, 0.0)),
])
def test_lidar_equals_analytic_distance(scene, pose, scenes):
  env = make_env(scene, auto_reset=False)
  got = np.asarray(jax.jit(env.sensors.lidar)(jnp.array(pose)))
  np.testing.assert_allclose(got, analytic_lidar(scenes[scene], pose), atol=2e-5)


def test_lidar_hand_values():
  env = make_env("open_room", auto_reset=False)
  got = np.asarray(env.sensors.lidar(jnp.array([2.0, 3.0, 0.0])))
  assert got[0] == 1.0  # 8 m to the east wall: clipped at 5 m
  assert got[18] == pytest.approx(2.0 / 5)  # west wall
  assert got[27] == pytest.approx(3.0 / 5)  # south wall
  near_goal = np.asarray(env.sensors.lidar(jnp.array([6.0, 2.5, 0.0])))
  assert near_goal[0] == pytest.approx((7.25 - 6.0) / 5)  # the goal box's west face


def pinhole(cam, theta, p):
  """Normalized image coords of world point p for a camera at cam looking along theta."""
  fwd = np.array([math.cos(theta), math.sin(theta), 0.0])
  right = np.array([math.sin(theta), -math.cos(theta), 0.0])
  d = np.asarray(p) - cam
  z = d @ fwd
  return np.array([(d @ right) / (z * TAN30), d[2] / (z * TAN30)])


def test_tag_straight_ahead_is_detected_with_id_and_corners(scenes):
  scene = scenes["open_room"]
  env = make_env("open_room", modality="landmarks", auto_reset=False)
  x = 10 / 12  # the first tag on the south wall
  tag = int(np.argmin(np.linalg.norm(scene.landmark_centres - [x, 0.01, 1.0], axis=1)))
  pose = (x, 3.0, -math.pi / 2)  # facing south, straight at it
  feat = np.asarray(env.sensors.landmarks(jnp.array(pose)))
  assert feat.shape == (22 + 16,)
  assert np.argmax(feat[:22]) == tag and feat[:22].sum() == 1.0
  cam = np.array([x, 3.0, CAM_H])
  # Hand-placed corners: the tag is 0.5 m square, 1 m high, its face 1 cm off the wall;
  # looking south, the viewer's left is +x.
  corners = [(x + 0.25, 0.01, 1.25), (x - 0.25, 0.01, 1.25), (x - 0.25, 0.01, 0.75), (x + 0.25, 0.01, 0.75)]
  c = np.concatenate([pinhole(cam, pose[2], p) for p in corners])
  # e.g. the top-left corner: u = -0.25 / (2.99 tan 30), v = 0.65 / (2.99 tan 30)
  assert c[0] == pytest.approx(-0.25 / (2.99 * TAN30)) and c[1] == pytest.approx(0.65 / (2.99 * TAN30))
  np.testing.assert_allclose(feat[22:30], np.sin(np.pi * c / 2), atol=1e-5)
  np.testing.assert_allclose(feat[30:38], np.cos(np.pi * c / 2), atol=1e-5)
  # The landmarks observation is these 38 features + velocity.
  s = env.reset(jax.random.PRNGKey(0))
  assert s.obs.shape == (40,)


def test_tag_behind_the_camera_is_not_seen(scenes):
  scene = scenes["open_room"]
  env = make_env("open_room", modality="landmarks", auto_reset=False)
  x = 10 / 12
  tag = int(np.argmin(np.linalg.norm(scene.landmark_centres - [x, 0.01, 1.0], axis=1)))
  pose = jnp.array([x, 3.0, math.pi / 2])  # facing north, the tag behind
  vis = np.asarray(env.sensors.visible(pose, scene.landmark_centres, scene.landmark_normals))
  assert not vis[tag]
  feat = np.asarray(env.sensors.landmarks(pose))
  assert feat[:22].sum() == 1.0 and np.argmax(feat[:22]) != tag  # a north-wall tag instead
  assert scene.landmark_normals[np.argmax(feat[:22])][1] == -1.0


def test_tag_behind_a_wall_is_not_seen(scenes):
  scene = scenes["complex_room"]
  env = make_env("complex_room", modality="landmarks", auto_reset=False)
  # In the lower-left room looking north at the north wall's tag at x = 1.25; the
  # wall segment on y = 5 (x < 1.9) is in the way.
  tag = int(np.argmin(np.linalg.norm(scene.landmark_centres - [1.25, 9.99, 1.0], axis=1)))
  pose = jnp.array([1.25, 3.0, math.pi / 2])
  uv = pinhole(np.array([1.25, 3.0, CAM_H]), math.pi / 2, scene.landmark_centres[tag])
  assert np.all(np.abs(uv) < 1)  # in the field of view and facing the camera, so only the wall hides it
  vis = np.asarray(env.sensors.visible(pose, scene.landmark_centres, scene.landmark_normals))
  assert not vis[tag]
  # Without the wall (open room, same tag position) it is seen.
  env_open = make_env("open_room", modality="landmarks", auto_reset=False)
  vis_open = np.asarray(env_open.sensors.visible(pose, jnp.asarray(scene.landmark_centres[tag:tag + 1]),
                                                 jnp.asarray(scene.landmark_normals[tag:tag + 1])))
  assert vis_open[0]


FREE_TAG_XML = """<mujoco model="free_tag">
  <asset><material name="m" rgba="0.7 0.7 0.7 1"/></asset>
  <worldbody>
    <geom name="floor" type="plane" size="5 5 0.1" pos="5 5 0" contype="0" conaffinity="0"/>
    <geom name="wall_s" type="box" group="1" material="m" contype="0" conaffinity="1" pos="5 -0.1 0.75" size="5.2 0.1 0.75"/>
    <geom name="wall_n" type="box" group="1" material="m" contype="0" conaffinity="1" pos="5 10.1 0.75" size="5.2 0.1 0.75"/>
    <geom name="wall_w" type="box" group="1" material="m" contype="0" conaffinity="1" pos="-0.1 5 0.75" size="0.1 5.2 0.75"/>
    <geom name="wall_e" type="box" group="1" material="m" contype="0" conaffinity="1" pos="10.1 5 0.75" size="0.1 5.2 0.75"/>
    <geom name="tag_0" type="box" group="2" contype="0" conaffinity="0" pos="5 5 1" size="0.25 0.005 0.25"/>
    <geom name="goal" type="box" group="3" material="m" contype="0" conaffinity="0" pos="8 2 0.25" size="0.25 0.25 0.25"/>
    <body name="agent" mocap="true" pos="1 1 0.25">
      <geom name="agent" type="sphere" size="0.25" contype="1" conaffinity="0"/>
      <camera name="eye" pos="0 0 0.35" xyaxes="0 -1 0 0 0 1" fovy="60"/>
      <site name="lidar" pos="0 0 0.05"/>
    </body>
  </worldbody>
</mujoco>
"""


def test_a_user_scene_and_a_tag_facing_away(tmp_path):
  # A free-standing tag (no wall behind it) facing south, in a scene written by the "user".
  (tmp_path / "free_tag.xml").write_text(FREE_TAG_XML)
  table = {
      "name": "free_tag", "mjcf": "free_tag.xml", "arena": {"xmin": 0, "ymin": 0, "xmax": 10, "ymax": 10},
      "goal": {"geom": "goal", "centre": [8, 2]}, "doors": [],
      "landmarks": [{"id": 0, "geom": "tag_0", "centre": [5, 4.995, 1], "normal": [0, -1, 0],
                     "corners": [[4.75, 4.995, 1.25], [5.25, 4.995, 1.25], [5.25, 4.995, 0.75],
                                 [4.75, 4.995, 0.75]]}],
  }
  (tmp_path / "free_tag.json").write_text(json.dumps(table))
  env = make_env(str(tmp_path / "free_tag.json"), modality="landmarks", auto_reset=False)
  assert env.observation_size == 1 + 16 + 2
  front = np.asarray(env.sensors.landmarks(jnp.array([5.0, 3.0, math.pi / 2])))
  assert front[0] == 1.0
  back = np.asarray(env.sensors.landmarks(jnp.array([5.0, 7.0, -math.pi / 2])))
  np.testing.assert_array_equal(back, 0.0)


def test_detector():
  env = make_env("open_room", modality="detector", auto_reset=False)
  ahead = np.asarray(env.sensors.detector(jnp.array([4.0, 2.5, 0.0])))
  np.testing.assert_allclose(ahead, [0.0, 1.0], atol=1e-6)
  # Goal 1 m to the right of the line of sight at 3.5 m: u = 1 / (3.5 tan 30).
  right = np.asarray(env.sensors.detector(jnp.array([4.0, 3.5, 0.0])))
  u = 1.0 / (3.5 * TAN30)
  np.testing.assert_allclose(right, [math.sin(math.pi * u / 2), math.cos(math.pi * u / 2)], atol=1e-5)
  behind = np.asarray(env.sensors.detector(jnp.array([4.0, 2.5, math.pi])))
  np.testing.assert_array_equal(behind, 0.0)
  # In the complex room the goal is hidden from the upper-right room by the wall on y = 5.
  cenv = make_env("complex_room", modality="detector", auto_reset=False)
  np.testing.assert_array_equal(np.asarray(cenv.sensors.detector(jnp.array([7.5, 7.5, -math.pi / 2]))), 0.0)
  # ... and seen through door D3 from the lower-left room.
  seen = np.asarray(cenv.sensors.detector(jnp.array([3.0, 2.5, 0.0])))
  np.testing.assert_allclose(seen, [0.0, 1.0], atol=1e-6)


def test_detector_miss_rate():
  env = make_env("open_room", modality="detector", auto_reset=False,
                 sensors=__import__("eden_jax").envs.SensorConfig(detector_miss_rate=0.3))
  keys = jax.random.split(jax.random.PRNGKey(0), 4000)
  out = np.asarray(jax.vmap(lambda k: env.sensors.detector(jnp.array([4.0, 2.5, 0.0]), k))(keys))
  assert np.mean(out[:, 1] == 0.0) == pytest.approx(0.3, abs=0.03)


def test_position_and_velocity_observation():
  env = make_env("open_room", modality="position", auto_reset=False, sensors=SensorConfig(position_encoding="heading"))
  pos = np.asarray(env.sensors.position(jnp.array([2.5, 7.5, 0.4])))
  np.testing.assert_allclose(pos, [-0.5, 0.5, math.sin(0.4), math.cos(0.4)], atol=1e-6)
  s = env.reset(jax.random.PRNGKey(0))
  info = dict(s.info, pose=jnp.array([2.5, 7.5, 0.4]), velocity=jnp.array([0.2, -0.4]))
  s = jax.jit(env.step)(s.replace(info=info), jnp.zeros(2))
  p = np.asarray(s.info["pose"])
  np.testing.assert_allclose(np.asarray(s.obs), [p[0] / 5 - 1, p[1] / 5 - 1, math.sin(p[2]), math.cos(p[2]), 0.2, -0.4],
                             atol=1e-6)


@pytest.mark.parametrize("name", ["complex_room", "office_complex"])
def test_slab_caster_equals_mjx_ray(name):
  """The sensors' box caster against `mjx.ray` on the same reduced model: random rays from inside the arena,
  level and tilted, for both geom-group masks (obstacles; obstacles and goal)."""
  from mujoco import mjx

  from eden_jax.envs.sensors import Sensors, SensorConfig, _ray_model
  from eden_jax import gridcode
  from eden_jax.scenes import load_scene

  scene = load_scene(name)
  sensors = Sensors(scene, gridcode.GridCodeConfig(), SensorConfig())
  assert sensors._boxes is not None  # every shipped scene is made of boxes
  rm, rd, _ = _ray_model(scene)
  rng = np.random.default_rng(0)
  xmin, ymin, xmax, ymax = scene.arena
  n_hit = 0
  for lidar, group in ((False, sensors._group_obstacle), (True, sensors._group_lidar)):
    mjx_cast = jax.jit(jax.vmap(lambda o, v, group=group: mjx.ray(rm, rd, o, v, geomgroup=group)[0], (None, 0)))
    for _ in range(8):
      origin = np.array([rng.uniform(xmin, xmax), rng.uniform(ymin, ymax), rng.uniform(0.1, 1.0)], np.float32)
      dirs = rng.normal(size=(64, 3)).astype(np.float32)
      dirs[:32, 2] = 0.0  # level rays, as LiDAR's
      dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
      got = np.asarray(sensors.ray_distance(jnp.asarray(origin), jnp.asarray(dirs), lidar=lidar))
      ref = np.asarray(mjx_cast(jnp.asarray(origin), jnp.asarray(dirs)))
      ref = np.where(ref < 0, np.inf, ref)
      np.testing.assert_array_equal(np.isinf(got), np.isinf(ref))
      np.testing.assert_allclose(got[np.isfinite(ref)], ref[np.isfinite(ref)], rtol=1e-5, atol=1e-5)
      n_hit += int(np.isfinite(ref).sum())
  assert n_hit > 500  # the comparison is not vacuous
