"""The physics tier's base: MJX moves it, walls stop it, and bad physics never reaches the batch."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from eden_jax.envs.nav_env import EnvConfig
from eden_jax.envs.physics import PhysicsNavEnv, RobotConfig
from eden_jax.scenes import load_scene

ROBOT = RobotConfig()


@pytest.fixture(scope="module")
def phys():
  env = PhysicsNavEnv(load_scene("open_room"), EnvConfig(max_steps=400, extra_sensors=("lidar",)))
  return env, jax.jit(env.reset), jax.jit(env.step)


def _place(state, pose, velocity=(0.0, 0.0)):
  info = dict(state.info)
  info["pose"] = jnp.asarray(pose, jnp.float32)
  info["velocity"] = jnp.asarray(velocity, jnp.float32)
  info["qvel"] = jnp.zeros(3)
  return state.replace(info=info)


def _run(step, state, action, n):
  out = []
  for _ in range(n):
    state = step(state, jnp.asarray(action, jnp.float32))
    out.append(state)
  return state, out


def test_base_tracks_a_constant_twist(phys):
  env, reset, step = phys
  # Normalized (v, w) = (0.5, 0.3) held (zero acceleration): 0.5 m/s and 0.3 pi/4 rad/s.
  s = _place(reset(jax.random.PRNGKey(0)), (3.0, 5.0, 0.0), velocity=(0.5, 0.3))
  s, hist = _run(step, s, (0.0, 0.0), 40)
  v, w = np.asarray(s.info["measured_velocity"])
  assert abs(v - 0.5) < 0.02 * 0.5 and abs(w - 0.3) < 0.02 * 0.3
  # At steady state the base runs on a circle of radius v / w (m / rad): its heading turns by
  # w_max * 0.3 * dt per step and it covers v_max * 0.5 * dt metres per step.
  a, b = hist[19].info["pose"], hist[39].info["pose"]
  dt = ROBOT.control_dt
  np.testing.assert_allclose(float(b[2] - a[2]), 20 * dt * ROBOT.w_max * 0.3, rtol=0.02)
  chord = float(jnp.linalg.norm(b[:2] - a[:2]))
  turn = 20 * dt * ROBOT.w_max * 0.3
  radius = (ROBOT.v_max * 0.5) / (ROBOT.w_max * 0.3)
  np.testing.assert_allclose(chord, 2 * radius * np.sin(turn / 2), rtol=0.02)
  assert float(np.max([h.metrics["collision"] for h in hist])) == 0.0


def test_wall_stops_the_base_and_counts_collisions(phys):
  env, reset, step = phys
  xmax = env.scene.arena[2]
  s = _place(reset(jax.random.PRNGKey(1)), (xmax - 1.5, 5.0, 0.0), velocity=(1.0, 0.0))
  s, hist = _run(step, s, (1.0, 0.0), 60)  # 3 s at 1 m/s toward a wall 1.5 m away
  xs = np.array([float(h.info["pose"][0]) for h in hist])
  front = xs + ROBOT.length / 2
  assert front.max() <= xmax + 0.01  # never through the wall (penetration of soft contacts: < 1 cm)
  assert front[-1] > xmax - 0.02  # ... and it got there
  np.testing.assert_allclose(xs[-10:], xs[-1], atol=2e-3)  # stopped
  col = np.array([float(h.metrics["collision"]) for h in hist])
  assert col[:10].sum() == 0 and col[-10:].sum() == 10  # collisions start at the wall, each costs r_c
  np.testing.assert_allclose(float(hist[-1].metrics["reward/collision"]), env.config.reward_collision)
  # The measured speed is ~0 while the command still pushes.
  assert abs(float(s.info["measured_velocity"][0])) < 0.02 and float(s.info["velocity"][0]) == 1.0
  assert float(hist[-1].metrics["twist_clipped"]) == 1.0  # 1 + 0.5 * 1 was clipped to 1


def test_lidar_reads_the_analytic_distance(phys):
  env, reset, step = phys
  xmin, ymin, xmax, ymax = env.scene.arena
  s = _place(reset(jax.random.PRNGKey(2)), (xmax - 2.0, ymin + 3.0, 0.0))
  s = step(s, jnp.zeros(2))  # still: the pose stays within a hair
  lid = np.asarray(s.info["sensors"]["lidar"]) * env.sensors.cfg.lidar_range
  x, y = np.asarray(s.info["pose"][:2])
  beams = env.sensors.cfg.lidar_beams
  np.testing.assert_allclose(lid[0], xmax - x, atol=1e-3)  # ahead: the east wall
  np.testing.assert_allclose(lid[3 * beams // 4], y - ymin, atol=1e-3)  # right (clockwise 90 deg): south wall
  assert lid[beams // 2] == pytest.approx(env.sensors.cfg.lidar_range)  # behind: 8 m, clipped at 5


def test_unstable_physics_ends_the_episode_flagged(phys):
  env0, _, _ = phys
  wild = RobotConfig(mass=0.01, kv_linear=1e7, force_limit=1e12, substeps=1)
  env = PhysicsNavEnv(env0.scene, env0.config, wild)
  s = _place(env.reset(jax.random.PRNGKey(3)), (5.0, 5.0, 0.0), velocity=(1.0, 0.0))
  step = jax.jit(env.step)
  flagged = None
  for i in range(20):
    prev = s
    s = step(s, jnp.ones(2))
    leaves = jax.tree.leaves(s)
    assert all(np.all(np.isfinite(np.asarray(x))) for x in leaves if jnp.issubdtype(x.dtype, jnp.floating))
    if float(s.metrics["physics_nonfinite"]):
      flagged = (prev, s)
      break
  assert flagged is not None, "the wild configuration did not blow up: the test needs a stiffer one"
  prev, s = flagged
  assert float(s.done) == 1.0 and float(s.info["truncation"]) == 1.0 and float(s.metrics["success"]) == 0.0
  np.testing.assert_array_equal(np.asarray(s.info["pose"]), np.asarray(prev.info["pose"]))


def test_bad_physics_settings_are_named(phys):
  env, _, _ = phys
  with pytest.raises(ValueError, match="substeps"):
    PhysicsNavEnv(env.scene, env.config, dataclasses.replace(ROBOT, substeps=0))


def test_ppo_trains_on_the_physics_tier(tmp_path):
  # The whole trainer on the physics env: rollouts through mjx.step, finite losses, metrics that count
  # physics events, and a clear error for physics-only options without --physics.
  from eden_jax import train

  run = tmp_path / "r"
  assert train.main(["--physics", "--odometry-noise", "0.01", "--run-dir", str(run), "--total-steps", "512",
                     "--num-envs", "16", "--rollout-length", "16", "--minibatch-size", "64", "--eval-episodes", "4",
                     "--max-steps", "20"]) == 0
  import json

  rows = [json.loads(l) for l in (run / "metrics.jsonl").read_text().splitlines() if l]
  assert any("loss/total" in r and np.isfinite(r["loss/total"]) for r in rows)
  assert all(r["train/physics_nonfinite_per_step"] == 0 for r in rows if "iteration" in r)
  assert any("train/twist_clipped_per_step" in r for r in rows)
  assert json.loads((run / "config.json").read_text())["env"]["physics"] is True
  assert train.main(["--odometry-noise", "0.1", "--run-dir", str(tmp_path / "bad")]) == 2


def test_broadphase_keeps_the_physics():
  # MJX tests only the chassis's nearest obstacles (max_geom_pairs = collision_bound); in the office, where
  # that is 7 of 49, envs driven at random into walls and objects move as with every pair tested.
  import mujoco

  from eden_jax.envs.physics import collision_bound

  scene = load_scene("office_complex")
  envs = {bp: PhysicsNavEnv(scene, EnvConfig(max_steps=1000), RobotConfig(broadphase=bp)) for bp in (False, True)}
  full, culled = envs[False].model, envs[True].model
  bound = collision_bound(full)
  assert bound < int(np.sum(full.geom_conaffinity & 1)) - 1  # the office really is culled
  nid = mujoco.mj_name2id(culled, mujoco.mjtObj.mjOBJ_NUMERIC, "max_geom_pairs")
  assert nid >= 0 and int(culled.numeric_data[nid]) == bound
  assert envs[True]._pd._impl.ncon < envs[False]._pd._impl.ncon
  keys = jax.random.split(jax.random.PRNGKey(0), 16)
  acts = jax.random.uniform(jax.random.PRNGKey(1), (120, 16, 2), minval=-0.3, maxval=1.0)
  out = {}
  for bp, env in envs.items():
    def roll(keys, acts, env=env):
      def f(s, a):
        s = jax.vmap(env.step)(s, a)
        return s, (s.info["pose"], s.metrics["collision"])
      return jax.lax.scan(f, jax.vmap(env.reset)(keys), acts)[1]
    out[bp] = jax.jit(roll)(keys, acts)
  assert float(out[False][1].sum()) > 50  # the random drive does hit things
  np.testing.assert_array_equal(np.asarray(out[True][1]), np.asarray(out[False][1]))
  np.testing.assert_allclose(np.asarray(out[True][0]), np.asarray(out[False][0]), atol=2e-3)


def test_tier_defaults_of_the_presets_give_way_to_explicit_options():
  from eden_jax.ppo.config import preset

  office = preset("fast", "gpu", scene="office_complex")
  env = office.env
  assert (env.physics, env.lidar, env.lidar_rays_per_beam, office.ppo.gamma) == (True, True, 8, 0.998)
  assert preset("fast", "gpu", scene="complex_room").ppo.gamma == 0.99  # MiniWorld keeps 0.99
  assert preset("fast", "cpu", scene="office_open", gamma=0.99).ppo.gamma == 0.99
  assert preset("paper", scene="office_open").ppo.gamma == 0.99  # the paper's own value
  assert preset("budget", scene="office_open").ppo.gamma == 0.995
  assert not preset("fast", "cpu", scene="office_open", physics=False).env.physics
