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
  """On `done`, replace the state by a fresh episode's (`NavEnv.start_state(new_key)`).

  The returned state keeps the transition's `reward`, `done`, `metrics` and
  ``info['truncation']``; `obs` and the rest of `info` are the new episode's.
  Two entries describe the episode that just ended (equal to the live values
  on steps that did not end one):

  * ``info['terminal_obs']``: the observation reached by the transition, before
    any reset (for bootstrapping the value on truncation);
  * ``info['episode_end']``: its ``steps``, ``path_length``, ``start_pose``, ``pose``.

  The sensors are read once for the terminal pose (observation only) and once
  for the pose the env continues from (observation and extras); a reset
  costs no more than a step.

  With ``terminal_obs=False`` the terminal observation is not read: the state
  carries instead ``info['ended']``, the ended transition's entries that the
  observation is read from (`NavEnv.OBSERVATION_INFO`), and
  `terminal_observation(info['ended'])` reads it for the envs that need it (the
  trainer: only the truncated ones, `eden_jax.masked_rows`), which saves a second
  camera image per env step in the image modality.
  """

  def __init__(self, env, terminal_obs: bool = True):
    super().__init__(env)
    self.terminal_obs = terminal_obs

  def deferred(self) -> "AutoReset":
    """This wrapper around the same env, with the terminal observation left to `terminal_observation`."""
    return AutoReset(self.env, terminal_obs=False)

  def terminal_observation(self, ended: dict) -> jax.Array:
    """The observation that the transition recorded in ``ended`` (a state's ``info['ended']``) reached, before
    any reset: ``info['terminal_obs']`` of a ``terminal_obs=True`` wrapper."""
    return self.env.unwrapped.observation(State(None, None, None, None, {}, dict(ended)))

  def reset(self, rng: jax.Array) -> State:
    state = self.env.reset(rng)
    return self._annotate(state, state.obs, state)

  def step(self, state: State, action: jax.Array) -> State:
    inner = self.env.unwrapped
    ended = inner.transition(self._strip(state), action)
    terminal_obs = inner.observation(ended) if self.terminal_obs else None
    rng, key = jax.random.split(ended.info["rng"])
    fresh = inner.start_state(key)
    done = ended.done > 0

    def pick(new, old):
      return jnp.where(jnp.reshape(done, done.shape + (1,) * (old.ndim - done.ndim)), new, old)

    keep = {k: v for k, v in ended.info.items() if k != "sensors"}
    info = jax.tree.map(pick, {k: fresh.info[k] for k in keep}, keep)
    info["rng"] = rng
    info["truncation"] = ended.info["truncation"]
    info["sensors"] = {}
    out = inner.observe(ended.replace(info=info))
    return self._annotate(out, terminal_obs, ended)

  @staticmethod
  def _strip(state: State) -> State:
    return state.replace(info={k: v for k, v in state.info.items()
                               if k not in ("terminal_obs", "episode_end", "ended")})

  def _annotate(self, out: State, terminal_obs: jax.Array | None, ended: State) -> State:
    info = dict(out.info)
    if self.terminal_obs:
      info["terminal_obs"] = terminal_obs
    else:
      info["ended"] = {k: ended.info[k] for k in self.env.unwrapped.OBSERVATION_INFO}
    info["episode_end"] = {k: ended.info[k] for k in ("steps", "path_length", "start_pose", "pose")}
    return out.replace(info=info)
