"""XLA's quickest compiles for a --smoke run, asked for before JAX starts (so this module imports no JAX).

A smoke run is mostly compiling: on a 2-core CPU the encoder pipeline's stages spend about two thirds of their time
in XLA. At its tiny sizes the slower code of LLVM's -O0 costs less than the optimizer does (a compile of the env's
rollout: ~1.6 -> ~1.1 s). Only LLVM's optimizations change; the programs compute the same things.

XLA reads XLA_FLAGS once per process, when it starts: a script calls `compile_fast_for_smoke()` before its first
`import jax` to get the flag itself, and the subprocesses it starts inherit it. Called later (a test calling a
script's `main` in a process that has compiled already), only those subprocesses get it.
"""

from __future__ import annotations

import os

FLAG = "--xla_backend_optimization_level=0"


def compile_fast_for_smoke() -> None:
  """Adds `FLAG` to XLA_FLAGS, unless XLA_FLAGS sets an optimization level already."""
  flags = os.environ.get("XLA_FLAGS", "")
  if "xla_backend_optimization_level" not in flags:
    os.environ["XLA_FLAGS"] = f"{flags} {FLAG}".strip()
