"""The ray-cast camera against MuJoCo's own renderer and against hand-computed geometry."""

import json
import os
import subprocess
import sys

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from eden_jax.envs.camera import CEILING, FLOOR, Camera

POSES = {
    "complex_room": [(1.0, 1.0, 0.3), (6.0, 2.5, 0.0), (7.0, 4.0, -1.57), (2.5, 7.0, -1.2), (8.8, 8.7, 2.5)],
    "open_room": [(2.0, 2.0, 0.7), (5.0, 5.0, -0.4), (8.5, 1.5, 2.2)],
}


@pytest.fixture(scope="module")
def cameras(scenes):
  return {name: Camera(scenes[name]) for name in POSES}


_SEGMENT = """
import json, sys
import mujoco, numpy as np
import eden_jax
scene = eden_jax.load_scene(sys.argv[1])
poses, size, out = json.loads(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
m = scene.model
d = mujoco.MjData(m)
r = mujoco.Renderer(m, size, size)
r.enable_segmentation_rendering()
opt = mujoco.MjvOption()
opt.geomgroup[:] = 1
imgs = []
for x, y, th in poses:
  d.mocap_pos[0] = [x, y, scene.agent_radius]
  d.mocap_quat[0] = [np.cos(th / 2), 0, 0, np.sin(th / 2)]
  mujoco.mj_forward(m, d)
  r.update_scene(d, camera="eye", scene_option=opt)
  imgs.append(r.render()[..., 0].copy())
r.close()
np.save(out, np.stack(imgs))
"""


def _mujoco_segmentation(name, poses, tmp_path, size=96):
  """Geom ids per pixel from mujoco.Renderer's segmentation pass (all geom groups shown).

  Runs in a child process with headless EGL, so that a machine without OpenGL
  skips this test instead of crashing the session.
  """
  out = tmp_path / f"seg_{name}.npy"
  env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
  proc = subprocess.run([sys.executable, "-c", _SEGMENT, name, json.dumps(poses), str(size), str(out)], env=env,
                        capture_output=True, text=True, timeout=300)
  if proc.returncode != 0 or not out.is_file():
    pytest.skip(f"mujoco.Renderer could not render here: {proc.stderr.strip().splitlines()[-1:]}")
  return list(np.load(out))


@pytest.mark.parametrize("name", sorted(POSES))
def test_every_pixel_shows_the_geom_mujocos_renderer_shows(name, scenes, cameras, tmp_path):
  scene, cam = scenes[name], cameras[name]
  floor = mujoco.mj_name2id(scene.model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
  ceiling = mujoco.mj_name2id(scene.model, mujoco.mjtObj.mjOBJ_GEOM, "ceiling")
  for pose, seg in zip(POSES[name], _mujoco_segmentation(name, POSES[name], tmp_path)):
    ours = np.asarray(cam.geom_ids(jnp.asarray(pose, jnp.float32)))
    ours = np.where(ours == FLOOR, floor, np.where(ours == CEILING, ceiling, ours))
    # Per column: the floor/wall boundary and where the goal box shows agree (within a pixel) ...
    for col in range(96):
      first_floor = lambda ids: int(np.argmax(ids[:, col] == floor))
      assert abs(first_floor(ours) - first_floor(seg)) <= 1, (pose, col)
    goal_cols = lambda ids: set(np.nonzero((ids == scene.goal_geom).any(0))[0])
    assert len(goal_cols(ours) ^ goal_cols(seg)) <= 2, pose
    # ... and in fact nearly every pixel does (rasterization and ray casting differ only on edges).
    assert np.mean(ours == seg) > 0.995, (pose, np.mean(ours == seg))


def test_a_wall_at_a_known_distance_fills_the_rows_the_pinhole_model_gives(scenes, cameras):
  scene, cam = scenes["open_room"], cameras["open_room"]
  # Facing the east wall (inner face at x = 10) squarely from 2 m, where no tag hangs on it.
  east_tags = scene.landmark_centres[scene.landmark_centres[:, 0] > 9.9, 1]
  y = next(y for y in np.arange(1.0, 9.0, 0.25) if np.all(np.abs(east_tags - y) > 0.6))
  pose = jnp.asarray([8.0, y, 0.0])
  ids = np.asarray(cam.geom_ids(pose))
  east = mujoco.mj_name2id(scene.model, mujoco.mjtObj.mjOBJ_GEOM, "wall_east")
  tan = np.tan(scene.fovy / 2)
  v = 1 - (2 * np.arange(96) + 1) / 96  # row centres, top to bottom
  z = scene.camera_height + 2.0 * v * tan  # height seen by each row on the wall
  wall_top = 1.5
  expect_wall = (z >= 0) & (z <= wall_top)
  central = ids[:, 40:56]  # columns around the centre: y +- 0.2 m on the wall
  np.testing.assert_array_equal((central == east).all(1), expect_wall)
  assert (central[~expect_wall & (v > 0)] == CEILING).all() and (central[~expect_wall & (v < 0)] == FLOOR).all()


def test_rendering_is_deterministic_and_vmaps(cameras):
  cam = cameras["complex_room"]
  poses = jnp.asarray(POSES["complex_room"], jnp.float32)
  batch = jax.jit(jax.vmap(cam.render))(poses)
  assert batch.shape == (len(poses), 96, 96, 3) and batch.dtype == jnp.uint8
  np.testing.assert_array_equal(np.asarray(batch), np.asarray(jax.jit(jax.vmap(cam.render))(poses)))
  for i, p in enumerate(poses):
    np.testing.assert_array_equal(np.asarray(cam.render(p)), np.asarray(batch[i]))
  # Distinct things get distinct colours: the goal box and every tag in view.
  img = np.asarray(batch[1])
  assert len(np.unique(img.reshape(-1, 3), axis=0)) >= 5


def test_pixels_agree_with_mjx_rays_through_their_centres(scenes, cameras):
  """A reference that needs no OpenGL: one 3-d mjx.ray per pixel centre on the full scene."""
  from mujoco import mjx

  scene, cam = scenes["complex_room"], cameras["complex_room"]
  m = scene.model
  d = mujoco.MjData(m)
  mujoco.mj_kinematics(m, d)
  mx, dx = mjx.put_model(m), mjx.put_data(m, d)
  tan = np.tan(scene.fovy / 2)
  u = (2 * np.arange(96) + 1) / 96 - 1
  v = 1 - (2 * np.arange(96) + 1) / 96

  @jax.jit
  def cast(pose):
    x, y, th = pose
    f = jnp.stack([jnp.cos(th), jnp.sin(th), 0.0])
    r = jnp.stack([jnp.sin(th), -jnp.cos(th), 0.0])
    up = jnp.array([0.0, 0.0, 1.0])
    dirs = f + u[None, :, None] * tan * r + v[:, None, None] * tan * up  # [H, W, 3]
    origin = jnp.stack([x, y, scene.camera_height])
    ray = lambda vec: mjx.ray(mx, dx, origin, vec, bodyexclude=scene.agent_body)[1]
    return jax.vmap(jax.vmap(ray))(dirs)

  floor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor")
  ceiling = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "ceiling")
  for pose in POSES["complex_room"][:3]:
    ref = np.asarray(cast(jnp.asarray(pose, jnp.float32)))
    ours = np.asarray(cam.geom_ids(jnp.asarray(pose, jnp.float32)))
    ours = np.where(ours == FLOOR, floor, np.where(ours == CEILING, ceiling, ours))
    assert np.mean(ours == ref) > 0.995, (pose, np.mean(ours == ref))
