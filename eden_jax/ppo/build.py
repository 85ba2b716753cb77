"""From a `TrainConfig` to the objects it describes: the env it trains in and its `Trainer`, so that training,
evaluation, rendering, sweeps and `load_run` build the same env a run was trained in (`EnvOptions.make` turns
the env section into the env's own settings)."""

from __future__ import annotations

from eden_jax.ppo.config import TrainConfig


def env_options(cfg: TrainConfig) -> dict:
  """The `make_env` options of `cfg` besides scene, modality, LiDAR and extra sensors (`EnvOptions.make_options`,
  with the online encoder's visual extractor)."""
  online = cfg.online_encoder
  return cfg.env.make_options(online.visual_extractor if online is not None else None)


def make_train_env(cfg: TrainConfig, encoder_sensors: bool = False):
  """The env of `cfg` (auto-resetting, unbatched); it also reads the encoder's sensors when the online encoder
  is on or `encoder_sensors` is set (to evaluate a ground-truth policy with an encoder drop-in: the landmarks)."""
  from eden_jax.encoder.online import ENCODER_INPUTS

  online = cfg.online_encoder
  extra = ENCODER_INPUTS[online.input] if online is not None else \
      ENCODER_INPUTS["landmarks"] if encoder_sensors else ()
  return cfg.env.make(extra, visual_extractor=online.visual_extractor if online is not None else None,
                      layout=cfg.layout)


def build_trainer(cfg: TrainConfig, encoder_sensors: bool = False):
  """The Trainer of `cfg` (see `make_train_env` for `encoder_sensors`).

  Raises EncoderCheckpointError for an online encoder's `init` that does not fit this env.
  """
  from eden_jax.encoder.online import ARCHITECTURES, encoder_sizes
  from eden_jax.encoder.store import EncoderCheckpointError, load_encoder
  from eden_jax.ppo.training import Trainer

  env = make_train_env(cfg, encoder_sensors)
  params, online = None, cfg.online_encoder
  if online is not None and online.init:
    module, params, _ = load_encoder(online.init, *encoder_sizes(env))
    if module.cfg != ARCHITECTURES[online.arch]:
      raise EncoderCheckpointError(f"encoder {online.init} has another architecture than encoder-arch "
                                   f"{online.arch!r} ({module.cfg})")
  return Trainer(env, cfg, params)
