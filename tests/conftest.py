"""Shared fixtures: envs and their jitted functions are built once per session."""

from __future__ import annotations

import atexit
import functools
import os
import shutil
import tempfile

# XLA's quickest compile (LLVM -O0) for the whole suite, set before jax starts its backend: most tests compile a
# program and run it briefly, and there LLVM's optimizer costs more than the slower code saves. On a 2-core EPYC
# the suite's summed test time fell from 2,418 to 2,144 s (wall 1,241 -> 1,110 s, `pytest --durations=0` run
# after run). The few tests bound by training itself take their programs at -O3 again (`o3_env`: the recurrent
# learning test in a process of its own, the notebooks' kernels). Only the rounding may differ from -O3 programs,
# within a float32 ulp or two (tests/test_regression.py's reference holds). A level set in XLA_FLAGS wins.
O0 = "--xla_backend_optimization_level=0"
if "xla_backend_optimization_level" not in os.environ.get("XLA_FLAGS", ""):
  os.environ["XLA_FLAGS"] = f"{os.environ.get('XLA_FLAGS', '')} {O0}".strip()


def o3_env(env: dict | None = None) -> dict:
  """A copy of `env` (default: this process's) without the suite's -O0, for a subprocess bound by training."""
  env = dict(os.environ if env is None else env)
  flags = env.get("XLA_FLAGS", "").replace(O0, "").strip()
  env.pop("XLA_FLAGS", None)
  return {**env, "XLA_FLAGS": flags} if flags else env


# `@pytest.mark.o3`: a test bound by training (not by compiling) runs in a pytest process of its own at XLA's default
# -O3, as the user's programs do (brax's PPO test: 70 s at -O0, 43 s so, its startup included). Its fixtures are set up
# in the child, so a marked test should take only cheap ones (tmp_path). The child is marked by O3_CHILD.
O3_CHILD = "EDEN_JAX_TEST_O3_CHILD"


def pytest_configure(config):
  config.addinivalue_line("markers", "o3: bound by training; runs in a pytest process of its own at XLA -O3")


def pytest_pyfunc_call(pyfuncitem):
  if pyfuncitem.get_closest_marker("o3") is None or os.environ.get(O3_CHILD):
    return None  # pytest calls the test here
  import re
  import subprocess
  import sys

  env = o3_env()  # the level named, so that the child's conftest leaves it: XLA's default, -O3
  env["XLA_FLAGS"] = f"{env.get('XLA_FLAGS', '')} --xla_backend_optimization_level=3".strip()
  proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-n", "0", "-p", "no:cacheprovider", "--durations=0",
                         pyfuncitem.nodeid], cwd=pyfuncitem.config.rootpath, env={**env, O3_CHILD: "1"},
                        capture_output=True, text=True, timeout=1800, check=False)
  if proc.returncode != 0 or not re.search(r"^1 passed", proc.stdout, re.MULTILINE):  # (not skipped, not deselected)
    pytest.fail(f"{pyfuncitem.nodeid} at -O3, in its own process, exited {proc.returncode}:\n"
                f"{proc.stdout[-6000:]}\n{proc.stderr[-2000:]}", pytrace=False)
  return True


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


# One tiny trained run for the tests that only read one (load_run, render, damaged run directories), trained once
# per worker process: open_room, 2 seeds, checkpoints at 128 and 256 env steps, an 8-episode eval.json. Tests that
# change files copy it first (`shutil.copytree`).
TINY_RUN_FLAGS = ["--scene", "open_room", "--num-envs", "8", "--rollout-length", "8", "--minibatch-size", "32",
                  "--iterations-per-call", "2", "--checkpoint-every", "1", "--eval-episodes", "8", "--max-steps",
                  "50", "--num-seeds", "2"]


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory):
  from eden_jax import train

  run = tmp_path_factory.mktemp("shared") / "tiny"
  assert train.main(["--run-dir", str(run), *TINY_RUN_FLAGS, "--total-steps", "256"]) == 0
  return run
