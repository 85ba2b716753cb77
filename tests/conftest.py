"""Shared fixtures: envs and their jitted functions are built once per session."""

from __future__ import annotations

import atexit
import functools
import os
import shutil
import tempfile

import jax

# One XLA compilation cache for the session, in a fresh folder (nothing carried between runs): tests, their
# subprocesses and notebook kernels that build the same program again (a resumed run, an evaluation of
# the same config) load it instead of compiling it once more. Programs and results are the same.
if "JAX_COMPILATION_CACHE_DIR" not in os.environ:
  os.environ["JAX_COMPILATION_CACHE_DIR"] = tempfile.mkdtemp(prefix="eden_jax_xla_cache_")
  atexit.register(shutil.rmtree, os.environ["JAX_COMPILATION_CACHE_DIR"], ignore_errors=True)
jax.config.update("jax_compilation_cache_dir", os.environ["JAX_COMPILATION_CACHE_DIR"])
import jax.numpy as jnp
import pytest

import eden_jax
from eden_jax.envs import make_env

ALL_EXTRA = ("grid", "head_direction", "position", "detector", "landmarks", "lidar")


@functools.lru_cache(maxsize=None)
def env_fns(scene: str, modality: str = "grid", lidar: bool = False, extra: tuple = ALL_EXTRA, auto_reset=True):
  """(env, jitted reset, jitted step) for one configuration, compiled once per test session."""
  env = make_env(scene, modality=modality, lidar=lidar, extra_sensors=extra, auto_reset=auto_reset)
  return env, jax.jit(env.reset), jax.jit(env.step)


def at_pose(state, pose, velocity=(0.0, 0.0), steps=0):
  """A copy of `state` with the agent placed at `pose` (x, y, theta)."""
  info = dict(state.info)
  info["pose"] = jnp.asarray(pose, jnp.float32)
  info["velocity"] = jnp.asarray(velocity, jnp.float32)
  info["steps"] = jnp.asarray(steps, jnp.int32)
  return state.replace(info=info)


@pytest.fixture(scope="session")
def open_env():
  return env_fns("open_room", auto_reset=False)


@pytest.fixture(scope="session")
def complex_env():
  return env_fns("complex_room", auto_reset=False)


@pytest.fixture(scope="session")
def scenes():
  return {n: eden_jax.load_scene(n) for n in eden_jax.list_scenes()}
