"""`EnvOptions`: the env a training run trains in (its section ``env`` of the run's config), validated here,
and `EnvOptions.make`, the one place that turns it into the env's own settings (`EnvConfig`, `SensorConfig`,
`CameraConfig`, `RobotConfig`), so that training, evaluation, rendering, sweeps and `load_run` build the env a run
was trained in.
"""

from __future__ import annotations

import dataclasses

from eden_jax.config_checks import ConfigError, at_least_zero, one_of, positive
from eden_jax.envs.physics import DEFAULT_CONTROL_PERIOD


@dataclasses.dataclass(frozen=True)
class EnvOptions:
  """The scene, the policy's observation and its sensors, and the motion tier."""

  scene: str = "open_room"
  """Scene name (open_room, complex_room, ...), the path of a scene .json, or procedural: a floorplan drawn per
  episode (the --layout-* options; the grid and position modalities with the goal's code or position in the
  observation, and the detector)."""
  modality: str = "grid"
  """Policy input: grid (ground-truth grid code + heading), position, detector (an ideal goal detector), or
  image (the ray-cast RGB camera, read by the paper's CNN); all get velocity."""
  image_size: int = 96
  """Side of the square camera image (image modality)."""
  detector_miss_rate: float = 0.0
  """Probability that the goal detector misses a visible goal (detector modality)."""
  detector_noise: float = 0.0
  """Std of Gaussian noise on the detected goal's normalized image x (detector modality)."""
  lidar: bool = False
  """Append the 36 LiDAR ranges to the observation."""
  lidar_rays_per_beam: int = 1
  """Rays averaged into each LiDAR beam's sector (the Gazebo setting: e.g. 10)."""
  lidar_noise: float = 0.0
  """Std (m) of Gaussian noise on each LiDAR beam."""
  physics: bool = False
  """The high-fidelity tier: the agent is a Jackal-sized base moved by MJX physics (eden_jax.envs.physics),
  Twist limits 1 m/s and pi/4 rad/s, 0.05 s per step; otherwise the kinematic MiniWorld tier."""
  odometry_noise: float = 0.0
  """Std of Gaussian noise on the velocity reading (physics tier)."""
  position_encoding: str = "appendix"
  """The position modality in one of the paper's two readings: appendix (its RL-policies appendix: "The agent's
  current [x, y] position is normalized with respect to environment bounds and encoded using sine and cosine,
  yielding a final 4-dimensional input vector": sin and cos of each of x and y, scaled to [-pi/2, pi/2], no
  orientation) or heading (its Baselines section: "The raw [x, y] position of the agent, normalized by the
  scenario's maximum bounds, is provided as input alongside a sine and cosine encoding of the agent's
  orientation": [x, y, sin theta, cos theta]). appendix is the default: at the paper's budget it reproduces the
  paper's failing position baseline in complex_room, heading solves it (experiments/REPORT.md). A run written
  before this setting existed reads heading."""
  control_period: float = 0.0
  """Simulated seconds per env step in the office (gazebo-tier) scenes, both tiers; 0: 0.05 s. The paper preset
  sets 1.0 (and a 0.05 s physics timestep) unless this is given. The paper has two readings: its training section
  "a step size of 0.05 sim_seconds", its movement-scheme appendix a step of "approximately one simulated second
  within Gazebo" (1.0); at the paper's budget 1.0 learns the offices better (experiments/REPORT.md). The motion
  scheme's acceleration is applied once per env step; the Jackal's 1 m/s and pi/4 rad/s become per-step speeds of
  control-period times those (kinematic tier) or a Twist held for control-period seconds (physics tier)."""
  physics_timestep: float = 0.01
  """Seconds per MJX physics step (physics tier): an env step is control-period / physics-timestep of them."""
  max_steps: int = 0
  """Episode length before truncation; 0: the scene's (400 in MiniWorld, 1,000 in the office scenes)."""
  progress_reward: float = 0.0
  """Scene procedural: reward per metre the agent comes nearer the goal in a straight line, a potential-based
  shaping term (Ng et al. 1999: it leaves the best policy unchanged; the observation is unchanged). 0: the paper's
  rewards alone."""

  @property
  def control_period_s(self) -> float:
    """Simulated seconds per env step of an office scene (control-period, 0 meaning the default)."""
    return self.control_period or DEFAULT_CONTROL_PERIOD

  @property
  def physics_substeps(self) -> int:
    """MJX physics steps per env step (physics tier)."""
    return max(1, round(self.control_period_s / self.physics_timestep))

  def validate(self) -> None:
    """ConfigError naming the field, for options no env can be built from (the scene file is read)."""
    from eden_jax.envs.nav_env import MODALITIES
    from eden_jax.envs.sensors import POSITION_ENCODINGS
    from eden_jax.scenes import SceneError, load_scene

    if self.modality not in MODALITIES or self.modality == "landmarks":
      raise ConfigError(f"unknown modality {self.modality!r} for a policy; choose grid, position, detector or image")
    if self.modality != "image" and self.image_size != EnvOptions.image_size:
      raise ConfigError(f"image-size applies to the image modality only, not to {self.modality!r}")
    positive(self, "image_size", "lidar_rays_per_beam")
    at_least_zero(self, "lidar_noise", "max_steps", "odometry_noise", "control_period")
    if (self.lidar_rays_per_beam != 1 or self.lidar_noise) and not self.lidar:
      raise ConfigError("lidar-rays-per-beam and lidar-noise apply with --lidar only")
    if self.odometry_noise and not self.physics:
      raise ConfigError(f"odometry-noise applies to the physics tier only (--physics), got {self.odometry_noise}")
    one_of(self, "position_encoding", POSITION_ENCODINGS)
    if self.position_encoding != EnvOptions.position_encoding and self.modality != "position":
      raise ConfigError(f"position-encoding applies to the position modality only, not to {self.modality!r}")
    positive(self, "physics_timestep")
    if not self.physics and self.physics_timestep != EnvOptions.physics_timestep:
      raise ConfigError("physics-timestep applies to the physics tier only (--physics)")
    if self.physics and abs(self.physics_substeps * self.physics_timestep - self.control_period_s) > \
        1e-6 * self.control_period_s:
      raise ConfigError(f"physics-timestep {self.physics_timestep} s does not divide the control period "
                        f"{self.control_period_s} s into whole physics steps")
    if self.modality != "detector" and (self.detector_miss_rate or self.detector_noise):
      raise ConfigError(f"detector-miss-rate and detector-noise apply to the detector modality only, "
                        f"not to {self.modality!r}")
    if not 0.0 <= self.detector_miss_rate <= 1.0 or self.detector_noise < 0:
      raise ConfigError(f"detector-miss-rate must lie in [0, 1] and detector-noise be >= 0, got "
                        f"{self.detector_miss_rate}, {self.detector_noise}")
    if self.procedural:
      self._validate_procedural()
      return
    if self.progress_reward:
      raise ConfigError("progress-reward applies to scene procedural only (its goal moves with every episode)")
    try:
      scene = load_scene(self.scene)
    except SceneError as e:
      raise ConfigError(str(e)) from None
    if scene.tier != "gazebo" and self.control_period:
      raise ConfigError(f"control-period applies to the office (gazebo-tier) scenes, whose steps are simulated "
                        f"seconds; {self.scene}'s step is a MiniWorld step")

  @property
  def procedural(self) -> bool:
    """Whether the scene is drawn per episode (`eden_jax.envs.procedural_env`)."""
    from eden_jax.scenes.procedural import SCENE_NAME

    return self.scene == SCENE_NAME

  def _validate_procedural(self) -> None:
    from eden_jax.envs.procedural_env import MODALITIES as PROCEDURAL_MODALITIES

    if self.modality not in PROCEDURAL_MODALITIES:
      raise ConfigError(f"scene procedural has the {', '.join(PROCEDURAL_MODALITIES)} modalities, not "
                        f"{self.modality!r}")
    for name, why in (("detector_miss_rate", "detector misses"), ("detector_noise", "detector noise"),
                      ("control_period", "a control period without --physics (a MiniWorld-tier step)"),
                      ("lidar_rays_per_beam", "sector-averaged LiDAR beams"), ("lidar_noise", "LiDAR noise")):
      if name == "control_period" and self.physics:
        continue  # the physics tier's control period: simulated seconds per env step
      if getattr(self, name) != getattr(EnvOptions, name):
        raise ConfigError(f"{name.replace('_', '-')} does not apply to scene procedural: it has no {why}")

  def make_options(self, visual_extractor: str | None = None) -> dict:
    """The `make_env` options besides scene, modality, LiDAR, episode length and extra sensors: the sensor
    settings, the office scenes' control period and, on the physics tier, the robot. `visual_extractor`: the
    image-feature extractor of the `visual` sensor (default: SensorConfig's)."""
    from eden_jax.envs.camera import CameraConfig
    from eden_jax.envs.physics import RobotConfig
    from eden_jax.envs.sensors import SensorConfig

    extractor = {} if visual_extractor is None else {"visual_extractor": visual_extractor}
    sensors = SensorConfig(detector_miss_rate=self.detector_miss_rate, detector_noise=self.detector_noise,
                           lidar_rays_per_beam=self.lidar_rays_per_beam, lidar_noise=self.lidar_noise,
                           camera=CameraConfig(width=self.image_size, height=self.image_size),
                           position_encoding=self.position_encoding, **extractor)
    out = {"sensors": sensors, "physics": None}
    if self.physics:
      out["physics"] = RobotConfig(odometry_noise=self.odometry_noise, control_dt=self.control_period_s,
                                   substeps=self.physics_substeps)
    elif self.control_period:  # the kinematic tier of an office scene: the Jackal's speeds over one control period
      robot = RobotConfig()
      out.update(v_max=robot.v_max * self.control_period, w_max=robot.w_max * self.control_period)
    return out

  def make(self, extra_sensors: tuple[str, ...] = (), visual_extractor: str | None = None, auto_reset: bool = True,
           layout=None):
    """The env these options describe (unbatched), also computing `extra_sensors` into info['sensors'];
    `layout`: the `LayoutOptions` of scene procedural (default: theirs)."""
    from eden_jax.envs import make_env

    if self.procedural:
      return make_env(self.scene, modality=self.modality, lidar=self.lidar, auto_reset=auto_reset, layout=layout,
                      max_steps=self.max_steps or None, position_encoding=self.position_encoding,
                      image_size=self.image_size, extra_sensors=tuple(extra_sensors),
                      progress_reward=self.progress_reward,
                      physics=self.make_options()["physics"])

    return make_env(self.scene, modality=self.modality, lidar=self.lidar, max_steps=self.max_steps or None,
                    extra_sensors=tuple(extra_sensors), auto_reset=auto_reset, **self.make_options(visual_extractor))
