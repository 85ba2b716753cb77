"""From a `TrainConfig` to the objects it describes: the env it trains in and its `Trainer`.

The one place the flat config is turned back into the env's own settings (`SensorConfig`, `CameraConfig`,
`RobotConfig`), so that training, evaluation, rendering, sweeps and `load_run` build the same env a run was
trained in.
"""

from __future__ import annotations

from eden_jax.ppo.config import TrainConfig


def env_options(cfg: TrainConfig) -> dict:
  """The `make_env` options of `cfg` besides scene, modality, LiDAR and extra sensors: its sensor settings,
  the office scenes' control period and, on the physics tier, the robot."""
  from eden_jax.envs import RobotConfig, SensorConfig
  from eden_jax.envs.camera import CameraConfig

  sensors = SensorConfig(detector_miss_rate=cfg.detector_miss_rate, detector_noise=cfg.detector_noise,
                         lidar_rays_per_beam=cfg.lidar_rays_per_beam, lidar_noise=cfg.lidar_noise,
                         camera=CameraConfig(width=cfg.image_size, height=cfg.image_size),
                         visual_extractor=cfg.visual_extractor, position_encoding=cfg.position_encoding)
  out = {"sensors": sensors, "physics": None}
  if cfg.physics:
    out["physics"] = RobotConfig(odometry_noise=cfg.odometry_noise, control_dt=cfg.control_period_s,
                                 substeps=cfg.physics_substeps)
  elif cfg.control_period:  # the kinematic tier of an office scene: the Jackal's speeds over one control period
    robot = RobotConfig()
    out.update(v_max=robot.v_max * cfg.control_period, w_max=robot.w_max * cfg.control_period)
  return out


def make_train_env(cfg: TrainConfig, encoder_sensors: bool = False):
  """The env of `cfg` (auto-resetting, unbatched); it also reads the encoder's sensors when `cfg.encoder` is
  online or `encoder_sensors` is set (to evaluate a ground-truth policy with an encoder drop-in)."""
  from eden_jax.encoder.online import ENCODER_INPUTS
  from eden_jax.envs import make_env

  extra = ENCODER_INPUTS[cfg.encoder_input] if (cfg.encoder == "online" or encoder_sensors) else ()
  return make_env(cfg.scene, modality=cfg.modality, lidar=cfg.lidar, max_steps=cfg.max_steps or None,
                  extra_sensors=extra, **env_options(cfg))


def build_trainer(cfg: TrainConfig, encoder_sensors: bool = False):
  """The Trainer of `cfg` (see `make_train_env` for `encoder_sensors`).

  Raises EncoderCheckpointError for an `encoder_init` that does not fit this env.
  """
  from eden_jax.encoder.online import ARCHITECTURES, encoder_sizes
  from eden_jax.encoder.store import EncoderCheckpointError, load_encoder
  from eden_jax.ppo.training import Trainer

  env = make_train_env(cfg, encoder_sensors)
  params = None
  if cfg.encoder == "online" and cfg.encoder_init:
    module, params, _ = load_encoder(cfg.encoder_init, *encoder_sizes(env))
    if module.cfg != ARCHITECTURES[cfg.encoder_arch]:
      raise EncoderCheckpointError(f"encoder {cfg.encoder_init} has another architecture than encoder-arch "
                                   f"{cfg.encoder_arch!r} ({module.cfg})")
  return Trainer(env, cfg, params)
