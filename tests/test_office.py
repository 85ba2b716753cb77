"""The office scenes (the high-fidelity tier's floorplans) and their object-landmark features, against analytic
geometry and against the ray-cast camera's per-pixel geom ids."""

import json
import math
import shutil

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from eden_jax.envs import make_env
from eden_jax.envs.sensors import OBJECT_FEATURES
from eden_jax.scenes import SceneError, geometry, load_scene
from eden_jax.scenes.scene import SCENE_DIR
from eden_jax.scenes.shortest_path import shortest_path_length

TAN30 = math.tan(math.radians(30))
CLASSES = ("chair", "plant", "human", "desk", "cabinet", "bin")


@pytest.fixture(scope="module")
def office_envs():
  return {n: make_env(n, modality="landmarks", auto_reset=False) for n in ("office_open", "office_complex")}


def test_office_scenes_load_with_object_landmarks(office_envs):
  for name, k in (("office_open", 12), ("office_complex", 14)):
    s = load_scene(name)
    assert s.object_classes == CLASSES and s.num_objects == k and s.num_landmarks == 0
    assert set(s.object_class.tolist()) == set(range(len(CLASSES)))  # every class is in each scene
    assert s.max_steps == 1000 and s.grid_max_spacing == 10.0 and s.arena == (0.0, 0.0, 14.0, 10.0)
    # Every object part is an obstacle: the agent cannot stand in an object's footprint centre.
    assert np.all(geometry.obstacle_distance(s, s.object_centres[:, :2]) < s.agent_radius)
    env = office_envs[name]
    assert env.observation_size == k * (len(CLASSES) + OBJECT_FEATURES) + 2  # objects + velocity
    assert env.config.max_steps == 1000


def test_office_complex_goal_office_is_reached_only_through_d1_and_d2():
  s = load_scene("office_complex")
  assert s.door_names == ("D1", "D2", "D3")
  assert np.all(geometry.obstacle_distance(s, s.door_centres) >= s.agent_radius)
  # From the open-plan area straight above the goal (5 m away in a line), the only way is round by D1 and D2.
  start = np.array([12.0, 8.0])
  via = (np.linalg.norm(start - [3.0, 6.0]) + np.linalg.norm(np.subtract([3.0, 6.0], [8.0, 1.5]))
         + np.linalg.norm(np.subtract([8.0, 1.5], s.goal_xy)) - s.success_radius)
  length = shortest_path_length(s, start[None])[0]
  assert 0.97 * via <= length <= 1.04 * via, (length, via)
  # In office_open the same start is nearly a straight line away.
  assert shortest_path_length(load_scene("office_open"), start[None])[0] < 5.0 * 1.04


def _object(feats, scene, k):
  return feats.reshape(scene.num_objects, -1)[k]


def test_object_straight_ahead_hand_values(office_envs):
  env = office_envs["office_open"]
  s = env.scene
  k = int(np.argmin(np.linalg.norm(s.object_centres[:, :2] - [13.5, 0.5], axis=1)))
  assert s.object_classes[s.object_class[k]] == "bin"
  pose = jnp.array([10.5, 0.5, 0.0])  # facing +x, the bin 3.0 m ahead on the axis
  f = np.asarray(env.sensors.objects(pose)).reshape(s.num_objects, -1)
  depth = 3.0
  half = s.object_half_sizes[k]
  expect = [1.0, *np.eye(6)[5], 0.0, 1.0, half[1] / (depth * TAN30), half[2] / (depth * TAN30), 1.0]
  np.testing.assert_allclose(f[k], expect, atol=1e-5)
  # Nothing else is in the field of view from there.
  assert np.all(np.delete(f, k, axis=0) == 0)


def test_object_to_the_side_has_its_bearing(office_envs):
  env = office_envs["office_open"]
  s = env.scene
  k = int(np.argmin(np.linalg.norm(s.object_centres[:, :2] - [13.5, 0.5], axis=1)))
  yaw = math.radians(15.0)  # turn left: the bin appears right of centre, u = tan(15) / tan(30)
  f = _object(np.asarray(env.sensors.objects(jnp.array([10.5, 0.5, yaw]))), s, k)
  c = s.object_centres[k] - [10.5, 0.5, 0]
  fwd, right = np.array([math.cos(yaw), math.sin(yaw)]), np.array([math.sin(yaw), -math.cos(yaw)])
  u = (c[:2] @ right) / (c[:2] @ fwd * TAN30)
  assert u == pytest.approx(math.tan(yaw) / TAN30, rel=1e-6)
  # The bearing is the mean image x of the 5 sight-line points; left and right ones are symmetric about the
  # centre in the camera's plane, so their mean u is within a percent of the centre's.
  assert f[0] == 1.0 and f[7] == pytest.approx(math.sin(math.pi * u / 2), abs=0.01)


def test_object_behind_a_wall_is_not_seen(office_envs):
  env = office_envs["office_complex"]
  s = env.scene
  k = int(np.argmin(np.linalg.norm(s.object_centres[:, :2] - [9.2, 4.5], axis=1)))
  assert s.object_classes[s.object_class[k]] == "cabinet"
  pose = jnp.array([6.0, 3.0, 0.0])  # in the lower-left office facing the x = 8 wall, the cabinet behind it
  cam = np.array([6.0, 3.0, s.camera_height])
  d = s.object_centres[k] - cam
  assert abs(d[1] / d[0]) < TAN30  # inside the field of view: only the wall hides it
  y_at_wall = cam[1] + d[1] * (8.0 - cam[0]) / d[0]
  assert 2.1 < y_at_wall < 5.95  # the sight line meets the wall segment between D2 and y = 6
  assert np.all(_object(np.asarray(env.sensors.objects(pose)), s, k) == 0)
  ids = np.asarray(env.sensors.camera.geom_ids(pose))
  assert not np.isin(ids, s.object_geoms[k]).any()


def test_object_features_agree_with_the_camera(office_envs):
  """Over random poses: an object the camera shows on >= 20 pixels is seen by its features, and an object the
  features see shows on the camera's image (the features' sight lines and the image come from independent
  casters: mjx.ray and the column caster)."""
  env = office_envs["office_complex"]
  s = env.scene
  cells = geometry.free_cells(s)
  rng = np.random.default_rng(0)
  picks = cells[rng.choice(len(cells), 48, replace=False)]
  poses = jnp.asarray(np.concatenate([picks, rng.uniform(-np.pi, np.pi, (48, 1))], 1), jnp.float32)
  feats = np.asarray(jax.jit(jax.vmap(env.sensors.objects))(poses)).reshape(48, s.num_objects, -1)
  ids = np.asarray(jax.jit(jax.vmap(env.sensors.camera.geom_ids))(poses))
  pixels = np.stack([np.isin(ids, s.object_geoms[k]).sum(axis=(1, 2)) for k in range(s.num_objects)], 1)
  seen = feats[..., 0] > 0
  assert seen.sum() >= 20  # the check has cases
  assert np.all(seen[pixels >= 20])
  assert np.all(pixels[seen] >= 1)


def _copy_office(tmp_path):
  for f in ("office_open.json", "office_open.xml"):
    shutil.copy(SCENE_DIR / f, tmp_path / f)
  path = tmp_path / "office_open.json"
  return path, json.loads(path.read_text())


def test_object_table_that_disagrees_with_the_mjcf(tmp_path):
  path, table = _copy_office(tmp_path)
  table["objects"][3]["centre"][0] += 0.2
  path.write_text(json.dumps(table))
  with pytest.raises(SceneError, match=r"object 3 \(desk\): table box centre"):
    load_scene(path)
  path, table = _copy_office(tmp_path)
  table["objects"][0]["class"] = "sofa"
  path.write_text(json.dumps(table))
  with pytest.raises(SceneError, match="object 0 has class 'sofa'"):
    load_scene(path)
  path, table = _copy_office(tmp_path)
  table["objects"][1]["geoms"] = ["goal"]
  path.write_text(json.dumps(table))
  with pytest.raises(SceneError, match="object 1's geom 'goal' must be a box in group 1"):
    load_scene(path)
