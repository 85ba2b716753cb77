"""Auto-reset that starts every episode from a fresh random pose.

brax's `AutoResetWrapper` restores a first state cached at reset time, so every
episode of an env would start from the same pose. Here a finished episode
calls `reset` with a new key drawn from the env's own RNG stream.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from brax.envs.base import State, Wrapper


class AutoReset(Wrapper):
  """On `done`, replace the state by `env.reset(new_key)`.

  The returned state keeps the transition's `reward`, `done`, `metrics` and
  ``info['truncation']``; `obs` and the rest of `info` are the new episode's.
  Two entries describe the episode that just ended (equal to the live values
  on steps that did not end one):

  * ``info['terminal_obs']``: the observation reached by the transition, before
    any reset (for bootstrapping the value on truncation);
  * ``info['episode_end']``: its ``steps``, ``path_length``, ``start_pose``, ``pose``.
  """

  def reset(self, rng: jax.Array) -> State:
    state = self.env.reset(rng)
    return self._annotate(state, state)

  def step(self, state: State, action: jax.Array) -> State:
    state = self.env.step(state, action)
    rng, key = jax.random.split(state.info["rng"])
    fresh = self.env.reset(key)
    done = state.done > 0

    def pick(new, old):
      return jnp.where(jnp.reshape(done, done.shape + (1,) * (old.ndim - done.ndim)), new, old)

    inner = {k: v for k, v in state.info.items() if k not in ("terminal_obs", "episode_end")}
    info = jax.tree.map(pick, {k: fresh.info[k] for k in inner}, inner)
    info["rng"] = rng
    info["truncation"] = state.info["truncation"]
    out = state.replace(obs=pick(fresh.obs, state.obs), info=info)
    return self._annotate(out, state)

  @staticmethod
  def _annotate(out: State, ended: State) -> State:
    info = dict(out.info)
    info["terminal_obs"] = ended.obs
    info["episode_end"] = {k: ended.info[k] for k in ("steps", "path_length", "start_pose", "pose")}
    return out.replace(info=info)
