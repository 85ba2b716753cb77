"""The paper's MiniWorld-tier actor-critic: a shared MLP with an actor and a critic head.

Shared trunk 128 -> 128 -> 128 -> 64 with GELU (paper, appendix "Reinforcement
Learning Policies"), then a linear actor head giving the parameters of a
tanh-squashed Gaussian over the 2 accelerations (`brax.training.distribution.
NormalTanhDistribution`: loc and pre-softplus scale, 2 each) and a linear
critic head (1). Orthogonal initialization with SB3's gains (sqrt 2 in the
trunk, 0.01 for the actor, 1 for the critic), as the paper's SB3 policy had.
"""

from __future__ import annotations

from typing import Sequence

import flax.linen as nn
import jax.numpy as jnp
import numpy as np
from brax.training import distribution


class ActorCritic(nn.Module):
  """obs (..., obs_size) -> (distribution parameters (..., 2 * action_size), value (...))."""

  action_size: int
  hidden: Sequence[int] = (128, 128, 128, 64)

  @nn.compact
  def __call__(self, obs: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray]:
    x = obs
    for i, width in enumerate(self.hidden):
      x = nn.gelu(nn.Dense(width, kernel_init=nn.initializers.orthogonal(np.sqrt(2)), name=f"trunk_{i}")(x))
    logits = nn.Dense(2 * self.action_size, kernel_init=nn.initializers.orthogonal(0.01), name="actor")(x)
    value = nn.Dense(1, kernel_init=nn.initializers.orthogonal(1.0), name="critic")(x)
    return logits, value[..., 0]


def make_actor_critic(action_size: int, hidden: Sequence[int] = (128, 128, 128, 64)):
  """The network and its action distribution (tanh-squashed Gaussian in [-1, 1])."""
  return ActorCritic(action_size, tuple(hidden)), distribution.NormalTanhDistribution(event_size=action_size)
