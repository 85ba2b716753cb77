"""The high-fidelity tier's motion: a Jackal-sized wheeled base moved by MJX physics (`mjx.step`).

The paper's Gazebo agent is a Clearpath Jackal driven by a Twist (v, w). Here
the base is a box body (0.508 x 0.430 x 0.250 m, 17 kg, MuJoCo's inertia for a
solid box) on three joints, slide x, slide y and hinge z, each driven by a
velocity actuator (force-limited, so it cannot push through anything). Per
control step of `control_dt` seconds:

1. the action (accelerations) updates the normalized velocity as in the
   paper's movement scheme (`eden_jax.envs.motion.update_velocity`); the Twist
   is (v_max v, w_max w) in m/s and rad/s, so |v| <= 1 m/s, |w| <= pi/4 rad/s;
   where the unclipped velocity left [-1, 1] it was clipped, and
   ``metrics['twist_clipped']`` counts that step;
2. `substeps` physics steps of `control_dt / substeps` seconds, each turning the
   body-frame Twist into world-frame joint velocity targets at the current
   heading (the base is non-holonomic: no sideways command);
3. contacts between the chassis and the walls or objects are resolved by MJX
   (the base stops at or slides along a wall; it never teleports); a contact
   with penetration in any substep counts as a collision and costs r_c.

The velocity sensor reads the simulated base (body-frame forward speed and yaw
rate, normalized by v_max and w_max), with Gaussian odometry noise of std
`odometry_noise`. A state that goes non-finite (an unstable physics setting)
is not let into the batch: the step keeps the previous pose, ends the episode
as a truncation, and sets ``metrics['physics_nonfinite']``.

Episodes, rewards, sensors and the auto-reset are the kinematic tier's
(`eden_jax.envs.nav_env`); only `move` (the motion inside `transition`), the
start state and `velocity_reading` differ. The scene's agent sphere and mocap body are replaced by the
robot; its camera and LiDAR heights are kept.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from eden_jax.envs import motion
from eden_jax.envs.nav_env import EnvConfig, NavEnv
from eden_jax.scenes import GROUP_OBSTACLE, Scene, geometry

ROBOT_BODY, CHASSIS = "robot", "chassis"


# Simulated seconds per env step in the office scenes, both tiers, unless a run's control-period says otherwise:
# the paper's training section ("a step size of 0.05 sim_seconds"); its movement-scheme appendix reads one second.
DEFAULT_CONTROL_PERIOD = 0.05


@dataclasses.dataclass(frozen=True)
class RobotConfig:
  """The simulated base (defaults: a Clearpath Jackal's size, mass and speed limits)."""

  length: float = 0.508
  """Chassis length along its forward axis (m)."""
  width: float = 0.430
  """Chassis width (m)."""
  height: float = 0.250
  """Chassis height (m)."""
  mass: float = 17.0
  """kg."""
  v_max: float = 1.0
  """Linear speed at normalized |v| = 1 (m/s)."""
  w_max: float = math.pi / 4
  """Yaw rate at normalized |w| = 1 (rad/s)."""
  control_dt: float = DEFAULT_CONTROL_PERIOD
  """Simulated seconds per env step."""
  substeps: int = 5
  """Physics steps per env step (timestep = control_dt / substeps)."""
  kv_linear: float = 400.0
  """Velocity-actuator gain of the slide joints (N per m/s)."""
  kv_angular: float = 60.0
  """... of the hinge (N m per rad/s)."""
  force_limit: float = 400.0
  """Largest actuator force (N) on each slide joint."""
  torque_limit: float = 60.0
  """Largest actuator torque (N m) on the hinge."""
  odometry_noise: float = 0.0
  """Std of Gaussian noise on the normalized velocity reading."""
  solver_iterations: int = 8
  """Constraint-solver iterations per physics step (MuJoCo's default 100 is far more than a base on a floor
  against walls needs; 8 halves the step's cost on the CPU)."""
  broadphase: bool = True
  """Let MJX test only the chassis's nearest obstacles each physics step (its `max_geom_pairs`, set to
  `collision_bound`: exact, see there) instead of every obstacle of the scene."""

  @property
  def radius(self) -> float:
    """Circumscribed radius of the chassis footprint (m): the clearance of a collision-free start."""
    return 0.5 * math.hypot(self.length, self.width)


def _check(robot: RobotConfig) -> None:
  if robot.substeps < 1 or robot.control_dt <= 0 or robot.solver_iterations < 1:
    raise ValueError(f"physics needs substeps >= 1, control_dt > 0 and solver_iterations >= 1, got "
                     f"{robot.substeps}, {robot.control_dt}, {robot.solver_iterations}")


def _add_robot(spec: mujoco.MjSpec, robot: RobotConfig, camera_height: float, lidar_height: float, fovy: float):
  """Add the jointed, actuated base (its camera and LiDAR site at the given heights) and the solver settings."""
  spec.option.timestep = robot.control_dt / robot.substeps
  spec.option.iterations = robot.solver_iterations
  spec.option.ls_iterations = robot.solver_iterations
  z = robot.height / 2
  body = spec.worldbody.add_body(name=ROBOT_BODY, pos=[0.0, 0.0, z])
  for name, kind, axis in (("x", mujoco.mjtJoint.mjJNT_SLIDE, [1, 0, 0]), ("y", mujoco.mjtJoint.mjJNT_SLIDE, [0, 1, 0]),
                           ("yaw", mujoco.mjtJoint.mjJNT_HINGE, [0, 0, 1])):
    body.add_joint(name=name, type=kind, axis=axis)
  body.add_geom(name=CHASSIS, type=mujoco.mjtGeom.mjGEOM_BOX, size=[robot.length / 2, robot.width / 2, z],
                mass=robot.mass, rgba=[0.9, 0.7, 0.1, 1.0], contype=1, conaffinity=0)
  quat = np.zeros(4)  # the camera looks along the body's +x, image up along +z (MJCF xyaxes="0 -1 0 0 0 1")
  mujoco.mju_mat2Quat(quat, np.array([[0, 0, -1], [-1, 0, 0], [0, 1, 0]], np.float64).ravel())
  body.add_camera(name="eye", pos=[0, 0, camera_height - z], quat=quat, fovy=math.degrees(fovy))
  body.add_site(name="lidar", pos=[0, 0, lidar_height - z], size=[0.02, 0.02, 0.02])
  for joint, kv, limit in (("x", robot.kv_linear, robot.force_limit), ("y", robot.kv_linear, robot.force_limit),
                           ("yaw", robot.kv_angular, robot.torque_limit)):
    act = spec.add_actuator(name=f"v_{joint}", target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT)
    act.set_to_velocity(kv=kv)
    act.forcelimited = True
    act.forcerange = [-limit, limit]


def robot_model(scene: Scene, robot: RobotConfig) -> mujoco.MjModel:
  """The scene's MJCF with its mocap agent replaced by the jointed, actuated base."""
  _check(robot)
  spec = mujoco.MjSpec.from_file(str(scene.mjcf_path))
  spec.delete(spec.body(scene.model.body(scene.agent_body).name))
  _add_robot(spec, robot, scene.camera_height, scene.lidar_height, scene.fovy)
  model = spec.compile()
  obstacles = model.geom_group == GROUP_OBSTACLE
  if not np.all(model.geom_conaffinity[obstacles] & 1):
    raise ValueError(f"scene {scene.name}: obstacle geoms must have conaffinity 1 to stop the robot")
  if robot.broadphase:
    bound = collision_bound(model)
    if bound < int(np.sum(model.geom_conaffinity & 1)):
      spec.add_numeric(name="max_geom_pairs", data=[float(bound)])
      model = spec.compile()
  return model


WALL_GEOM = "wall_{}"  # the walls of `layout_model`, one box geom per slot of a layout's wall table


def layout_model(max_walls: int, robot: RobotConfig, wall_height: float, camera_height: float, fovy: float):
  """A model of the base on a floor with `max_walls` box walls (`WALL_GEOM`), to be placed per env: MJX compiles
  one model, but its geom_pos, geom_size and geom_rbound are arrays that `place_walls` replaces per env under vmap
  (the contact pairs, chassis x wall, are fixed by the model; a wall moved under the floor meets nothing)."""
  _check(robot)
  spec = mujoco.MjSpec()
  spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[50, 50, 0.1], contype=0,
                          conaffinity=0)
  for i in range(max_walls):
    spec.worldbody.add_geom(name=WALL_GEOM.format(i), type=mujoco.mjtGeom.mjGEOM_BOX, group=GROUP_OBSTACLE,
                            size=[1.0, 1.0, wall_height / 2], pos=[0.0, 0.0, _BURIED], contype=0, conaffinity=1)
  _add_robot(spec, robot, camera_height, camera_height, fovy)
  return spec.compile()


_BURIED = -100.0  # the height of a wall slot a layout leaves empty: far below the floor, out of every contact


def place_walls(pm, wall_ids: np.ndarray, walls: jax.Array, mask: jax.Array, wall_height: float):
  """The MJX model `pm` of `layout_model` with its walls at a layout's boxes (centre x, y, half sizes x, y; (W, 4))
  and the slots `mask` leaves empty buried under the floor."""
  h = wall_height / 2
  pos = jnp.concatenate([walls[:, :2], jnp.where(mask, h, _BURIED)[:, None]], -1)
  size = jnp.concatenate([walls[:, 2:], jnp.full((walls.shape[0], 1), h)], -1)
  return pm.replace(geom_pos=pm.geom_pos.at[wall_ids].set(pos), geom_size=pm.geom_size.at[wall_ids].set(size),
                    geom_rbound=pm.geom_rbound.at[wall_ids].set(jnp.linalg.norm(size, axis=-1)))


def collision_bound(model: mujoco.MjModel, step: float = 0.05) -> int:
  """The most obstacle geoms whose bounding spheres overlap the chassis's at any chassis position.

  MJX's broadphase (`max_geom_pairs` = K) tests, each physics step, the K pairs whose bounding spheres are
  closest (centre distance minus both radii); a pair in contact has overlapping spheres (distance <= 0), so
  with K at least the number of overlapping pairs no contact is ever dropped and the physics is unchanged.
  That number is counted here on a `step` grid of chassis centres over the obstacles' extent (at the
  chassis's fixed height; the grid's offset from any point, at most step / sqrt(2), is added to the radii),
  so the bound holds wherever the robot is."""
  chassis = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, CHASSIS)
  data = mujoco.MjData(model)
  mujoco.mj_kinematics(model, data)
  others = np.flatnonzero((model.geom_conaffinity & model.geom_contype[chassis]) != 0)
  others = others[others != chassis]
  if others.size == 0:
    return 1
  centre, radius = data.geom_xpos[others], model.geom_rbound[others]
  reach = model.geom_rbound[chassis] + step / math.sqrt(2.0)
  lo, hi = centre[:, :2].min(0) - 1.0, centre[:, :2].max(0) + 1.0
  xs, ys = np.arange(lo[0], hi[0] + step, step), np.arange(lo[1], hi[1] + step, step)
  z = data.geom_xpos[chassis, 2]
  most = 0
  for x in xs:  # one grid column at a time keeps the memory small
    p = np.stack([np.full_like(ys, x), ys, np.full_like(ys, z)], -1)
    dist = np.linalg.norm(p[:, None, :] - centre[None], axis=-1) - radius[None] - reach
    most = max(most, int((dist <= 0).sum(1).max()))
  return max(most, 1)


class PhysicsNavEnv(NavEnv):
  """`NavEnv` with the agent moved by MJX physics instead of kinematic arcs (module docstring)."""

  def __init__(self, scene: Scene, config: EnvConfig = EnvConfig(), robot: RobotConfig = RobotConfig()):
    super().__init__(scene, config)
    self.robot = robot
    self.model = robot_model(scene, robot)
    self._pm = mjx.put_model(self.model)
    self._pd = mjx.make_data(self._pm)
    self._chassis = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, CHASSIS)
    self._spawn = geometry.free_cells(scene, config.spawn_resolution, radius=robot.radius)

  def start_state(self, rng: jax.Array):
    state = super().start_state(rng)
    info = {**state.info, "qvel": jnp.zeros(3)}
    metrics = {**state.metrics, "twist_clipped": jnp.zeros(()), "physics_nonfinite": jnp.zeros(())}
    return state.replace(info=info, metrics=metrics)

  def simulate(self, pose: jax.Array, qvel: jax.Array, twist: jax.Array):
    """One control step of physics from `pose` (x, y, yaw) and joint velocities `qvel` under the Twist (v, w) in
    m/s and rad/s: (pose, qvel, collided)."""
    return simulate(self._pm, self._pd, self._chassis, self.robot.substeps, pose, qvel, twist)

  def move(self, info: dict, action: jax.Array):
    """The physics step under the Twist of the updated velocity (see `NavEnv.move` for what it returns)."""
    return drive(self._pm, self._pd, self._chassis, self.robot, (self.config.beta_v, self.config.beta_w), info,
                 action)

  def velocity_reading(self, info: dict, key: jax.Array) -> jax.Array:
    """The simulated base's normalized (v, w), with odometry noise."""
    vel = info["measured_velocity"]
    if self.robot.odometry_noise > 0:
      vel = vel + self.robot.odometry_noise * jax.random.normal(jax.random.fold_in(key, 2), (2,))
    return vel


def simulate(pm, pd, chassis: int, substeps: int, pose: jax.Array, qvel: jax.Array, twist: jax.Array):
  """`substeps` physics steps of model `pm` (data template `pd`) from `pose` (x, y, yaw) and joint velocities `qvel`
  under the Twist (v, w) in m/s and rad/s: (pose, qvel, whether the chassis geom touched anything)."""
  d = pd.replace(qpos=pose, qvel=qvel)

  def substep(carry, _):
    d, hit = carry
    yaw = d.qpos[2]
    d = d.replace(ctrl=jnp.stack([twist[0] * jnp.cos(yaw), twist[0] * jnp.sin(yaw), twist[1]]))
    d = mjx.step(pm, d)
    contact = d._impl.contact
    touching = (contact.dist < 0) & ((contact.geom[:, 0] == chassis) | (contact.geom[:, 1] == chassis))
    return (d, hit | jnp.any(touching)), None

  (d, hit), _ = jax.lax.scan(substep, (d, jnp.zeros((), bool)), None, length=substeps)
  return d.qpos, d.qvel, hit


def drive(pm, pd, chassis: int, robot: RobotConfig, betas, info: dict, action: jax.Array):
  """One env step of the base: the paper's velocity update, then `simulate` under its Twist. (new pose, velocity,
  collided, finite, info updates {qvel, measured_velocity}, metrics {twist_clipped, physics_nonfinite}); a
  non-finite state keeps the pose (`NavEnv.move`'s contract)."""
  pose = info["pose"]
  raw = info["velocity"] + jnp.asarray(betas) * action
  vel = motion.update_velocity(info["velocity"], action, betas)
  limits = jnp.asarray((robot.v_max, robot.w_max))
  qpos, qvel, collided = simulate(pm, pd, chassis, robot.substeps, pose, info["qvel"], vel * limits)
  ok = jnp.all(jnp.isfinite(qpos)) & jnp.all(jnp.isfinite(qvel))
  new_pose = jnp.where(ok, qpos.at[2].set((qpos[2] + jnp.pi) % (2 * jnp.pi) - jnp.pi), pose)
  qvel = jnp.where(ok, qvel, 0.0)
  yaw = new_pose[2]
  measured = jnp.stack([qvel[0] * jnp.cos(yaw) + qvel[1] * jnp.sin(yaw), qvel[2]]) / limits
  f = lambda b: b.astype(jnp.float32)
  metrics = {"twist_clipped": f(jnp.any(jnp.abs(raw) > 1.0)), "physics_nonfinite": f(~ok)}
  return new_pose, vel, collided & ok, ok, {"qvel": qvel, "measured_velocity": measured}, metrics
