"""Env dynamics and rewards on constructed episodes; resets; batching; bad input."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from conftest import ALL_EXTRA, at_pose, env_fns
from eden_jax import gridcode
from eden_jax.envs import make_env
from eden_jax.scenes import geometry

A0 = jnp.zeros(2)


def test_sizes():
  assert make_env("open_room", "grid").observation_size == 76
  assert make_env("open_room", "position").observation_size == 6
  assert make_env("open_room", "detector").observation_size == 4
  assert make_env("open_room", "landmarks").observation_size == 40
  assert make_env("complex_room", "grid", lidar=True).observation_size == 76 + 36
  assert make_env("open_room").action_size == 2


def test_plain_step_reward_and_arc(open_env):
  env, reset, step = open_env
  s = at_pose(reset(jax.random.PRNGKey(0)), (3.0, 5.0, 0.2), velocity=(0.2, 0.4), steps=10)
  s = step(s, jnp.array([0.6, -1.0]))
  v, w = 0.2 + 0.5 * 0.6, 0.4 - 0.5
  r, arc_w = v * 0.5 / (w * math.pi / 4), w * math.pi / 4
  ex = 3.0 + r * (math.sin(0.2 + arc_w) - math.sin(0.2))
  ey = 5.0 - r * (math.cos(0.2 + arc_w) - math.cos(0.2))
  np.testing.assert_allclose(np.asarray(s.info["pose"]), [ex, ey, 0.2 + arc_w], atol=1e-5)
  np.testing.assert_allclose(np.asarray(s.info["velocity"]), [v, w], atol=1e-6)
  assert float(s.reward) == pytest.approx(-0.01)
  assert float(s.done) == 0 and float(s.metrics["collision"]) == 0
  assert int(s.info["steps"]) == 11
  assert float(s.info["path_length"]) == pytest.approx(math.hypot(ex - 3.0, ey - 5.0), abs=1e-5)


@pytest.mark.parametrize("x0,collides", [(0.74, True), (0.76, False), (0.6, True)])
def test_move_into_a_wall_ahead_is_rejected(open_env, x0, collides):
  # Facing the west wall (inner face x = 0) at full speed: the move is 0.5 m.
  # The sphere (r = 0.25) ends at x0 - 0.5 and hits the wall iff x0 - 0.5 < 0.25.
  env, reset, step = open_env
  s0 = at_pose(reset(jax.random.PRNGKey(1)), (x0, 5.0, math.pi), velocity=(1.0, 0.3))
  s = step(s0, jnp.array([1.0, 0.0]))
  assert float(s.metrics["collision"]) == float(collides)
  if collides:
    np.testing.assert_allclose(np.asarray(s.info["pose"]), np.asarray(s0.info["pose"]))
    np.testing.assert_allclose(np.asarray(s.info["velocity"]), [0.0, 0.3])  # linear zeroed, angular kept
    np.testing.assert_allclose(np.asarray(s.obs[-2:]), [0.0, 0.0])  # the velocity reading: nothing moved
    assert float(s.reward) == pytest.approx(-0.01 - 0.1)
    assert float(s.metrics["reward/collision"]) == pytest.approx(-0.1)
    assert float(s.info["path_length"]) == 0.0
  else:
    assert float(s.info["pose"][0]) < x0 - 0.45
    assert float(s.reward) == pytest.approx(-0.01)


def test_dead_reckoning_from_the_velocity_readings_retraces_the_path():
  # The velocity sensor is odometry: each step's arc rebuilt from the normalized readings (x v_max, w_max)
  # gives the next pose, through collisions too (a rejected move reads (0, 0)) -- what the encoder integrates.
  from eden_jax.envs import motion

  env, reset, step = env_fns("complex_room", auto_reset=False)
  cfg = env.unwrapped.config
  s = reset(jax.random.PRNGKey(3))
  turns = jax.random.uniform(jax.random.PRNGKey(4), (300,), minval=-0.5, maxval=0.5)
  acts = jnp.stack([jnp.ones(300), turns], -1)  # full speed ahead, wavering: into walls and along them
  pose, collisions = np.asarray(s.info["pose"], np.float64), 0
  for a in acts:
    s = step(s, a)
    v, w = np.asarray(s.obs[-2:], np.float64)  # the grid modality's observation ends with the velocity
    pose = np.asarray(motion.arc_move(jnp.asarray(pose, jnp.float32), v * cfg.v_max, w * cfg.w_max), np.float64)
    collisions += float(s.metrics["collision"])
    true = np.asarray(s.info["pose"], np.float64)
    np.testing.assert_allclose(pose[:2], true[:2], atol=2e-4)
    assert abs((pose[2] - true[2] + np.pi) % (2 * np.pi) - np.pi) < 2e-4
  assert collisions >= 5  # the drive did hit walls


def test_cannot_jump_through_a_thin_wall():
  # 1.2 m per step would carry the sphere across the 0.1 m wall at x = 5 between checks.
  fast = make_env("complex_room", auto_reset=False, v_max=1.2)
  s = at_pose(fast.reset(jax.random.PRNGKey(0)), (4.4, 5.0, 0.0), velocity=(1.0, 0.0))
  s = jax.jit(fast.step)(s, jnp.array([1.0, 0.0]))
  assert float(s.metrics["collision"]) == 1.0 and float(s.info["pose"][0]) == pytest.approx(4.4)


def test_mjx_collision_agrees_with_analytic_geometry(scenes):
  env = make_env("complex_room", auto_reset=False)
  pts = np.random.default_rng(0).uniform(-0.2, 10.2, (3000, 2)).astype(np.float32)
  dist = geometry.obstacle_distance(scenes["complex_room"], pts)
  clear = np.abs(dist - 0.25) > 1e-3
  got = np.asarray(jax.jit(jax.vmap(env.collides))(jnp.asarray(pts)))
  np.testing.assert_array_equal(got[clear], dist[clear] < 0.25)


def test_success_at_a_known_step_count_pays_the_right_goal_reward(open_env):
  env, reset, step = open_env
  # 1.0 m west of the goal centre, facing it at full speed: one 0.5 m step brings it within 0.6 m.
  s = at_pose(reset(jax.random.PRNGKey(2)), (6.5, 2.5, 0.0), velocity=(1.0, 0.0), steps=99)
  s = step(s, A0)
  assert float(s.metrics["success"]) == 1.0
  assert float(s.done) == 1.0 and float(s.info["truncation"]) == 0.0
  r_g = 1 - 0.2 * 100 / 400
  assert float(s.metrics["reward/goal"]) == pytest.approx(r_g)
  assert float(s.reward) == pytest.approx(-0.01 + r_g)


def test_success_on_the_last_step_is_termination_not_truncation(open_env):
  env, reset, step = open_env
  s = at_pose(reset(jax.random.PRNGKey(2)), (6.5, 2.5, 0.0), velocity=(1.0, 0.0), steps=399)
  s = step(s, A0)
  assert float(s.done) == 1.0 and float(s.info["truncation"]) == 0.0
  assert float(s.reward) == pytest.approx(-0.01 + 1 - 0.2)


def test_truncation_at_step_400(open_env):
  env, reset, step = open_env
  s = at_pose(reset(jax.random.PRNGKey(3)), (2.0, 8.0, 0.0), steps=398)
  s = step(s, A0)
  assert float(s.done) == 0.0 and int(s.info["steps"]) == 399
  s = step(s, A0)
  assert float(s.done) == 1.0 and float(s.info["truncation"]) == 1.0
  assert float(s.metrics["success"]) == 0.0 and float(s.reward) == pytest.approx(-0.01)


def test_deferred_terminal_observation_equals_the_dense_one():
  """AutoReset(terminal_obs=False) carries what the terminal observation is read from instead of reading it;
  `terminal_observation` then gives `info['terminal_obs']` of the dense wrapper, image and velocity included,
  for the envs whose episode ended (truncations). (The physics tier reads the same entries: its velocity
  reading is `measured_velocity` with noise keyed by the rng; the kinematic tier keeps this test short.)"""
  from eden_jax.envs import SensorConfig
  from eden_jax.envs.camera import CameraConfig

  dense = make_env("complex_room", modality="image", max_steps=6, sensors=SensorConfig(camera=CameraConfig(16, 16)))
  deferred = dense.deferred()
  n = 6
  keys = jax.random.split(jax.random.PRNGKey(5), n)
  s_dense, s_def = jax.vmap(dense.reset)(keys), jax.vmap(deferred.reset)(keys)
  assert "terminal_obs" not in s_def.info and "ended" in s_def.info
  step_dense, step_def = jax.jit(jax.vmap(dense.step)), jax.jit(jax.vmap(deferred.step))
  term = jax.jit(jax.vmap(deferred.terminal_observation))
  rng = np.random.default_rng(0)
  ended = 0
  for _ in range(14):
    a = jnp.asarray(rng.uniform(-1, 1, (n, 2)), jnp.float32)
    s_dense, s_def = step_dense(s_dense, a), step_def(s_def, a)
    np.testing.assert_array_equal(np.asarray(s_dense.info["pose"]), np.asarray(s_def.info["pose"]))
    got = term(s_def.info["ended"])
    for k in ("image", "vector"):
      np.testing.assert_array_equal(np.asarray(got[k]), np.asarray(s_dense.info["terminal_obs"][k]))
    ended += int(np.sum(np.asarray(s_dense.done)))
  assert ended >= n  # every env truncated at least once


def test_auto_reset_starts_a_fresh_random_episode():
  env, reset, step = env_fns("open_room", auto_reset=True)
  s = at_pose(reset(jax.random.PRNGKey(4)), (2.0, 8.0, 0.0), steps=399)
  start_before = np.asarray(s.info["start_pose"])
  s = step(s, A0)
  assert float(s.done) == 1.0 and float(s.info["truncation"]) == 1.0
  assert int(s.info["steps"]) == 0 and float(s.info["path_length"]) == 0.0
  assert int(s.info["episode_end"]["steps"]) == 400
  np.testing.assert_allclose(np.asarray(s.info["episode_end"]["pose"]), [2.0, 8.0, 0.0], atol=1e-6)
  np.testing.assert_allclose(np.asarray(s.info["pose"]), np.asarray(s.info["start_pose"]))
  assert not np.allclose(np.asarray(s.info["start_pose"]), start_before)
  # The terminal observation is the grid code at the end pose, not at the new start.
  cells = env.unwrapped.sensors.cells
  expected = np.concatenate([gridcode.grid_code(jnp.array([2.0, 8.0]), cells), [0.0, 1.0], [0.0, 0.0]])
  np.testing.assert_allclose(np.asarray(s.info["terminal_obs"]), np.asarray(expected), atol=1e-6)
  assert not np.allclose(np.asarray(s.obs), np.asarray(s.info["terminal_obs"]))
  # Starts of successive episodes differ (no cached first state).
  starts = []
  for _ in range(3):
    s = at_pose(s, s.info["pose"], steps=399)
    s = step(s, A0)
    starts.append(np.asarray(s.info["start_pose"]))
  assert len({tuple(np.round(p, 5)) for p in starts}) == 3


def test_consecutive_resets_differ_and_are_collision_free(scenes):
  env = make_env("complex_room", auto_reset=False)
  s = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(5), 512))
  poses = np.asarray(s.info["pose"])
  assert len({tuple(p) for p in np.round(poses, 5)}) == 512
  assert np.all(geometry.obstacle_distance(scenes["complex_room"], poses[:, :2]) >= 0.25)
  assert not np.any(np.asarray(jax.vmap(env.collides)(jnp.asarray(poses[:, :2]))))
  # Starts cover all four rooms.
  rooms = (poses[:, 0] > 5).astype(int) * 2 + (poses[:, 1] > 5).astype(int)
  assert set(rooms.tolist()) == {0, 1, 2, 3}


def test_64_envs_1000_steps_no_nan():
  env, reset, step = env_fns("complex_room", lidar=True)
  n = 64

  @jax.jit
  def run(key):
    s = jax.vmap(reset)(jax.random.split(key, n))

    def body(s, k):
      s = jax.vmap(step)(s, jax.random.uniform(k, (n, 2), minval=-1, maxval=1))
      return s, (s.reward, s.done)

    return jax.lax.scan(body, s, jax.random.split(key, 1000))

  s, (rew, done) = run(jax.random.PRNGKey(6))
  for leaf in jax.tree.leaves(s):
    assert np.all(np.isfinite(np.asarray(leaf, dtype=np.float64)))
  assert np.all(np.isfinite(np.asarray(rew)))
  assert np.asarray(done).sum() >= 64  # every env truncated at least twice in 1000 steps
  for name, val in s.info["sensors"].items():
    assert np.all(np.isfinite(np.asarray(val))), name


def test_nonfinite_actions_are_zero_and_counted(open_env):
  env, reset, step = open_env
  s0 = at_pose(reset(jax.random.PRNGKey(7)), (3.0, 3.0, 0.5), velocity=(0.4, 0.1))
  bad = step(s0, jnp.array([jnp.nan, 1.0]))
  good = step(s0, jnp.array([0.0, 1.0]))
  np.testing.assert_allclose(np.asarray(bad.info["pose"]), np.asarray(good.info["pose"]))
  assert float(bad.metrics["nonfinite_action"]) == 1.0 and float(good.metrics["nonfinite_action"]) == 0.0
  inf = step(s0, jnp.array([jnp.inf, -jnp.inf]))
  assert np.all(np.isfinite(np.asarray(inf.obs))) and float(inf.metrics["nonfinite_action"]) == 1.0


def test_action_of_the_wrong_shape(open_env):
  env, reset, step = open_env
  s = reset(jax.random.PRNGKey(8))
  with pytest.raises(ValueError, match=r"shape \(2,\).*got \(3,\)"):
    env.step(s, jnp.zeros(3))
  with pytest.raises(ValueError, match="jax.vmap"):
    env.step(s, jnp.zeros((4, 2)))


def test_bad_options():
  with pytest.raises(ValueError, match="unknown modality 'pixels'"):
    make_env("open_room", modality="pixels")
  with pytest.raises(ValueError, match="unknown env option.*max_step"):
    make_env("open_room", max_step=10)
  with pytest.raises(ValueError, match="unknown sensor 'sonar'"):
    make_env("open_room", extra_sensors=("sonar",))
  with pytest.raises(TypeError, match="physics takes a RobotConfig.*got str"):
    make_env("open_room", physics="jackal")
  # True is the default robot (the training config's physics=True), False the kinematic tier.
  from eden_jax.envs.physics import PhysicsNavEnv, RobotConfig

  assert isinstance(make_env("open_room", physics=True, auto_reset=False), PhysicsNavEnv)
  assert make_env("open_room", physics=True, auto_reset=False).robot == RobotConfig()
  assert not isinstance(make_env("open_room", physics=False, auto_reset=False), PhysicsNavEnv)


ENV_FAMILIES = [dict(scene="open_room"), dict(scene="complex_room", modality="image"),
                dict(scene="complex_room", lidar=True, extra_sensors=ALL_EXTRA),
                dict(scene="office_complex", physics=True), dict(scene="procedural"),
                dict(scene="procedural", physics=True)]


@pytest.mark.parametrize("kw", ENV_FAMILIES, ids=lambda kw: "-".join(str(v) for v in kw.values() if v is not True))
@pytest.mark.parametrize("auto_reset", [False, True])
def test_a_step_returns_the_types_reset_returns_so_a_jitted_step_compiles_once(kw, auto_reset):
  # Every leaf of the state after a step has the shape, dtype and weak type it had after reset: jax.jit keys its
  # cache on them, so a weak-typed leaf (a float metric built from a Python number) compiled `jit(env.step)` a
  # second time on its second call, in every loop a user writes around it. Shapes only (jax.eval_shape).
  env = make_env(**kw, auto_reset=auto_reset)
  s0 = jax.eval_shape(env.reset, jax.random.PRNGKey(0))
  s1 = jax.eval_shape(env.step, s0, jax.ShapeDtypeStruct((env.action_size,), jnp.float32))
  assert jax.tree.structure(s0) == jax.tree.structure(s1)
  types = lambda s: [(jax.tree_util.keystr(p), x.shape, x.dtype, x.weak_type)
                     for p, x in jax.tree_util.tree_flatten_with_path(s)[0]]
  assert [a for a, b in zip(types(s0), types(s1)) if a != b] == []


def test_the_traced_program_does_not_depend_on_the_python_hash_seed():
  """Two processes with different PYTHONHASHSEED lower reset and step of the same env to the same program text
  (an order taken from a set would differ between them: each process would compile its own program, and the
  persistent compilation cache that the GPU scripts keep between calls would never hit)."""
  import os
  import subprocess
  import sys

  code = (
      "import hashlib, jax, jax.numpy as jnp\n"
      "from eden_jax.envs import make_env\n"
      "env = make_env('open_room', 'grid', lidar=True, extra_sensors=('position', 'detector', 'landmarks'))\n"
      "s = env.reset(jax.random.PRNGKey(0))\n"
      "texts = [jax.jit(env.reset).lower(jax.random.PRNGKey(0)).as_text(debug_info=False),\n"
      "         jax.jit(env.step).lower(s, jnp.zeros(2)).as_text(debug_info=False)]\n"
      "print(hashlib.sha256(''.join(texts).encode()).hexdigest())\n"
  )
  digests = set()
  procs = [subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONHASHSEED": seed, "JAX_PLATFORMS": "cpu"}) for seed in ("1", "2")]
  for proc in procs:  # side by side: tracing only, no compiling
    out, err = proc.communicate(timeout=300)
    run = subprocess.CompletedProcess(proc.args, proc.returncode, out, err)
    assert run.returncode == 0, run.stderr[-2000:]
    digest = run.stdout.strip().splitlines()[-1]
    assert len(digest) == 64, run.stdout[-500:]
    digests.add(digest)
  assert len(digests) == 1, digests
