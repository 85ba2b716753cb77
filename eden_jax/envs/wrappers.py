"""Auto-reset that starts every episode from a fresh random pose.

brax's `AutoResetWrapper` restores a first state cached at reset time, so every
episode of an env would start from the same pose. Here a finished episode
calls `reset` with a new key drawn from the env's own RNG stream.

Under `vmap` both sides of "ended or not" are computed, so a batch of envs draws
a fresh episode for every env at every step (brax's pattern too). Where the env
says that draw is costly (``COSTLY_START``: a procedural floorplan per episode),
`AutoReset.step_batch` draws it only for the envs whose episode ended
(`eden_jax.masked_rows`), with the same numbers as the vmapped `step`.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from brax.envs.base import State, Wrapper

from eden_jax.masked_rows import map_masked_rows

RESTART_CHUNK_DIVISOR = 32
"""`step_batch` draws fresh episodes in chunks of ceil(envs / 32): a step on which up to 1/32 of the envs end
costs one chunk; a step on which more end costs more chunks."""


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

  Where the env's ``COSTLY_START`` is true (its `start_state` draws a floorplan), `step_batch` draws the fresh
  episodes only for the envs of a batch whose episode ended (`draw_ended_only`); otherwise `step_batch` is
  ``jax.vmap(step)``. Both give the same states.
  """

  def __init__(self, env, terminal_obs: bool = True):
    super().__init__(env)
    self.terminal_obs = terminal_obs

  @property
  def draw_ended_only(self) -> bool:
    """Whether `step_batch` draws fresh episodes only where one ended: the env's ``COSTLY_START``."""
    return bool(getattr(self.env.unwrapped, "COSTLY_START", False))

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
    rng, key = jax.random.split(ended.info["rng"])
    return self._restart(ended, rng, self._pick(ended, self._fresh_info(inner.start_state(key), ended)))

  def step_batch(self, state: State, action: jax.Array) -> State:
    """`step` of a batch of envs (a leading axis on `state` and `action`); with ``draw_ended_only`` the fresh
    episodes are drawn only for the envs that ended, in chunks of ceil(envs / `RESTART_CHUNK_DIVISOR`)."""
    if not self.draw_ended_only:
      return jax.vmap(self.step)(state, action)
    inner = self.env.unwrapped
    ended = jax.vmap(inner.transition)(self._strip(state), action)
    keys = jax.vmap(jax.random.split)(ended.info["rng"])  # [B, 2, ...]: the same split as `step`'s, per env
    chunk = -(-action.shape[0] // RESTART_CHUNK_DIVISOR)
    # The ended envs' fresh episodes scattered into the others' continuing ones: `_pick` for the whole batch.
    info = map_masked_rows(lambda k: self._fresh_info(jax.vmap(inner.start_state)(k), ended), ended.done > 0,
                           chunk, keys[:, 1], base=self._kept(ended))
    return jax.vmap(self._restart)(ended, keys[:, 0], info)

  @staticmethod
  def _kept(ended: State) -> dict:
    """The ended transition's entries that go on where the episode did not end (all of info but the sensors)."""
    return {k: v for k, v in ended.info.items() if k != "sensors"}

  @classmethod
  def _fresh_info(cls, fresh: State, ended: State) -> dict:
    """The fresh episode's entries that replace the ended one's: the same keys as `_kept`."""
    return {k: fresh.info[k] for k in cls._kept(ended)}

  @classmethod
  def _pick(cls, ended: State, fresh_info: dict) -> dict:
    """One env's entries after its transition `ended`: the fresh episode's `fresh_info` where it ended, else its
    own."""
    done = ended.done > 0

    def pick(new, old):
      return jnp.where(jnp.reshape(done, done.shape + (1,) * (old.ndim - done.ndim)), new, old)

    return jax.tree.map(pick, fresh_info, cls._kept(ended))

  def _restart(self, ended: State, rng: jax.Array, info: dict) -> State:
    """One env after its transition `ended`, its entries `info` picked (`_pick`): observed."""
    inner = self.env.unwrapped
    terminal_obs = inner.observation(ended) if self.terminal_obs else None
    info = dict(info)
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


def batch_step(env):
  """The step of a batch of envs (a leading axis): `AutoReset.step_batch`, else ``jax.vmap(env.step)``."""
  return env.step_batch if isinstance(env, AutoReset) else jax.vmap(env.step)
