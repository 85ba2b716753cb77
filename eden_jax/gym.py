"""Gymnasium interfaces to eden_jax's env: `VectorNavEnv`, a `gymnasium.vector.VectorEnv` of N envs stepped in one
jitted, vmapped call, and `NavGymEnv`, a single `gymnasium.Env`. For code written against Gymnasium (and, through
an adapter to its own VecEnv, Stable-Baselines3: `experiments/sb3_vs_eden_jax.py`).

    import eden_jax.gym

    envs = eden_jax.gym.VectorNavEnv("complex_room", num_envs=8, modality="grid")
    obs, info = envs.reset(seed=0)                   # obs [8, 76] float32
    obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
    info["success"]                                  # [8] bool: the step reached the goal

The spaces: the action is Box(-1, 1, (2,)), the paper's [linear, angular] acceleration; the observation the
modality's vector, Box(-inf, inf, (n,), float32), or for the image modality a Dict of the camera image
(Box(0, 255, (H, W, 3), uint8)) and that vector. An episode ends `terminated` at the goal (success) and
`truncated` at the step limit (or, on the physics tier, a non-finite physics state).

The vector env resets finished envs in the same step (Gymnasium's `AutoresetMode.SAME_STEP`, as eden_jax's
`AutoReset` does): the observation returned for such an env is the next episode's first, and
``info["final_obs"]`` holds the observation the ended episode reached (all envs' rows, meaningful where
``info["_final_obs"]``). `seed` at reset makes everything reproducible: the env keys are those of
`jax.random.split(jax.random.PRNGKey(seed))` as the docstrings of `VectorNavEnv.reset` and `NavGymEnv.reset`
say, so that the JAX env stepped by hand with the same keys and actions gives the same numbers.

Why this is written here and not taken from brax: brax's `brax.envs.wrappers.gym.VectorGymWrapper` targets the
old `gym` package's API (4-tuple steps, no `terminated`/`truncated`, `seed()`), not Gymnasium 1.x.
"""

from __future__ import annotations

import gymnasium
import jax
import jax.numpy as jnp
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode

from eden_jax.config_checks import ConfigError
from eden_jax.envs.options import EnvOptions

__all__ = ["NavGymEnv", "VectorNavEnv"]


def _make(scene: str, modality: str, options: dict, auto_reset: bool):
  """The env of `EnvOptions(scene, modality, **options)` (the names of `python -m eden_jax.train`'s env flags:
  image_size, lidar, physics, max_steps, control_period, position_encoding, ...), validated: a ConfigError names a
  bad or unknown option."""
  import dataclasses

  known = {f.name for f in dataclasses.fields(EnvOptions)}
  unknown = sorted(set(options) - known)
  if unknown:
    raise ConfigError(f"unknown env option(s) {', '.join(unknown)}; the options are {', '.join(sorted(known))}")
  opts = EnvOptions(scene=scene, modality=modality, **options)
  opts.validate()
  return opts.make(auto_reset=auto_reset)


def _spaces(env) -> tuple[spaces.Space, spaces.Box]:
  size = env.observation_size
  if isinstance(size, dict):
    obs = spaces.Dict({"image": spaces.Box(0, 255, tuple(size["image"]), np.uint8),
                       "vector": spaces.Box(-np.inf, np.inf, (size["vector"],), np.float32)})
  else:
    obs = spaces.Box(-np.inf, np.inf, (size,), np.float32)
  return obs, spaces.Box(-1.0, 1.0, (2,), np.float32)


def _numpy(obs):
  """Host copies of an observation (an array, or the image modality's dict), in the space's dtypes."""
  if isinstance(obs, dict):
    return {"image": np.asarray(obs["image"], np.uint8), "vector": np.asarray(obs["vector"], np.float32)}
  return np.asarray(obs, np.float32)


def _check_action(action, shape: tuple[int, ...]) -> jax.Array:
  a = np.asarray(action, np.float32)
  if a.shape != shape:
    raise ValueError(f"action must have shape {shape} ([linear, angular] acceleration in [-1, 1]"
                     f"{' per env' if len(shape) == 2 else ''}), got {a.shape}")
  return jnp.asarray(a)


class _Frames:
  """What both envs share: the key stream of `reset`, and render()'s top view of the floorplan with the agent (and
  its camera view), by `eden_jax.envs.frames`."""

  def _next_key(self, seed: int | None) -> jax.Array:
    """The next reset's key: the stream restarts from `PRNGKey(seed)` when a seed is given (from Gymnasium's
    `np_random` when none was ever given) and goes on by `jax.random.split`."""
    if seed is not None:
      self._key = jax.random.PRNGKey(seed)
    elif self._key is None:
      self._key = jax.random.PRNGKey(int(self.np_random.integers(2**31)))
    self._key, key = jax.random.split(self._key)
    return key

  def _frame_renderer(self):
    from eden_jax.envs.frames import FrameRenderer

    if getattr(self, "_renderer", None) is None:
      self._renderer = FrameRenderer(self._env.unwrapped.scene, self._render_size, ("top", "eye"))
    return self._renderer

  def close(self, **kwargs):
    if getattr(self, "_renderer", None) is not None:
      self._renderer.close()
      self._renderer = None


class NavGymEnv(_Frames, gymnasium.Env):
  """One navigation env as a `gymnasium.Env`: the scene, the modality and the env options of a training run
  (`EnvOptions` fields, as `python -m eden_jax.train`'s env flags: image_size, lidar, physics, max_steps,
  control_period, position_encoding, ...), plus `render_mode` ("rgb_array" or None) and `render_size` (pixels a
  panel side). Each call runs the env's jitted `reset` or `step` on one env."""

  metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

  def __init__(self, scene: str = "open_room", modality: str = "grid", *, render_mode: str | None = None,
               render_size: int = 240, **options):
    if render_mode not in (None, "rgb_array"):
      raise ConfigError(f"render_mode is 'rgb_array' or None, got {render_mode!r}")
    self._env = _make(scene, modality, options, auto_reset=False)
    self.observation_space, self.action_space = _spaces(self._env)
    self.render_mode, self._render_size = render_mode, render_size
    self._reset = jax.jit(self._env.reset)
    self._step = jax.jit(self._env.step)
    self._key = None
    self._state = None

  def reset(self, *, seed: int | None = None, options: dict | None = None):
    """A fresh episode. `seed`: the env's key stream restarts from `jax.random.PRNGKey(seed)`, and this episode's
    key is `jax.random.split(PRNGKey(seed))[1]` (each later reset takes the next split); without a seed, the
    stream goes on (or starts from Gymnasium's `np_random` the first time)."""
    super().reset(seed=seed)
    key = self._next_key(seed)
    self._state = self._reset(key)
    return _numpy(self._state.obs), self._info(self._state)

  def step(self, action):
    if self._state is None:
      raise gymnasium.error.ResetNeeded("call reset() before step()")
    self._state = self._step(self._state, _check_action(action, (2,)))
    s = self._state
    truncated = bool(s.info["truncation"] > 0)
    terminated = bool(s.done > 0) and not truncated
    return _numpy(s.obs), float(s.reward), terminated, truncated, self._info(s)

  @staticmethod
  def _info(state) -> dict:
    return {"success": bool(state.metrics["success"] > 0), "steps": int(state.info["steps"]),
            "pose": np.asarray(state.info["pose"], np.float64)}

  def render(self):
    """The top view and the agent's camera view side by side, RGB [size, 2 * size, 3] (None without
    render_mode="rgb_array")."""
    if self.render_mode is None:
      return None
    if self._state is None:
      raise gymnasium.error.ResetNeeded("call reset() before render()")
    return self._frame_renderer().frame(np.asarray(self._state.info["pose"]))


class VectorNavEnv(_Frames, gymnasium.vector.VectorEnv):
  """`num_envs` navigation envs as a `gymnasium.vector.VectorEnv`, stepped together in one jitted, vmapped call of
  the auto-resetting env (the other arguments are `NavGymEnv`'s). Finished envs reset in the same step (module
  docstring)."""

  metadata = {"render_modes": ["rgb_array"], "render_fps": 10, "autoreset_mode": AutoresetMode.SAME_STEP}

  def __init__(self, scene: str = "open_room", num_envs: int = 8, modality: str = "grid", *,
               render_mode: str | None = None, render_size: int = 240, **options):
    if num_envs < 1:
      raise ConfigError(f"num_envs must be >= 1, got {num_envs}")
    if render_mode not in (None, "rgb_array"):
      raise ConfigError(f"render_mode is 'rgb_array' or None, got {render_mode!r}")
    self._env = _make(scene, modality, options, auto_reset=True)
    self.num_envs = num_envs
    self.single_observation_space, self.single_action_space = _spaces(self._env)
    self.observation_space = gymnasium.vector.utils.batch_space(self.single_observation_space, num_envs)
    self.action_space = gymnasium.vector.utils.batch_space(self.single_action_space, num_envs)
    self.render_mode, self._render_size = render_mode, render_size
    self._reset = jax.jit(jax.vmap(self._env.reset))
    self._step = jax.jit(jax.vmap(self._env.step))
    self._key = None
    self._state = None

  def reset(self, *, seed: int | None = None, options: dict | None = None):
    """Every env starts a fresh episode. `seed`: the key stream restarts from `jax.random.PRNGKey(seed)`; the
    envs' keys are `jax.random.split(k, num_envs)` of `k = jax.random.split(PRNGKey(seed))[1]` (a later reset
    without a seed takes the next split)."""
    super().reset(seed=seed)
    key = self._next_key(seed)
    self._state = self._reset(jax.random.split(key, self.num_envs))
    s = self._state
    return _numpy(s.obs), {"success": np.zeros(self.num_envs, bool),
                           "steps": np.asarray(s.info["steps"]), "pose": np.asarray(s.info["pose"], np.float64)}

  def step(self, actions):
    if self._state is None:
      raise gymnasium.error.ResetNeeded("call reset() before step()")
    self._state = self._step(self._state, _check_action(actions, (self.num_envs, 2)))
    st = self._state  # only what step returns comes to the host, in one transfer
    obs, reward, done, truncated, success, final, ended, steps, pose = jax.device_get(
        (st.obs, st.reward, st.done, st.info["truncation"], st.metrics["success"], st.info["terminal_obs"],
         st.info["episode_end"]["steps"], st.info["steps"], st.info["pose"]))
    done, truncated = np.asarray(done) > 0, np.asarray(truncated) > 0
    info = {
        "success": np.asarray(success) > 0,
        "final_obs": _numpy(final), "_final_obs": done,
        # the ended episode's length, and the next episode's pose and steps where one began
        "episode_steps": np.asarray(ended), "_episode_steps": done,
        "steps": np.asarray(steps), "pose": np.asarray(pose, np.float64),
    }
    return _numpy(obs), np.asarray(reward, np.float32), done & ~truncated, truncated, info

  def render(self):
    """A tuple of each env's frame (top view and camera view, RGB [size, 2 * size, 3]); None without
    render_mode="rgb_array"."""
    if self.render_mode is None:
      return None
    if self._state is None:
      raise gymnasium.error.ResetNeeded("call reset() before render()")
    r = self._frame_renderer()
    return tuple(r.frame(p) for p in np.asarray(self._state.info["pose"]))
