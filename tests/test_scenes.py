"""Scene loading: every shipped scene validates; bad names and files fail with a clear message."""

import json
import shutil

import numpy as np
import pytest

import eden_jax
from eden_jax.scenes import SceneError, geometry, load_scene


def test_every_scene_loads_and_validates(scenes):
  assert {"open_room", "complex_room", "office_open", "office_complex"} <= set(scenes)
  for s in (s for s in scenes.values() if s.tier == "miniworld"):  # the office scenes: tests/test_office.py
    assert s.num_landmarks == 22
    assert s.arena == (0.0, 0.0, 10.0, 10.0)
    np.testing.assert_allclose(s.goal_xy, [7.5, 2.5])
    assert s.agent_radius == 0.25
    assert np.degrees(s.fovy) == pytest.approx(60.0)
    # Every tag sits on a wall face: just in front of an obstacle, within 2 cm.
    for c, n in zip(s.landmark_centres, s.landmark_normals):
      behind = c - n * 0.02
      tmp = np.array([[behind[0], behind[1]]])
      assert geometry.obstacle_distance(s, tmp)[0] < s.agent_radius


def test_complex_room_doors_connect_rooms_only_as_designed(scenes):
  s = scenes["complex_room"]
  assert s.door_names == ("D1", "D2", "D3")
  np.testing.assert_allclose(s.door_centres, [[5.0, 7.5], [2.5, 5.0], [5.0, 2.5]])
  # The agent fits through each door centre but not through the walls beside it.
  assert np.all(geometry.obstacle_distance(s, s.door_centres) >= s.agent_radius)
  walls = np.array([[5.0, 5.0], [5.0, 1.0], [1.0, 5.0], [7.5, 5.0], [5.0, 9.0]])
  assert np.all(geometry.obstacle_distance(s, walls) < s.agent_radius)


def test_unknown_scene_name():
  with pytest.raises(SceneError, match="unknown scene 'no_such_room'.*open_room"):
    load_scene("no_such_room")
  with pytest.raises(SceneError, match="unknown scene"):
    eden_jax.make_env("no_such_room")


def _copy_scene(tmp_path, name="open_room"):
  src = load_scene(name)
  shutil.copy(src.mjcf_path, tmp_path / src.mjcf_path.name)
  table = json.loads(src.json_path.read_text())
  return tmp_path / f"{name}.json", table


def test_missing_mjcf(tmp_path):
  path, table = _copy_scene(tmp_path)
  table["mjcf"] = "nowhere.xml"
  path.write_text(json.dumps(table))
  with pytest.raises(SceneError, match="nowhere.xml does not exist"):
    load_scene(path)


def test_malformed_mjcf(tmp_path):
  path, table = _copy_scene(tmp_path)
  (tmp_path / "open_room.xml").write_text("<mujoco><worldbody><geom type='box'</worldbody>")
  path.write_text(json.dumps(table))
  with pytest.raises(SceneError, match="malformed MJCF"):
    load_scene(path)


def test_malformed_json(tmp_path):
  path, _ = _copy_scene(tmp_path)
  path.write_text("{not json")
  with pytest.raises(SceneError, match="malformed JSON"):
    load_scene(path)


@pytest.mark.parametrize("field,match", [("corners", "landmark 3 .*corners"), ("centre", "landmark 3 .*centre"),
                                         ("normal", "landmark 3 .*normal")])
def test_landmark_table_that_disagrees_with_mjcf(tmp_path, field, match):
  path, table = _copy_scene(tmp_path)
  lm = table["landmarks"][3]
  if field == "corners":
    lm["corners"][0], lm["corners"][1] = lm["corners"][1], lm["corners"][0]  # TL <-> TR
  elif field == "centre":
    lm["centre"][0] += 0.3
  else:
    lm["normal"] = [0.6, 0.8, 0.0]
  path.write_text(json.dumps(table))
  with pytest.raises(SceneError, match=match):
    load_scene(path)


def test_goal_that_disagrees_with_mjcf(tmp_path):
  path, table = _copy_scene(tmp_path)
  table["goal"]["centre"] = [2.0, 2.0]
  path.write_text(json.dumps(table))
  with pytest.raises(SceneError, match="goal centre"):
    load_scene(path)


def test_blocked_door(tmp_path):
  path, table = _copy_scene(tmp_path, "complex_room")
  table["doors"][0]["centre"] = [5.0, 5.0]
  path.write_text(json.dumps(table))
  with pytest.raises(SceneError, match="door D1 .* blocked"):
    load_scene(path)


def test_free_cells_are_collision_free_and_away_from_the_goal(scenes):
  for s in scenes.values():
    cells = geometry.free_cells(s)
    # Corners of every cell are free too (the whole cell is).
    for dx in (-0.025, 0.025):
      for dy in (-0.025, 0.025):
        assert np.all(geometry.obstacle_distance(s, cells + [dx, dy]) >= s.agent_radius)
    assert np.all(np.linalg.norm(cells - s.goal_xy, axis=1) > s.success_radius)


def test_a_scene_is_parsed_once_per_process_until_its_files_change(tmp_path):
  assert load_scene("complex_room") is load_scene("complex_room")
  path, table = _copy_scene(tmp_path)
  path.write_text(json.dumps(table))
  first = load_scene(path)
  assert load_scene(path) is first
  table["max_steps"] = 123  # the same path, other bytes: parsed again
  path.write_text(json.dumps(table))
  again = load_scene(path)
  assert again is not first and again.max_steps == 123 and first.max_steps != 123
  table["goal"]["centre"] = [2.0, 2.0]  # and a file that turns bad fails again, not from the cache
  path.write_text(json.dumps(table))
  with pytest.raises(SceneError, match="goal centre"):
    load_scene(path)
