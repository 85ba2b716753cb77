"""XLA's quickest compiles for a --smoke run, asked for before JAX starts (so this module imports no JAX).

A smoke run is mostly compiling: on a 2-core CPU the encoder pipeline's stages spend about two thirds of their time
in XLA. At its tiny sizes the slower code of LLVM's -O0 costs less than the optimizer does (a compile of the env's
rollout: ~1.6 -> ~1.1 s). Only LLVM's optimizations change: the same computation, up to floating-point rounding.

XLA reads XLA_FLAGS once per process, when it starts: a script calls `compile_fast_if_smoke(__name__)` before its
first `import jax`, and the subprocesses it starts inherit the flag. A process whose JAX has started already (a test
calling a script's `main`) can still hand the flag to the processes it starts: `fast_compile_env`.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Mapping

FLAG = "--xla_backend_optimization_level=0"


def fast_compile_env(env: Mapping[str, str]) -> dict[str, str]:
  """A copy of the environment `env` whose XLA_FLAGS hold `FLAG` (unless they set an optimization level already)."""
  flags = env.get("XLA_FLAGS", "")
  if "xla_backend_optimization_level" in flags:
    return dict(env)
  return {**env, "XLA_FLAGS": f"{flags} {FLAG}".strip()}


def compile_fast_if_smoke(module_name: str) -> None:
  """Puts `FLAG` into this process's XLA_FLAGS when the script `module_name` names runs as the program with
  --smoke (call it with `__name__` before `import jax`; a test importing the script changes nothing)."""
  if module_name == "__main__" and "--smoke" in sys.argv[1:]:
    os.environ["XLA_FLAGS"] = fast_compile_env(os.environ)["XLA_FLAGS"]
