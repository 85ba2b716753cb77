"""Navigation environments: `make_env` builds one from a scene name and overrides."""

from __future__ import annotations

import dataclasses

from eden_jax import _mjx  # noqa: F401 (mjx without its Warp notes, before any env module imports it)

from eden_jax.envs.nav_env import MODALITIES, EnvConfig, NavEnv
from eden_jax.envs.physics import PhysicsNavEnv, RobotConfig
from eden_jax.envs.sensors import SENSOR_NAMES, SensorConfig
from eden_jax.envs.wrappers import AutoReset, batch_step
from eden_jax.scenes import load_scene, procedural


def make_env(scene: str = "open_room", modality: str = "grid", lidar: bool = False, *, auto_reset: bool = True,
             physics: RobotConfig | bool | None = None, **overrides) -> AutoReset | NavEnv:
  """A navigation env for one scene (unbatched; batch it with `jax.vmap`).

  Args:
    scene: a shipped scene name (`eden_jax.scenes.list_scenes()`) or the path of a scene .json.
    modality: grid | position | detector | landmarks.
    lidar: append the 36 LiDAR ranges to the observation.
    auto_reset: wrap in `AutoReset` (fresh random start after every episode).
    physics: a `RobotConfig`: the high-fidelity tier, the agent a wheeled base moved by
      MJX physics (`eden_jax.envs.physics`); True: that tier with the default `RobotConfig()` (as the
      training config's `physics=True`); None or False: the kinematic MiniWorld tier.
    **overrides: fields of `EnvConfig` (e.g. max_steps=200, v_max=0.3).

  `scene` "procedural" draws a floorplan per episode (`eden_jax.envs.procedural_env`): `layout` (a
  `LayoutOptions`) and the overrides are fields of `ProceduralConfig` (max_steps None: its default).

  Raises:
    SceneError: for an unknown or invalid scene. ValueError: for an unknown
      modality or override (ConfigError, a ValueError, for bad layout options).
      TypeError: for a `physics` that is not a RobotConfig, a bool or None.
  """
  if physics is True:
    physics = RobotConfig()
  elif physics is False:
    physics = None
  elif physics is not None and not isinstance(physics, RobotConfig):
    raise TypeError(f"physics takes a RobotConfig (eden_jax.envs.physics.RobotConfig), True for the default one, or "
                    f"None; got {type(physics).__name__}")
  if scene == procedural.SCENE_NAME:
    return _make_procedural(modality, lidar, auto_reset, physics, **overrides)
  fields = {f.name for f in dataclasses.fields(EnvConfig)}
  unknown = sorted(set(overrides) - fields)
  if unknown:
    raise ValueError(f"unknown env option(s) {', '.join(unknown)}; EnvConfig has {', '.join(sorted(fields))}")
  config = EnvConfig(modality=modality, lidar=lidar, **overrides)
  env = NavEnv(load_scene(scene), config) if physics is None else PhysicsNavEnv(load_scene(scene), config, physics)
  return AutoReset(env) if auto_reset else env


def _make_procedural(modality: str, lidar: bool, auto_reset: bool, physics, layout=None, extra_sensors=(),
                     **overrides):
  from eden_jax.envs.procedural_env import ProceduralConfig, make_procedural_env

  fields = {f.name for f in dataclasses.fields(ProceduralConfig)} - {"layout", "modality", "lidar", "extra_sensors"}
  unknown = sorted(set(overrides) - fields)
  if unknown:
    raise ValueError(f"unknown procedural env option(s) {', '.join(unknown)}; ProceduralConfig has "
                     f"{', '.join(sorted(fields))}")
  overrides = {k: v for k, v in overrides.items() if v is not None}
  config = ProceduralConfig(layout=layout or procedural.LayoutOptions(), modality=modality, lidar=lidar,
                            extra_sensors=tuple(extra_sensors), **overrides)
  return make_procedural_env(config, auto_reset, physics)


__all__ = ["MODALITIES", "SENSOR_NAMES", "AutoReset", "batch_step", "EnvConfig", "NavEnv", "PhysicsNavEnv", "RobotConfig",
           "SensorConfig", "make_env"]
