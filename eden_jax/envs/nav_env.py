"""The goal-reaching navigation env (MiniWorld tier): kinematic arc motion, MJX collision.

One env per call, batched by `jax.vmap`; `reset` and `step` are pure and
jittable. Episode rules (paper, docs/design.md):

* action = [linear, angular] acceleration, clipped to [-1, 1]; a non-finite
  entry counts as 0 and is reported in ``metrics['nonfinite_action']``;
* velocity and arc update of `eden_jax.envs.motion`;
* a move whose end pose (or any of the intermediate points checked along the
  arc) puts the agent's sphere into an obstacle, according to
  `mjx.collision`, is rejected: the pose stays, the linear velocity becomes 0,
  and the step costs r_c;
* the velocity sensor reads the motion that happened (odometry): the normalized
  (v, w) of the step's arc, (0, 0) after a rejected move (whose commanded turn
  did not happen either), so that integrating the readings retraces the poses;
* reward = r_s every step + r_c on a collision + r_g = 1 - 0.2 steps / max_steps
  on success, where `steps` counts this step (the first step is step 1);
* success (the agent centre within `success_radius` of the goal centre)
  terminates; reaching `max_steps` without success truncates. `done` is
  either; ``info['truncation']`` tells truncation apart, as in brax.

This env does not reset itself: wrap it in `AutoReset` (`make_env` does).
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from brax.envs.base import Env, State
from mujoco import mjx

from eden_jax import gridcode
from eden_jax.envs import motion
from eden_jax.envs.sensors import SENSOR_NAMES, SensorConfig, Sensors
from eden_jax.scenes import Scene, geometry

MODALITIES = {
    "grid": ("grid", "head_direction", "velocity"),
    "position": ("position", "velocity"),
    "detector": ("detector", "velocity"),
    "landmarks": ("landmarks", "velocity"),
    "image": ("image", "velocity"),
}
IMAGE_MODALITIES = ("image",)  # their obs is {"image": uint8 [H, W, 3], "vector": float32 [...]}


@dataclasses.dataclass(frozen=True)
class EnvConfig:
  """Settings of one navigation env (defaults: the paper's MiniWorld tier)."""

  modality: str = "grid"
  """Observation: grid | position | detector | landmarks | image (see MODALITIES)."""
  lidar: bool = False
  """Append the LiDAR ranges to the observation."""
  extra_sensors: tuple[str, ...] = ()
  """Sensors also computed every step and put in info['sensors'] (e.g. for encoder targets)."""
  max_steps: int | None = None
  """Steps before truncation; None: the scene's (400 in MiniWorld, 1,000 in the office scenes)."""
  beta_v: float = 0.5
  """Smoothing of linear acceleration into velocity."""
  beta_w: float = 0.5
  """Smoothing of angular acceleration into velocity."""
  v_max: float | None = None
  """Linear speed at |v| = 1 (m per step); None: the scene's (0.5 in MiniWorld)."""
  w_max: float | None = None
  """Angular speed at |w| = 1 (rad per step); None: the scene's (pi / 4)."""
  reward_step: float = -0.01
  """r_s, every step."""
  reward_collision: float = -0.1
  """r_c, on a rejected move."""
  reward_goal: float = 1.0
  """Goal reward before the time penalty."""
  goal_time_penalty: float = 0.2
  """r_g = reward_goal - goal_time_penalty * steps / max_steps."""
  spawn_resolution: float = 0.05
  """Cell size (m) of the table of collision-free starts."""
  grid: gridcode.GridCodeConfig | None = None
  """Grid-cell layout; None: the default with the scene's largest spacing."""
  sensors: SensorConfig = SensorConfig()
  """LiDAR and detector settings."""


class ObservationLayout:
  """The observation's layout from an env's `obs_sensors` (names, in order) and `sensors` (`size`, `shape`):
  shared by `NavEnv` and the procedural env."""

  @property
  def vector_sensors(self) -> tuple[str, ...]:
    """The observation's sensors that are vectors (all of them but the image)."""
    return tuple(n for n in self.obs_sensors if n != "image")

  @property
  def observation_size(self):
    """Size of the observation vector; for an image modality {"image": (H, W, 3), "vector": size}."""
    vec = sum(self.sensors.size(n) for n in self.vector_sensors)
    if "image" in self.obs_sensors:
      return {"image": self.sensors.shape("image"), "vector": vec}
    return vec

  def _zero_obs(self):
    size = self.observation_size
    if isinstance(size, dict):
      return {"image": jnp.zeros(size["image"], jnp.uint8), "vector": jnp.zeros(size["vector"])}
    return jnp.zeros(size)


class NavEnv(ObservationLayout, Env):
  """Navigation in one scene; brax `Env` interface on a single (unbatched) env."""

  def __init__(self, scene: Scene, config: EnvConfig = EnvConfig()):
    if config.modality not in MODALITIES:
      raise ValueError(f"unknown modality {config.modality!r}; choose one of {', '.join(MODALITIES)}")
    for name in config.extra_sensors:
      if name not in SENSOR_NAMES:
        raise ValueError(f"unknown sensor {name!r} in extra_sensors; choose from {', '.join(SENSOR_NAMES)}")
    if config.max_steps is not None and config.max_steps < 1:
      raise ValueError(f"max_steps must be >= 1, got {config.max_steps}")
    self.scene = scene
    grid = config.grid or gridcode.GridCodeConfig(max_spacing=scene.grid_max_spacing)
    self.config = dataclasses.replace(
        config,
        v_max=scene.v_max if config.v_max is None else config.v_max,
        w_max=scene.w_max if config.w_max is None else config.w_max,
        max_steps=scene.max_steps if config.max_steps is None else config.max_steps,
        grid=grid,
    )
    self.sensors = Sensors(scene, grid, config.sensors)
    self.obs_sensors = MODALITIES[config.modality] + (("lidar",) if config.lidar else ())
    if "visual" in config.extra_sensors:
      _ = self.sensors.extractor  # an unknown extractor name fails here, not inside the first jitted step

    # Collision: the full scene in MJX; only agent-vs-obstacle pairs are
    # active (contype/conaffinity), and only the agent geom moves.
    mj = scene.model
    data = mujoco.MjData(mj)
    mujoco.mj_kinematics(mj, data)
    self._mx = mjx.put_model(mj)
    self._dx = mjx.put_data(mj, data)
    # Check enough points along each move that no obstacle can be jumped over:
    # consecutive checked spheres must overlap any obstacle they straddle.
    thinnest = min(2 * float(np.min(size)) for _, _, _, size in scene.obstacle_boxes)
    reach = 2 * scene.agent_radius + thinnest - 1e-3
    self._collision_points = max(1, math.ceil(self.config.v_max / reach))
    self._spawn = geometry.free_cells(scene, config.spawn_resolution)

  # -- brax Env interface ----------------------------------------------------------

  def _compose(self, readings: dict):
    vec = jnp.concatenate([readings[n] for n in self.vector_sensors])
    if "image" in self.obs_sensors:
      return {"image": readings["image"], "vector": vec}
    return vec

  @property
  def action_size(self) -> int:
    return 2

  @property
  def backend(self) -> str:
    return "mjx"

  def reset(self, rng: jax.Array) -> State:
    """A fresh episode from a uniformly random collision-free pose."""
    return self.observe(self.start_state(rng))

  def step(self, state: State, action: jax.Array) -> State:
    return self.observe(self.transition(state, action))

  # -- the pieces of reset and step (AutoReset composes them) ------------------------

  def start_state(self, rng: jax.Array) -> State:
    """An episode's first state, with `obs` and info['sensors'] not yet filled in (see `observe`)."""
    rng, k_cell, k_jit, k_th = jax.random.split(rng, 4)
    cell = jax.random.randint(k_cell, (), 0, self._spawn.shape[0])
    half = self.config.spawn_resolution / 2
    xy = jnp.asarray(self._spawn)[cell] + jax.random.uniform(k_jit, (2,), minval=-half, maxval=half)
    theta = jax.random.uniform(k_th, (), minval=-jnp.pi, maxval=jnp.pi)
    pose = jnp.concatenate([xy, theta[None]])
    zero = jnp.zeros(())
    info = {
        "pose": pose,
        "velocity": jnp.zeros(2),
        "measured_velocity": jnp.zeros(2),
        "steps": jnp.zeros((), jnp.int32),
        "path_length": zero,
        "start_pose": pose,
        "truncation": zero,
        "rng": rng,
        "sensors": {},
    }
    metrics = {
        "collision": zero,
        "success": zero,
        "reward/step": zero,
        "reward/collision": zero,
        "reward/goal": zero,
        "nonfinite_action": zero,
    }
    return State(None, self._zero_obs(), zero, zero, metrics, info)

  def observe(self, state: State) -> State:
    """Fills `obs` and info['sensors'] for the state's pose, reading each sensor once."""
    info = state.info
    readings = self._read((*self.obs_sensors, *self.config.extra_sensors), info)
    obs = self._compose(readings)
    return state.replace(obs=obs, info={**info, "sensors": {n: readings[n] for n in self.config.extra_sensors}})

  def observation(self, state: State) -> jax.Array:
    """The observation at the state's pose (what `observe` puts in `obs`), without the extras."""
    readings = self._read(self.obs_sensors, state.info)
    return self._compose(readings)

  def transition(self, state: State, action: jax.Array) -> State:
    """Motion (`move`), reward and episode flags; `obs` is left to `observe`."""
    if action.shape != (2,):
      raise ValueError(
          f"action must have shape (2,) = [linear, angular] acceleration for one env, got {action.shape}; "
          "batch envs with jax.vmap"
      )
    cfg = self.config
    finite = jnp.isfinite(action)
    action = jnp.clip(jnp.where(finite, action, 0.0), -1.0, 1.0)
    info = state.info
    pose, steps = info["pose"], info["steps"] + 1
    new_pose, vel, collided, valid, more_info, more_metrics = self.move(info, action)

    success = (jnp.linalg.norm(new_pose[:2] - self.scene.goal_xy) <= self.scene.success_radius) & valid
    truncation = ((steps >= cfg.max_steps) | ~valid) & ~success
    f = lambda b: b.astype(jnp.float32)
    # float32, not a weak type: the state step returns then has reset's types, and a jitted step compiles once
    r_step = jnp.full((), cfg.reward_step, jnp.float32)
    r_col = cfg.reward_collision * f(collided)
    r_goal = f(success) * (cfg.reward_goal - cfg.goal_time_penalty * steps / cfg.max_steps)

    info = {
        **info,
        **more_info,
        "pose": new_pose,
        "velocity": vel,
        "steps": steps,
        "path_length": info["path_length"] + jnp.linalg.norm(new_pose[:2] - pose[:2]),
        "truncation": f(truncation),
        "rng": jax.random.split(info["rng"])[0],
    }
    metrics = {
        **state.metrics,  # keys a wrapper added at reset stay (brax's wrappers keep every key across steps)
        "collision": f(collided),
        "success": f(success),
        "reward/step": r_step,
        "reward/collision": r_col,
        "reward/goal": r_goal,
        "nonfinite_action": f(~jnp.all(finite)),
        **more_metrics,
    }
    return state.replace(
        reward=r_step + r_col + r_goal,
        done=f(success | truncation),
        metrics=metrics,
        info=info,
    )

  def move(self, info: dict, action: jax.Array):
    """One step of motion under the clipped `action`: (pose, normalized velocity, collided, valid, more info,
    more metrics). Kinematic: the velocity update and arc, a colliding move rejected with its linear velocity
    zeroed; always valid (a tier whose step can fail, the physics one, says where it did)."""
    cfg = self.config
    pose = info["pose"]
    vel = motion.update_velocity(info["velocity"], action, (cfg.beta_v, cfg.beta_w))
    moved = motion.arc_move(pose, vel[0] * cfg.v_max, vel[1] * cfg.w_max)
    collided = self._move_collides(pose, vel)
    new_pose = jnp.where(collided, pose, moved)
    vel = vel.at[0].set(jnp.where(collided, 0.0, vel[0]))
    measured = jnp.where(collided, 0.0, vel)  # the rejected move's turn did not happen either
    return new_pose, vel, collided, jnp.ones((), bool), {"measured_velocity": measured}, {}

  # -- internals ---------------------------------------------------------------------

  def collides(self, xy: jax.Array) -> jax.Array:
    """Whether the agent's sphere centred over `xy` (2,) penetrates an obstacle (MJX collision)."""
    pos = jnp.stack([xy[0], xy[1], jnp.full_like(xy[0], self.scene.agent_radius)])
    d = self._dx.replace(geom_xpos=self._dx.geom_xpos.at[self.scene.agent_geom].set(pos))
    d = mjx.collision(self._mx, d)
    return jnp.any(d._impl.contact.dist < 0)

  def _move_collides(self, pose: jax.Array, vel: jax.Array) -> jax.Array:
    """Collision at the end of the move and at evenly spaced points along its arc."""
    n = self._collision_points
    frac = jnp.arange(1, n + 1, dtype=jnp.float32) / n
    pts = jax.vmap(lambda s: motion.arc_move(pose, s * vel[0] * self.config.v_max, s * vel[1] * self.config.w_max))(frac)
    return jnp.any(jax.vmap(self.collides)(pts[:, :2]))

  OBSERVATION_INFO = ("rng", "pose", "measured_velocity")
  """The info entries that `observation` reads (every sensor is a function of the pose; their noise keys
  come from the rng; the velocity sensor reads `velocity_reading`)."""

  def _read(self, names, info) -> dict:
    """Each sensor of `names` read once, in the order given: a set here would trace the sensors in an order that
    changes with PYTHONHASHSEED, so each process would compile a different program (same numbers, but no hit in
    the persistent compilation cache)."""
    key = jax.random.fold_in(info["rng"], 1)  # sensor noise; the same key for a state's every reading
    return {n: self.sensors.read(n, info["pose"], self.velocity_reading(info, key), key) for n in dict.fromkeys(names)}

  def velocity_reading(self, info: dict, key: jax.Array) -> jax.Array:
    """What the velocity sensor reads: the normalized (v, w) of the motion that happened (module docstring)."""
    return info["measured_velocity"]
