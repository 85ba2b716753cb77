"""The paper's two ambiguous definitions as settings: the position baseline's encoding and the office control
period. Each is checked against numbers evaluated by hand from the paper's formulas."""

import json
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from eden_jax.envs import SensorConfig, make_env
from eden_jax.ppo.config import ConfigError, preset, validate
from eden_jax.scenes import geometry
from eden_jax.train import build_trainer, env_options

S = math.sqrt(0.5)
# open_room's arena is [0, 10] x [0, 10]: u = x / 5 - 1.
POSES = [  # (pose, heading reading, appendix reading)
    ((5.0, 5.0, 0.0), [0, 0, 0, 1], [0, 1, 0, 1]),
    ((0.0, 0.0, math.pi / 2), [-1, -1, 1, 0], [-1, 0, -1, 0]),
    ((10.0, 10.0, 0.0), [1, 1, 0, 1], [1, 0, 1, 0]),
    ((10.0, 0.0, math.pi / 2), [1, -1, 1, 0], [1, 0, -1, 0]),
    ((2.5, 7.5, math.pi / 2), [-0.5, 0.5, 1, 0], [-S, S, S, S]),
]


@pytest.mark.parametrize("encoding", ["heading", "appendix"])
def test_position_encodings_at_known_poses(encoding):
  env = make_env("open_room", modality="position", auto_reset=False,
                 sensors=SensorConfig(position_encoding=encoding))
  for pose, heading, appendix in POSES:
    got = env.sensors.position(jnp.asarray(pose, jnp.float32))
    np.testing.assert_allclose(np.asarray(got), heading if encoding == "heading" else appendix, atol=1e-6)
  # ... and it is what the observation holds (position, then the velocity), from a training config too
  cfg = preset("fast", scene="open_room", modality="position", position_encoding=encoding)
  validate(cfg)
  env = build_trainer(cfg).env.unwrapped
  state = env.reset(jax.random.PRNGKey(0))
  x, y, th = np.asarray(state.info["pose"])
  u = np.array([x / 5 - 1, y / 5 - 1])
  want = [u[0], u[1], np.sin(th), np.cos(th)] if encoding == "heading" else \
      [np.sin(np.pi * u[0] / 2), np.cos(np.pi * u[0] / 2), np.sin(np.pi * u[1] / 2), np.cos(np.pi * u[1] / 2)]
  np.testing.assert_allclose(np.asarray(state.obs)[:4], want, atol=1e-5)


def test_records_name_the_readings():
  from eden_jax.evaluate import readings

  assert readings(preset("fast", modality="position", position_encoding="appendix")) == {"position_encoding": "appendix"}
  assert readings(preset("fast", modality="grid")) == {}
  assert readings(preset("fast", scene="office_open", modality="grid", control_period=1.0, physics_timestep=0.05)) == \
      {"control_period_s": 1.0, "physics_timestep_s": 0.05}
  assert readings(preset("fast", scene="office_open", modality="grid", physics=False)) == {"control_period_s": 0.05}


def test_the_paper_preset_steps_the_offices_one_second_at_a_time_unless_told_otherwise():
  """The paper preset's office step: 1 s, the Twist held over 20 physics steps of 0.05 s (kinematic tier: the
  Jackal's 1 m and pi/4 rad a step at full speed); an explicit period keeps the default 0.01 s timestep; the fast
  preset and the MiniWorld scenes keep their own steps."""
  paper = preset("paper", scene="office_open", modality="grid")
  assert (paper.env.control_period_s, paper.env.physics_timestep, paper.env.physics_substeps) == (1.0, 0.05, 20)
  kin = preset("paper", scene="office_open", modality="grid", physics=False)
  assert (kin.env.control_period_s, kin.env.physics_timestep) == (1.0, 0.01)
  validate(kin)
  env = kin.env.make()
  assert env.unwrapped.config.v_max == pytest.approx(1.0) and env.unwrapped.config.w_max == pytest.approx(np.pi / 4)
  old = preset("paper", scene="office_open", modality="grid", control_period=0.05)
  assert (old.env.control_period_s, old.env.physics_substeps) == (0.05, 5)
  assert preset("fast", scene="office_open", modality="grid").env.control_period_s == 0.05
  assert preset("paper", scene="complex_room", modality="grid").env.control_period == 0.0
  validate(preset("paper", scene="complex_room", modality="grid"))


def test_default_reading_and_runs_written_before_it():
  from eden_jax.ppo.config import TrainConfig

  assert TrainConfig().env.position_encoding == "appendix" == SensorConfig().position_encoding
  old = preset("fast", modality="position").flat()  # the flat form runs wrote before the config tree
  del old["position_encoding"]  # a config.json written before the setting: the heading reading, the only one then
  assert TrainConfig.from_json(json.dumps(old)).env.position_encoding == "heading"
  old_grid = preset("fast", modality="grid").flat()
  del old_grid["position_encoding"]
  validate(TrainConfig.from_json(json.dumps(old_grid)))  # other modalities keep the default and stay valid


def test_reading_settings_are_checked():
  with pytest.raises(ConfigError, match="position modality only"):
    validate(preset("fast", modality="grid", position_encoding="heading"))
  with pytest.raises(ConfigError, match="unknown position-encoding"):
    validate(preset("fast", modality="position", position_encoding="polar"))
  with pytest.raises(ConfigError, match="office"):
    validate(preset("fast", scene="complex_room", control_period=1.0))
  with pytest.raises(ConfigError, match="whole physics steps"):
    validate(preset("fast", scene="office_open", control_period=1.0, physics_timestep=0.03))
  with pytest.raises(ValueError, match="unknown position encoding"):
    SensorConfig(position_encoding="polar") and make_env("open_room", modality="position",
                                                         sensors=SensorConfig(position_encoding="polar"))


def _straight_lane(scene, clearance: float, length: float):
  """A start (x, y) whose line along +x stays `clearance` from every obstacle for `length` metres."""
  free = np.asarray(geometry.free_cells(scene, 0.1, radius=clearance))
  cells = {(int(i), int(j)): (float(x), float(y)) for (i, j), (x, y) in zip(np.floor(free / 0.1 + 1e-6), free)}
  for (i, j), xy in sorted(cells.items()):
    if all((i + d, j) in cells for d in range(int(np.ceil(length / 0.1)) + 1)):
      return xy
  raise AssertionError("no straight lane found")


@pytest.mark.parametrize("period", [0.05, 1.0])
def test_kinematic_office_step_covers_the_period(period):
  # Full forward acceleration from rest: v_1 = beta a = 0.5, v_2 = 1 (normalized), so the steps cover 0.5 and 1.0
  # times the Jackal's 1 m/s times the period (straight line: no turn).
  cfg = preset("fast", scene="office_open", physics=False, control_period=period)
  validate(cfg)
  env = make_env("office_open", auto_reset=False, **{k: v for k, v in env_options(cfg).items() if k != "physics"})
  x, y = _straight_lane(env.scene, 0.5, 2.0 * period + 0.5)
  s = env.reset(jax.random.PRNGKey(0))
  s = s.replace(info={**s.info, "pose": jnp.asarray([x, y, 0.0])})
  step = jax.jit(env.step)
  s1 = step(s, jnp.asarray([1.0, 0.0]))
  s2 = step(s1, jnp.asarray([1.0, 0.0]))
  d1 = float(s1.info["pose"][0] - x)
  d2 = float(s2.info["pose"][0] - s1.info["pose"][0])
  np.testing.assert_allclose([d1, d2], [0.5 * period, 1.0 * period], rtol=1e-5)


@pytest.mark.parametrize("period,timestep,steps", [(0.05, 0.01, 12), (1.0, 0.05, 4)])
def test_physics_office_step_covers_the_period(period, timestep, steps):
  # The physics tier holds the Twist for the whole period: once the base runs at full speed (normalized v = 1
  # from the second step on) an env step covers 1 m/s x period, up to the actuator's lag and the physics.
  cfg = preset("fast", scene="office_open", control_period=period, physics_timestep=timestep)
  validate(cfg)
  assert cfg.env.physics and cfg.env.physics_substeps == round(period / timestep)
  env = build_trainer(cfg).env.unwrapped
  assert env.robot.control_dt == period and env.model.opt.timestep == pytest.approx(timestep)
  x, y = _straight_lane(env.scene, env.robot.radius + 0.2, steps * period + 0.5)
  s = env.reset(jax.random.PRNGKey(0))
  s = s.replace(info={**s.info, "pose": jnp.asarray([x, y, 0.0]), "qvel": jnp.zeros(3), "velocity": jnp.zeros(2)})
  step = jax.jit(env.step)
  xs = [x]
  for _ in range(steps):
    s = step(s, jnp.asarray([1.0, 0.0]))
    xs.append(float(s.info["pose"][0]))
    assert float(s.metrics["collision"]) == 0.0 and float(s.metrics["physics_nonfinite"]) == 0.0
  d = np.diff(xs)
  # full speed, steady (the actuator's time constant, 17 kg / 400 N s/m = 0.04 s, is most of a 0.05 s step)
  np.testing.assert_allclose(d[-2:], period * 1.0, rtol=0.02)
  assert 0.0 < d[0] < 0.5 * period * 1.01  # the first step accelerates towards 0.5 m/s
  assert abs(float(s.info["pose"][1]) - y) < 0.02 * steps * period  # straight ahead
