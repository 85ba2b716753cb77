"""eden_jax's env under brax's own trainers (`brax.training.agents.ppo.train`, SAC, ...).

    import eden_jax
    from eden_jax.envs import brax_training
    from brax.training.agents.ppo import train as brax_ppo

    brax_training.patch_jax()  # brax 0.14 calls jax.device_put_replicated, which jax >= 0.10 removed
    env = brax_training.for_brax(eden_jax.make_env("open_room", auto_reset=False))
    make_policy, params, metrics = brax_ppo.train(environment=env, episode_length=env.episode_length, ...)

Why an adapter and not the env itself: brax's training wrappers (`brax.envs.wrappers.training.wrap`) assume an
env's whole dynamic state lies in `State.pipeline_state` and that `info` is theirs to fill. Their
`AutoResetWrapper` restores only `pipeline_state` and `obs` where an episode ended, and `EpisodeWrapper` counts
`info['steps']` itself. eden_jax's env keeps its pose, velocity and step count in `info` (its trainer, sensors
and evaluation read them there), so under those wrappers directly an ended episode would go on from its last
pose behind a first observation, and steps would count twice. `for_brax` moves the env's `info` into
`pipeline_state` and back at each step, so brax's wrappers see the state they expect.

Semantics under brax's wrappers (brax's, not eden_jax's trainer's):

- An ended episode restarts from the first state brax cached for that env at reset (eden_jax's own `AutoReset`
  draws a fresh random pose instead).
- `done` is the env's termination only (the goal reached, or a physics step gone non-finite); the time limit is
  brax's `EpisodeWrapper`'s `episode_length` (pass `env.episode_length`, the scene's max steps), which marks it
  as a truncation so that brax's PPO bootstraps there.
- `metrics` keep every key a wrapper puts in at reset (brax's `EvalWrapper` adds `reward`): the env's `step`
  keeps `state.metrics`' keys, which brax's scans need.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from brax.envs.base import Env, State


def device_put_replicated(x, devices):
  """jax's removed `device_put_replicated`: every leaf of `x` stacked once per device on a new leading axis,
  that axis sharded over `devices` (what `jax.pmap` takes as a replicated argument)."""
  from jax.sharding import Mesh, NamedSharding, PartitionSpec

  devices = list(devices)
  sharding = NamedSharding(Mesh(np.array(devices), ("replica",)), PartitionSpec("replica"))

  def one(v):
    v = jnp.asarray(v)
    return jax.device_put(jnp.broadcast_to(v[None], (len(devices),) + v.shape), sharding)

  return jax.tree.map(one, x)


def patch_jax() -> bool:
  """Gives `jax` its removed `device_put_replicated` (above) when it lacks one, for brax 0.14's trainers; True if
  it did. A no-op on a jax that still has it."""
  if hasattr(jax, "device_put_replicated"):
    return False
  jax.device_put_replicated = device_put_replicated
  return True


class BraxTrainingEnv(Env):
  """`env` (eden_jax's, without auto-reset) with its `info` carried in `pipeline_state` (see the module)."""

  def __init__(self, env):
    if getattr(env, "unwrapped", env) is not env:
      raise ValueError("for_brax takes the env without auto-reset: make_env(..., auto_reset=False) (brax's "
                       "trainer wraps it in its own auto-reset)")
    self.env = env

  @property
  def episode_length(self) -> int:
    """The scene's episode length in env steps: brax's `episode_length`."""
    return int(self.env.config.max_steps)

  @property
  def observation_size(self):
    return self.env.observation_size

  @property
  def action_size(self) -> int:
    return self.env.action_size

  @property
  def backend(self) -> str:
    return self.env.backend

  def _outer(self, inner: State, done, info: dict) -> State:
    return State(pipeline_state=inner.info, obs=inner.obs, reward=inner.reward, done=done,
                 metrics=dict(inner.metrics), info=info)

  def reset(self, rng: jax.Array) -> State:
    return self._outer(self.env.reset(rng), jnp.zeros(()), {})

  def step(self, state: State, action: jax.Array) -> State:
    inner = State(None, state.obs, state.reward, state.done, state.metrics, state.pipeline_state)
    nxt = self.env.step(inner, action)
    # Termination only: the goal (success), or a step the env could not take (a truncation before the limit).
    ended_early = (nxt.info["truncation"] > 0) & (nxt.info["steps"] < self.episode_length)
    done = jnp.maximum(nxt.metrics["success"], ended_early.astype(jnp.float32))
    # brax's wrappers own `info` (their step counter, cached first state): passed through untouched. The env's
    # step keeps the metrics keys a wrapper added at reset.
    return self._outer(nxt, done, dict(state.info))


def for_brax(env) -> BraxTrainingEnv:
  """`env` (from `make_env(..., auto_reset=False)`) for brax's trainers and wrappers."""
  return BraxTrainingEnv(env)


__all__ = ("BraxTrainingEnv", "for_brax", "patch_jax", "device_put_replicated")
