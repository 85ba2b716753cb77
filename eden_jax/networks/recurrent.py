"""The paper's Gazebo policy: a recurrent actor-critic (appendix "Reinforcement Learning Policies").

Actor and critic are separate towers, each: vector extractor 256, 256, 128 ->
LSTM 128 -> MLP 128, 64, all with tanh -> a linear output (the actor's the
tanh-Gaussian's 2 x action_size parameters: the actions are tanh-squashed; the
critic's the value). The carry is one (c, h) pair per tower and env; it is
reset to zeros wherever `start` marks an episode's first step, so that a
sequence crossing an episode boundary equals two fresh unrolls.

`unroll` runs a time-major sequence [T, B, ...] with one scan over the two
LSTM cells; the extractors and heads see the whole sequence at once.
"""

from __future__ import annotations

from typing import Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np

EXTRACTOR = (256, 256, 128)
LSTM = 128
HEAD = (128, 64)

# How many time steps each iteration of the unroll's scan computes (`lax.scan`'s `unroll`; the same numbers for
# any value), by platform. At the paper's office setting (6 envs, rollout 512, 10 epochs of whole sequences) PPO's
# update is 30 unrolls of 512 steps forward and back per iteration, 96 % of an iteration's time on the 2-core CPU,
# and the LSTM step of two envs is almost no work: on a GPU each iteration of a loop costs its kernel launches and
# the loop's own bookkeeping whatever it computes, which unrolling divides. On the CPU unrolling only lengthens
# compiling. The GPU's 16 is not measured yet: `python -m eden_jax.bench recurrent` times the choices.
SCAN_UNROLL = {"cpu": 1, "gpu": 16}


def scan_unroll() -> int:
  """The unroll of this process's default backend (1 on platforms `SCAN_UNROLL` does not name)."""
  return SCAN_UNROLL.get(jax.default_backend(), 1)


class _Tower(nn.Module):
  out: int
  out_scale: float
  extractor: Sequence[int] = EXTRACTOR
  lstm: int = LSTM
  head: Sequence[int] = HEAD

  @nn.compact
  def __call__(self, carry, x, part: str):
    init = nn.initializers.orthogonal(np.sqrt(2))
    if part == "in":
      for i, w in enumerate(self.extractor):
        x = nn.tanh(nn.Dense(w, kernel_init=init, name=f"extractor_{i}")(x))
      return x
    if part == "cell":
      return nn.OptimizedLSTMCell(self.lstm, name="lstm")(carry, x)
    for i, w in enumerate(self.head):
      x = nn.tanh(nn.Dense(w, kernel_init=init, name=f"head_{i}")(x))
    return nn.Dense(self.out, kernel_init=nn.initializers.orthogonal(self.out_scale), name="out")(x)


class RecurrentActorCritic(nn.Module):
  """unroll((carry, obs [T, B, obs], start [T, B])) -> (carry, logits [T, B, 2A], value [T, B])."""

  action_size: int

  def setup(self):
    self.actor = _Tower(2 * self.action_size, 0.01)
    self.critic = _Tower(1, 1.0)

  def __call__(self, carry, obs, start):
    """A whole sequence; `carry` is ((c, h) actor, (c, h) critic), each [B, LSTM]."""
    za, zc = self.actor(None, obs, "in"), self.critic(None, obs, "in")

    def step(mdl, c, xs):
      a_t, c_t, s_t = xs
      c = reset(c, s_t)
      ca, ha = mdl.actor(c[0], a_t, "cell")
      cc, hc = mdl.critic(c[1], c_t, "cell")
      return (ca, cc), (ha, hc)

    scan = nn.scan(step, variable_broadcast="params", split_rngs={"params": False}, unroll=scan_unroll())
    carry, (ha, hc) = scan(self, carry, (za, zc, start))
    return carry, self.actor(None, ha, "out"), self.critic(None, hc, "out")[..., 0]

  def one_step(self, carry, obs, start):
    """One time step [B, obs] -> (carry, logits [B, 2A], value [B]) without the scan: `__call__` on a sequence
    of one, with the same parameters (`apply(..., method=RecurrentActorCritic.one_step)`). The ONNX export traces
    this: jax2onnx cannot trace flax's lifted scan."""
    c = reset(carry, start)
    za, zc = self.actor(None, obs, "in"), self.critic(None, obs, "in")
    ca, ha = self.actor(c[0], za, "cell")
    cc, hc = self.critic(c[1], zc, "cell")
    return (ca, cc), self.actor(None, ha, "out"), self.critic(None, hc, "out")[..., 0]


def initial_carry(batch: int, lstm: int = LSTM):
  """Zero carries for `batch` envs: ((c, h) actor, (c, h) critic)."""
  z = jnp.zeros((batch, lstm))
  return ((z, z), (z, z))


def reset(carry, start):
  """`carry` with the envs where `start` [B] > 0 set to zeros."""
  return jax.tree.map(lambda x: jnp.where(start[:, None] > 0, 0.0, x), carry)


def step(net: RecurrentActorCritic, params, carry, obs, start):
  """One time step for a batch [B, obs]: (carry, logits [B, 2A], value [B])."""
  carry, logits, value = net.apply(params, carry, obs[None], start[None])
  return carry, logits[0], value[0]


__all__ = ("RecurrentActorCritic", "initial_carry", "reset", "step", "EXTRACTOR", "LSTM", "HEAD", "SCAN_UNROLL",
           "scan_unroll")
