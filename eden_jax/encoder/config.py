"""`OnlineEncoderConfig`: the grid-cell encoder that learns inside the PPO iteration (``--encoder online``; the
section ``online_encoder`` of a run's config, absent when the policy reads the ground-truth code), validated
here. Its flags are its field names after ``encoder-`` (``--encoder-mix``), but for ``--visual-extractor``."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import ClassVar

from eden_jax.config_checks import ConfigError, one_of, positive

MIX_MODES = ("blend", "episode")


@dataclasses.dataclass(frozen=True)
class OnlineEncoderConfig:
  """The online encoder: its architecture and start, what it reads, its schedule and its update."""

  FLAG_PREFIX: ClassVar[str] = "encoder_"

  arch: str = "miniworld"
  """Encoder architecture: miniworld (the paper's MiniWorld encoder) or gazebo."""
  init: str = ""
  """Folder of a trained encoder (encoder.json + params.npz) to start the online encoder from."""
  mix: tuple[float, ...] = (0.1, 0.4)
  """Schedule from ground truth to prediction, as two fractions of total-steps: the policy reads the ground
  truth before the first, the prediction after the second, a linear mix in between."""
  mix_mode: str = "blend"
  """How the schedule's w mixes: blend (the code read is (1 - w) ground truth + w prediction) or episode
  (each episode reads either the prediction, with probability w, or the ground truth: never a blend of two
  codes)."""
  input: str = "landmarks"
  """What the encoder reads besides velocity: landmarks (the tag or object-landmark features) or visual (image
  features of the camera: the paper's DINO path, eden_jax.envs.visual_features; --visual-extractor)."""
  visual_extractor: str = dataclasses.field(default="random_patches", metadata={"flag": "visual_extractor"})
  """The image-feature extractor of --encoder-input visual (random_patches: offline, no weights; DINOv2 must
  be registered by the user, see the README)."""
  learning_rate: float = 1e-3
  """Adam step size of the encoder's MSE update."""
  envs: int = 0
  """Policy envs (picked at random each iteration) whose rollout sequences train the encoder; 0: all."""
  explore_envs: int = 0
  """Envs added to the num-envs policy envs and driven by the paper's random agent (uniformly random
  accelerations, as in `encoder collect`) instead of the policy. Their sequences, long and wandering, train the
  online encoder every iteration beside those of encoder-envs policy envs (short and straight once the policy
  is good: an encoder that only ever saw those fails as soon as an episode leaves them). PPO, total-steps, the
  observation statistics and the train/ metrics count only the policy envs."""
  epochs: int = 1
  """Passes of the encoder's update over those sequences per iteration."""
  minibatches: int = 1
  """Gradient steps per pass (the envs split evenly)."""
  rl_grad: bool = False
  """Let the PPO loss's gradient into the encoder (PPO minibatches become whole env sequences, and the
  encoder's MSE joins the PPO loss instead of a separate update)."""
  loss_coef: float = 1.0
  """Weight of the encoder's MSE in the joint loss (with encoder-rl-grad)."""

  def validate(self) -> None:
    """ConfigError naming the field (as its flag); the rules that involve the policy envs are the run's
    (`eden_jax.ppo.config.validate`)."""
    from eden_jax.encoder.online import ARCHITECTURES, ENCODER_INPUTS

    one_of(self, "input", tuple(ENCODER_INPUTS))
    if self.input == "visual":
      from eden_jax.envs import visual_features as features

      try:
        features.make(self.visual_extractor)
      except ValueError as e:
        raise ConfigError(str(e)) from None
    one_of(self, "arch", tuple(ARCHITECTURES))
    if len(self.mix) != 2 or not 0.0 <= self.mix[0] <= self.mix[1] <= 1.0:
      raise ConfigError(f"encoder-mix needs two fractions 0 <= begin <= end <= 1, got {self.mix}")
    one_of(self, "mix_mode", MIX_MODES)
    positive(self, "learning_rate", "epochs", "minibatches", "loss_coef")
    if self.explore_envs < 0:
      raise ConfigError(f"encoder-explore-envs must be 0 or more, got {self.explore_envs}")
    if self.envs < 0:
      raise ConfigError(f"encoder-envs must be 0 or more (0: all), got {self.envs}")
    if self.init and not Path(self.init).is_dir():
      raise ConfigError(f"encoder-init {self.init} is not a folder (expected encoder.json + params.npz)")
