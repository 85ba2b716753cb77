"""Navigation on a floorplan drawn per episode (`eden_jax.scenes.procedural`): the kinematic tier, with the goal
given in the observation.

Every reset draws a new `Layout` (arena, walls with doors, start, goal) from the env's key and keeps it in
``info["layout"]``; the episode rules are `NavEnv`'s (the paper's motion scheme, a move into a wall rejected at
r_c, r_s every step, r_g at the goal, truncation at `max_steps`), with the walls as arrays instead of a MuJoCo
model: collision is the agent's disc against the wall boxes (`procedural.wall_distance`), and LiDAR the slab test
of the boxes in the plane (walls are full height). The observation is the modality's, followed by the goal's:

* grid: grid code (72) + head direction (2) + velocity (2) + the goal's grid code (72: the same cells at the goal);
* position: the agent's position encoding (4) + velocity (2) + the goal's (4), both over the layout's arena;
* detector: the paper's ideal goal detector (2: the goal's image x as sin and cos, zeros while the goal is out of
  the field of view or behind a wall) + velocity (2): the goal is given only by sight, as in the fixed scenes;
* image: {"image": the egocentric RGB camera (uint8 [S, S, 3]), "vector": velocity (2)}, the goal again given by
  sight: a blue cube on the floor, as in the fixed scenes. The camera (`eden_jax.envs.camera.Caster`) renders the
  layout's walls (`procedural.WALL_HEIGHT` high), its tags (the fixed scenes' palette, by slot) and the goal cube
  (`boxes`).

`make_procedural_env` wraps it in `AutoReset`, which draws the next episode's layout (in a batch, only for the
envs whose episode ended: `COSTLY_START`, `AutoReset.step_batch`). With `extra_sensors`
("landmarks", "velocity") info["sensors"] holds the online encoder's inputs: the tag features on the layout
(`tags`; its tags: `procedural.place_tags`) and the velocity reading; `obs_sensors` and `sensors.size` give the
reader the observation's layout, as NavEnv's do. `ProceduralPhysicsNavEnv` is the physics tier: the office tier's
Jackal base moved by MJX among each env's own walls.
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
from eden_jax.config_checks import ConfigError
from eden_jax.envs import motion, physics, raycast
from eden_jax.envs.camera import Boxes, Caster
from eden_jax.envs.nav_env import ObservationLayout
from eden_jax.envs.sensors import (_NEAR, _OCCLUSION_EPS, POSITION_ENCODINGS, encode_detection, encode_position,
                                   encode_tag)
from eden_jax.envs.wrappers import AutoReset
from eden_jax.scenes import procedural

MODALITIES = ("grid", "position", "detector", "image")
EXTRA_SENSORS = ("landmarks", "velocity")  # what info["sensors"] can hold: the online encoder's inputs
WALL_RGB, GOAL_RGB = (0.75, 0.72, 0.65), (0.1, 0.2, 0.9)  # the fixed scenes' wall and goal materials


@dataclasses.dataclass(frozen=True)
class ProceduralConfig:
  """Settings of the env on procedural layouts (defaults: the MiniWorld tier's)."""

  layout: procedural.LayoutOptions = procedural.LayoutOptions()
  modality: str = "grid"
  lidar: bool = False
  max_steps: int = 400
  beta_v: float = 0.5
  beta_w: float = 0.5
  v_max: float = 0.5
  w_max: float = math.pi / 4
  reward_step: float = -0.01
  reward_collision: float = -0.1
  reward_goal: float = 1.0
  goal_time_penalty: float = 0.2
  success_radius: float = 0.6
  progress_reward: float = 0.0
  """Reward per metre the agent comes nearer the goal in a straight line (0: none, the paper's rewards alone): the
  potential-based shaping term c (d(s) - d(s')) of Ng, Harada and Russell (1999), d the straight-line distance to
  the goal, which telescopes over an episode to c (d(start) - d(end)) and so leaves the best policy of the
  undiscounted task unchanged (under PPO's discount, nearly). The observation is unchanged: the policy still reads
  only the grid codes (or positions). The success rate, SPL and bands are measured as without it."""
  position_encoding: str = "appendix"
  lidar_beams: int = 36
  lidar_range: float = 5.0
  fov_deg: float = 60.0
  """The camera's field of view, both axes (the paper's: 60 degrees): the detector's and the tags'."""
  camera_height: float = 0.6
  """Height of the camera (m; the MiniWorld scenes')."""
  image_size: int = 96
  """Side of the square camera image (image modality; the paper's 96)."""
  layout_stream: str = "train"
  """Which layout ids the resets draw (`procedural.draw_layout_id`): train, or held_out for zero-shot tests."""
  extra_sensors: tuple[str, ...] = ()
  """Sensors computed into info["sensors"] besides the observation (of `EXTRA_SENSORS`: the encoder's inputs, the
  tag features as `landmarks` and the velocity reading)."""

  def validate(self) -> None:
    from eden_jax.config_checks import one_of, positive

    self.layout.validate()
    one_of(self, "modality", MODALITIES)
    one_of(self, "position_encoding", POSITION_ENCODINGS)
    one_of(self, "layout_stream", procedural.LAYOUT_STREAMS)
    unknown = sorted(set(self.extra_sensors) - set(EXTRA_SENSORS))
    if unknown:
      raise ConfigError(f"scene procedural has no {', '.join(unknown)} sensor; its extra sensors are "
                        f"{', '.join(EXTRA_SENSORS)}")
    if not (math.isfinite(self.progress_reward) and self.progress_reward >= 0):
      raise ConfigError(f"progress-reward must be a finite number >= 0, got {self.progress_reward}")
    positive(self, "max_steps", "v_max", "w_max", "success_radius", "lidar_beams", "lidar_range", "fov_deg",
             "image_size")
    if not 0.0 < self.camera_height < procedural.WALL_HEIGHT:
      raise ConfigError(f"camera-height {self.camera_height} m must lie between the floor and the walls' top "
                        f"({procedural.WALL_HEIGHT} m)")
    if self.success_radius >= self.layout.min_room_side / 2:
      raise ConfigError(f"success-radius {self.success_radius} m is half a room or more")


class SensorSizes:
  """The size of each of the env's readings, as `Sensors.size` gives them for a fixed scene (the online encoder
  sizes its input and output with it)."""

  def __init__(self, env: "ProceduralNavEnv"):
    cfg, codes = env.config, env.cells.wave_vectors.shape[0]
    self._sizes = {"grid": codes, "head_direction": 2, "velocity": 2, "position": 4, "detector": 2,
                   "lidar": cfg.lidar_beams, "landmarks": cfg.layout.max_tags + 16, "goal_grid": codes,
                   "goal_position": 4, "image": 3 * cfg.image_size ** 2}
    self._image = (cfg.image_size, cfg.image_size, 3)

  def size(self, name: str) -> int:
    return self._sizes[name]

  def shape(self, name: str) -> tuple[int, ...]:
    """Shape of one reading: (size,) for vectors, (height, width, 3) uint8 for the image."""
    return self._image if name == "image" else (self._sizes[name],)


class ProceduralNavEnv(ObservationLayout, Env):
  """brax `Env` on one env (batch with `jax.vmap`); pure, jittable `reset` and `step`."""

  OBS_SENSORS = {"grid": ("grid", "head_direction", "velocity", "goal_grid"),
                 "position": ("position", "velocity", "goal_position"), "detector": ("detector", "velocity"),
                 "image": ("image", "velocity")}
  """The observation's parts, in order, per modality (then the LiDAR's, with lidar)."""

  OBSERVATION_INFO = ("rng", "pose", "measured_velocity", "layout")
  """The info entries the observation is read from (`AutoReset`'s deferred terminal observation)."""

  COSTLY_START = True
  """`start_state` draws a floorplan: `AutoReset.step_batch` draws it only for the envs whose episode ended."""

  def __init__(self, config: ProceduralConfig = ProceduralConfig()):
    config.validate()
    self.config = config
    lay = config.layout
    if lay.scene:  # a fixed scene's own grid cells, as NavEnv's
      from eden_jax.scenes import load_scene

      spacing = load_scene(lay.scene).grid_max_spacing
    else:
      spacing = lay.arena_max / 2
    self.cells = gridcode.make_grid_cells(gridcode.GridCodeConfig(max_spacing=spacing))
    thinnest = lay.wall_thickness
    self._collision_points = max(1, math.ceil(config.v_max / (2 * lay.agent_radius + thinnest - 1e-3)))
    self._beam_angles = 2 * jnp.pi * jnp.arange(config.lidar_beams) / config.lidar_beams
    self.obs_sensors = self.OBS_SENSORS[config.modality] + (("lidar",) if config.lidar else ())
    self.sensors = SensorSizes(self)
    self.caster = Caster(config.image_size, config.image_size, math.radians(config.fov_deg), config.camera_height)
    self._tag_rgb = jnp.asarray(procedural.tag_palette(config.layout.max_tags), jnp.float32)
    self.reads_tags = config.modality == "image" or "landmarks" in config.extra_sensors
    """Whether a sensor reads the layout's tags (the camera, the encoder's tag features): otherwise the state's
    layout carries none (`Layout.without_tags`; on the 2-core CPU a grid step at 4,096 envs took 15.2-17.3 ms with
    them carried, 11.5 ms without), and `drawn_layout` gives them back."""

  # -- brax Env interface --------------------------------------------------------------

  @property
  def action_size(self) -> int:
    return 2

  @property
  def backend(self) -> str:
    return "jax"

  def reset(self, rng: jax.Array) -> State:
    return self.observe(self.start_state(rng))

  def step(self, state: State, action: jax.Array) -> State:
    return self.observe(self.transition(state, action))

  # -- the pieces AutoReset composes -----------------------------------------------------

  def start_state(self, rng: jax.Array) -> State:
    rng, k_layout = jax.random.split(rng)
    layout_id = procedural.draw_layout_id(k_layout, self.config.layout_stream)
    layout = self.drawn_layout(layout_id)
    if not self.reads_tags:
      layout = layout.without_tags()
    zero = jnp.zeros(())
    info = {"pose": layout.start, "velocity": jnp.zeros(2), "measured_velocity": jnp.zeros(2),
            "steps": jnp.zeros((), jnp.int32), "path_length": zero, "start_pose": layout.start,
            "truncation": zero, "rng": rng, "layout": layout, "layout_id": layout_id, "sensors": {}}
    metrics = {"collision": zero, "success": zero, "reward/step": zero, "reward/collision": zero,
               "reward/goal": zero, "reward/progress": zero, "nonfinite_action": zero}
    return State(None, self._zero_obs(), zero, zero, metrics, info)

  def observe(self, state: State) -> State:
    info, extra = state.info, self.config.extra_sensors
    readings = {"landmarks": lambda: self.tags(info["pose"], info["layout"]),
                "velocity": lambda: info["measured_velocity"]}
    return state.replace(obs=self.observation(state), info={**info, "sensors": {n: readings[n]() for n in extra}})

  def observation(self, state: State) -> jax.Array:
    info = state.info
    pose, layout = info["pose"], info["layout"]
    if self.config.modality == "grid":
      parts = [gridcode.grid_code(pose[:2], self.cells), gridcode.head_direction(pose[2]),
               info["measured_velocity"], gridcode.grid_code(layout.goal, self.cells)]
    elif self.config.modality == "position":
      parts = [self.position(pose, layout), info["measured_velocity"],
               self.position(jnp.concatenate([layout.goal, jnp.zeros(1)]), layout)]
    elif self.config.modality == "detector":
      parts = [self.detector(pose, layout), info["measured_velocity"]]
    else:
      parts = [info["measured_velocity"]]
    if self.config.lidar:
      parts.append(self.lidar(pose, layout))
    if self.config.modality == "image":
      return {"image": self.image(pose, layout), "vector": jnp.concatenate(parts)}
    return jnp.concatenate(parts)

  def transition(self, state: State, action: jax.Array) -> State:
    if action.shape != (2,):
      raise ValueError(f"action must have shape (2,) = [linear, angular] acceleration for one env, got "
                       f"{action.shape}; batch envs with jax.vmap")
    cfg, info = self.config, state.info
    finite = jnp.isfinite(action)
    action = jnp.clip(jnp.where(finite, action, 0.0), -1.0, 1.0)
    pose, steps, layout = info["pose"], info["steps"] + 1, info["layout"]
    new_pose, vel, collided, ok, moved, extra = self.move(info, action)
    success = jnp.linalg.norm(new_pose[:2] - layout.goal) <= cfg.success_radius
    truncation = ((steps >= cfg.max_steps) | ~ok) & ~success
    f = lambda b: b.astype(jnp.float32)
    # float32, not a weak type: the state step returns then has reset's types, and a jitted step compiles once
    r_step = jnp.full((), cfg.reward_step, jnp.float32)
    r_col = cfg.reward_collision * f(collided)
    r_goal = f(success) * (cfg.reward_goal - cfg.goal_time_penalty * steps / cfg.max_steps)
    r_progress = cfg.progress_reward * (jnp.linalg.norm(pose[:2] - layout.goal) -
                                        jnp.linalg.norm(new_pose[:2] - layout.goal))
    info = {**info, **moved, "pose": new_pose, "velocity": vel, "steps": steps, "path_length": info["path_length"] + jnp.linalg.norm(new_pose[:2] - pose[:2]),
            "truncation": f(truncation), "rng": jax.random.split(info["rng"])[0]}
    metrics = {**state.metrics, "collision": f(collided), "success": f(success), "reward/step": r_step,
               "reward/collision": r_col, "reward/goal": r_goal, "reward/progress": r_progress,
               "nonfinite_action": f(~jnp.all(finite)), **extra}
    return state.replace(reward=r_step + r_col + r_goal + r_progress, done=f(success | truncation), metrics=metrics,
                         info=info)

  def move(self, info: dict, action: jax.Array):
    """The kinematic tier's step: (new pose, new velocity, collided, finite, info updates, metric updates), as
    `NavEnv.move`: the paper's velocity update and arc, the move rejected (forward speed zeroed) where the agent's
    disc would touch a wall."""
    cfg, pose = self.config, info["pose"]
    vel = motion.update_velocity(info["velocity"], action, (cfg.beta_v, cfg.beta_w))
    collided = self.move_collides(info["layout"], pose, vel)
    new_pose = jnp.where(collided, pose, motion.arc_move(pose, vel[0] * cfg.v_max, vel[1] * cfg.w_max))
    vel = vel.at[0].set(jnp.where(collided, 0.0, vel[0]))
    return new_pose, vel, collided, jnp.ones((), bool), {"measured_velocity": jnp.where(collided, 0.0, vel)}, {}

  # -- what the evaluation measures against ----------------------------------------------------------------

  def drawn_layout(self, layout_id: jax.Array) -> procedural.Layout:
    """The whole layout of `layout_id`, tags included (the state's may carry none: `reads_tags`)."""
    return procedural.layout_for_id(layout_id, self.config.layout)

  def with_layout_stream(self, stream: str) -> "ProceduralNavEnv":
    """This env drawing its layouts from `stream` (train | held_out)."""
    return ProceduralNavEnv(dataclasses.replace(self.config, layout_stream=stream))

  def references(self, state: State) -> dict:
    """Per episode (one env's reset state): the shortest path length from the start into the goal disc on the
    layout's occupancy grid (`procedural.path_lengths`), and the paper's normalized-steps denominator, the sum of
    the L1 distances from the start to the layout's door centres (to the goal where it has no door)."""
    layout, start = state.info["layout"], state.info["start_pose"][:2]
    shortest = procedural.path_length_from(layout, self.config.layout, start, goal_radius=self.config.success_radius)
    centres = (layout.doors[:, :2] + layout.doors[:, 2:]) / 2
    doors_l1 = jnp.sum(jnp.where(layout.door_mask, jnp.abs(start - centres).sum(-1), 0.0))
    l1 = jnp.where(jnp.any(layout.door_mask), doors_l1, jnp.abs(start - layout.goal).sum())
    return {"shortest_path": shortest, "normalizer_l1": l1}

  # -- sensors and collision ------------------------------------------------------------

  def position(self, pose: jax.Array, layout: procedural.Layout) -> jax.Array:
    """The position baseline's 4 numbers over the layout's arena (`Sensors.position`'s two readings)."""
    lo = layout.arena[:2]
    return encode_position(pose, lo, layout.arena[2:] - lo, self.config.position_encoding)

  def detector(self, pose: jax.Array, layout: procedural.Layout) -> jax.Array:
    """The ideal goal detector (`Sensors.detector`, without misses or noise) on the layout: the goal's centre is
    detected when it lies in front, within the horizontal field of view and no wall stands between (walls are full
    height, so the planar ray decides); its normalized image x is u = x_right / (z_forward tan(fov / 2))."""
    d = layout.goal - pose[:2]
    c, s = jnp.cos(pose[2]), jnp.sin(pose[2])
    forward, right = d[0] * c + d[1] * s, d[0] * s - d[1] * c
    u = right / (jnp.maximum(forward, _NEAR) * math.tan(math.radians(self.config.fov_deg) / 2))
    dist = jnp.linalg.norm(d)
    hit = self.ray_distance(layout, pose[:2], jnp.arctan2(d[1], d[0])[None])[0]
    seen = (forward > _NEAR) & (jnp.abs(u) <= 1.0) & (hit > dist - _OCCLUSION_EPS)
    return encode_detection(u, seen)

  def tags(self, pose: jax.Array, layout: procedural.Layout) -> jax.Array:
    """The encoder's tag features (max_tags + 16,) on the layout, as `Sensors.tags` computes them in a fixed
    scene: of the tags in view (in front, the centre inside the image, facing the camera, no wall between), the one
    nearest the image centre, as its id's one-hot (its slot) and its corners TL, TR, BR, BL in normalized image
    coordinates c clipped to [-1, 1], encoded [sin(pi c / 2) (8), cos(pi c / 2) (8)]; zeros when none is seen."""
    tan = math.tan(math.radians(self.config.fov_deg) / 2)
    c, s = jnp.cos(pose[2]), jnp.sin(pose[2])
    cam = jnp.stack([pose[0], pose[1], jnp.asarray(self.config.camera_height, pose.dtype)])
    forward, right = jnp.stack([c, s, 0.0 * c]), jnp.stack([s, -c, 0.0 * c])

    def project(points):
      d = points - cam
      zc = d @ forward
      return jnp.stack([d @ right, d[..., 2]], -1) / (jnp.maximum(zc, _NEAR)[..., None] * tan), zc

    centres = jnp.mean(layout.tag_corners, axis=1)  # [T, 3]
    uv, zc = project(centres)
    d = centres[:, :2] - pose[:2]
    dist = jnp.linalg.norm(d, axis=-1)
    hit = self.ray_distance(layout, pose[:2], jnp.arctan2(d[:, 1], d[:, 0]))
    vis = layout.tag_mask & (zc > _NEAR) & jnp.all(jnp.abs(uv) <= 1.0, axis=-1)
    vis &= jnp.sum(layout.tag_normals * (cam - centres), axis=-1) > 0.0
    vis &= hit > dist - _OCCLUSION_EPS
    return encode_tag(vis, uv, lambda i: project(layout.tag_corners[i])[0])

  def boxes(self, layout: procedural.Layout) -> Boxes:
    """The camera's scene of a layout: its walls (the fixed scenes' wall colour, `procedural.WALL_HEIGHT` high),
    its tags (0.5 m squares 0.01 m deep on their faces, coloured by slot) and the goal cube, as one padded table."""
    W, T = layout.walls.shape[0], layout.tag_mask.shape[0]
    normal = layout.tag_normals[:, :2]
    centres = jnp.mean(layout.tag_corners, axis=1)[:, :2] - normal * (procedural.TAG_OFFSET / 2)
    across = jnp.abs(normal)  # a tag is TAG_SIZE wide along its face and TAG_OFFSET deep across it
    tag_half = procedural.TAG_SIZE / 2 * (1.0 - across) + procedural.TAG_OFFSET / 2 * across
    g = procedural.GOAL_SIZE / 2
    ones = lambda n, v: jnp.full((n,), v, jnp.float32)
    return Boxes(
        centre=jnp.concatenate([layout.walls[:, :2], centres, layout.goal[None]]),
        yaw=jnp.zeros(W + T + 1),
        half=jnp.concatenate([layout.walls[:, 2:], tag_half, jnp.full((1, 2), g)]),
        zlo=jnp.concatenate([ones(W, 0.0), ones(T, procedural.TAG_HEIGHT - procedural.TAG_SIZE / 2), ones(1, 0.0)]),
        zhi=jnp.concatenate([ones(W, procedural.WALL_HEIGHT), ones(T, procedural.TAG_HEIGHT + procedural.TAG_SIZE / 2),
                             ones(1, 2 * g)]),
        rgb=jnp.concatenate([jnp.broadcast_to(jnp.asarray(WALL_RGB), (W, 3)), self._tag_rgb,
                             jnp.asarray(GOAL_RGB)[None]]),
        mask=jnp.concatenate([layout.wall_mask, layout.tag_mask, jnp.ones(1, bool)]))

  def image(self, pose: jax.Array, layout: procedural.Layout) -> jax.Array:
    """uint8 RGB image (S, S, 3) of the egocentric camera on the layout (`boxes`)."""
    return self.caster.render(pose, self.boxes(layout))

  def ray_distance(self, layout: procedural.Layout, origin: jax.Array, angles: jax.Array) -> jax.Array:
    """(N,) distance from `origin` (2,) along each angle to the nearest wall box (the slab test in the plane;
    inf where none is hit)."""
    d = jnp.stack([jnp.cos(angles), jnp.sin(angles)], axis=-1)[:, None]  # [N, 1, 2]
    t = raycast.slab_distance(origin - layout.walls[:, :2], d, layout.walls[:, 2:], jnp.abs(d) < 1e-12)  # [N, W]
    return jnp.min(jnp.where(layout.wall_mask, t, jnp.inf), axis=-1)

  def lidar(self, pose: jax.Array, layout: procedural.Layout) -> jax.Array:
    """(beams,) distances clipped at `lidar_range` and divided by it, beam 0 straight ahead, counter-clockwise."""
    dist = self.ray_distance(layout, pose[:2], pose[2] + self._beam_angles)
    return jnp.minimum(dist, self.config.lidar_range) / self.config.lidar_range

  def move_collides(self, layout: procedural.Layout, pose: jax.Array, vel: jax.Array) -> jax.Array:
    """Whether the agent's disc touches a wall at the end of the move or at evenly spaced points of its arc."""
    n, cfg = self._collision_points, self.config
    frac = jnp.arange(1, n + 1, dtype=jnp.float32) / n
    pts = jax.vmap(lambda s: motion.arc_move(pose, s * vel[0] * cfg.v_max, s * vel[1] * cfg.w_max))(frac)
    return jnp.any(procedural.wall_distance(layout, pts[:, :2]) < cfg.layout.agent_radius)


def check_robot_fits(layout: procedural.LayoutOptions, robot) -> None:
  """ConfigError where the layouts' start clearance does not clear the robot (`physics.RobotConfig`): a start
  closer to a wall than its radius would begin in contact."""
  if robot.radius + 0.01 > layout.goal_clearance:
    raise ConfigError(f"layout-goal-clearance {layout.goal_clearance} m must exceed the robot's radius "
                      f"{robot.radius:.3f} m on the physics tier: a start closer to a wall would begin in contact")


class ProceduralPhysicsNavEnv(ProceduralNavEnv):
  """The physics tier on procedural layouts: the office tier's Jackal base (`physics.RobotConfig`) moved by MJX
  physics among the walls of each env's own layout. MJX compiles one model (`physics.layout_model`: the base and
  `max_walls` box walls), and every physics step reads it with the env's layout's walls placed into its geom
  arrays (`physics.place_walls`), so that under vmap each env simulates its own floorplan. Everything else (the
  sensors, the rewards, the goal) is `ProceduralNavEnv`'s; the Twist is the robot's (v_max m/s, w_max rad/s) held
  for its control period, and a move that would go non-finite keeps the pose and truncates the episode."""

  def __init__(self, config: ProceduralConfig = ProceduralConfig(), robot=None):
    super().__init__(config)
    self.robot = robot or physics.RobotConfig()
    check_robot_fits(config.layout, self.robot)
    self.model = physics.layout_model(config.layout.max_walls, self.robot, procedural.WALL_HEIGHT,
                                      config.camera_height, math.radians(config.fov_deg))
    self._pm = mjx.put_model(self.model)
    self._pd = mjx.make_data(self._pm)
    self._chassis = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, physics.CHASSIS)
    self._wall_ids = np.asarray([mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, physics.WALL_GEOM.format(i))
                                 for i in range(config.layout.max_walls)])

  def with_layout_stream(self, stream: str) -> "ProceduralPhysicsNavEnv":
    """This env (the same robot, the physics tier) drawing its layouts from `stream` (train | held_out)."""
    return ProceduralPhysicsNavEnv(dataclasses.replace(self.config, layout_stream=stream), self.robot)

  def start_state(self, rng: jax.Array) -> State:
    state = super().start_state(rng)
    metrics = {**state.metrics, "twist_clipped": jnp.zeros(()), "physics_nonfinite": jnp.zeros(())}
    return state.replace(info={**state.info, "qvel": jnp.zeros(3)}, metrics=metrics)

  def move(self, info: dict, action: jax.Array):
    layout = info["layout"]
    pm = physics.place_walls(self._pm, self._wall_ids, layout.walls, layout.wall_mask, procedural.WALL_HEIGHT)
    return physics.drive(pm, self._pd, self._chassis, self.robot, (self.config.beta_v, self.config.beta_w), info,
                         action)


def make_procedural_env(config: ProceduralConfig = ProceduralConfig(), auto_reset: bool = True, physics=None):
  """The env on procedural layouts, auto-resetting onto a new layout after every episode (unbatched); `physics`
  (a `physics.RobotConfig`): the physics tier."""
  env = ProceduralNavEnv(config) if physics is None else ProceduralPhysicsNavEnv(config, physics)
  return AutoReset(env) if auto_reset else env
