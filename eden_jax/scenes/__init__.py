"""Floorplans: MJCF files plus landmark/door tables, loaded and validated together."""

from eden_jax.scenes.scene import (
    GROUP_GOAL,
    GROUP_OBSTACLE,
    GROUP_TAG,
    Scene,
    SceneError,
    list_scenes,
    load_scene,
)

__all__ = ["GROUP_GOAL", "GROUP_OBSTACLE", "GROUP_TAG", "Scene", "SceneError", "list_scenes", "load_scene"]
