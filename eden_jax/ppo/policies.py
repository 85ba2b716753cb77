"""The policy families behind one small interface, so that the PPO loop (`training.Trainer`) has no branch on them.

A `Policy` is the network of one family and what PPO needs of it:

- `init(key, obs)`: parameters, from a batch of observations (of the envs' first reset);
- `initial_carry(n)`: the memory of `n` envs at an episode's start (None for a feed-forward policy);
- `step(params, carry, obs, start)`: (carry, action logits, value) of a batch of normalized observations, the
  memory reset where `start` marks an episode's first step;
- `loss_apply(minibatch, c0)`: the `(params, obs) -> (logits, values)` the PPO loss calls on a minibatch;
- `sequences`: how minibatches are cut, transitions (False) or whole env sequences from their carries (True).

Three families: the paper's MiniWorld MLP (`networks.actor_critic`), its CNN for raw pixels (`networks.cnn`, the
image modality) and its Gazebo LSTM policy (`networks.recurrent`). All share the tanh-Gaussian action
distribution (brax's `NormalTanhDistribution`).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
from brax.training.distribution import NormalTanhDistribution

from eden_jax.networks import make_actor_critic, recurrent
from eden_jax.networks.cnn import ImageActorCritic
from eden_jax.ppo.config import TrainConfig


@dataclasses.dataclass(frozen=True, eq=False)
class FeedForward:
  """A policy without memory (the MLP and the CNN): `net.apply(params, obs) -> (logits, value)`."""

  net: object
  sequences = False

  def init(self, key, obs):
    return self.net.init(key, jax.tree.map(lambda x: x[:1], obs))

  def initial_carry(self, n: int):
    return None

  def step(self, params, carry, obs, start):
    logits, value = self.net.apply(params, obs)
    return carry, logits, value

  def loss_apply(self, minibatch, c0):
    return self.net.apply


@dataclasses.dataclass(frozen=True, eq=False)
class Recurrent:
  """The LSTM policy: its carry steps with the rollout and resets at episode starts; PPO unrolls it over whole
  env sequences from the carries it had when the rollout began."""

  net: recurrent.RecurrentActorCritic
  sequences = True

  def init(self, key, obs):
    return self.net.init(key, recurrent.initial_carry(1), obs[None, :1], jnp.zeros((1, 1)))

  def initial_carry(self, n: int):
    return recurrent.initial_carry(n)

  def step(self, params, carry, obs, start):
    return recurrent.step(self.net, params, carry, obs, start)

  def loss_apply(self, minibatch, c0):
    return lambda params, obs: self.net.apply(params, c0, obs, minibatch["start"])[1:]


def make_policy(cfg: TrainConfig, action_size: int):
  """(policy, action distribution) of `cfg`: its `policy` family (mlp, recurrent), the CNN for the image
  modality's mlp policy."""
  dist = NormalTanhDistribution(event_size=action_size)
  if cfg.network.policy == "recurrent":
    return Recurrent(recurrent.RecurrentActorCritic(action_size)), dist
  if cfg.env.modality == "image":
    net = cfg.network
    return FeedForward(ImageActorCritic(action_size, dtype=jnp.dtype(net.cnn_dtype),
                                        space_to_depth=net.cnn_space_to_depth, kernel_grad=net.cnn_kernel_grad)), dist
  net, dist = make_actor_critic(action_size, cfg.network.hidden)
  return FeedForward(net), dist
