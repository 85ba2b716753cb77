"""The PPO settings that a compiled training program reads as numbers, not as constants.

Learning rate, entropy and value coefficients, discount, GAE lambda and clip range change no shape, so
the program takes them as arguments with one value per member of its leading axis (a seed, or in a sweep
a setting x seed): one compilation trains many settings side by side (`eden_jax.sweep`). A plain run passes
its config's values for every seed.
"""

from __future__ import annotations

import flax.struct
import jax
import jax.numpy as jnp

# TrainConfig fields a sweep may vary inside one program (the rest change shapes or the program itself).
SWEEPABLE = ("learning_rate", "entropy_coef", "vf_coef", "gamma", "gae_lambda", "clip_eps")


@flax.struct.dataclass
class HParams:
  """float32 scalars for one member, or [members] arrays for a stacked state."""

  learning_rate: jax.Array
  entropy_coef: jax.Array
  vf_coef: jax.Array
  gamma: jax.Array
  gae_lambda: jax.Array
  clip_eps: jax.Array

  @classmethod
  def of(cls, cfg, members: int | None = None) -> "HParams":
    """The config's values, as scalars or repeated for `members` members."""
    return cls.stack([cfg] * members) if members is not None else cls(
        **{k: jnp.float32(getattr(cfg.ppo, k)) for k in SWEEPABLE})

  @classmethod
  def stack(cls, cfgs) -> "HParams":
    """One member per config (anything with the SWEEPABLE attributes: a TrainConfig, a dict-like view)."""
    return cls(**{k: jnp.asarray([float(getattr(c.ppo, k)) for c in cfgs], jnp.float32) for k in SWEEPABLE})
