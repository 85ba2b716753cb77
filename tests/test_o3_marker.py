"""The suite's `o3` marker (tests/conftest.py): a marked test runs in a pytest process of its own at XLA's -O3."""

import os

import pytest
from conftest import O0, O3_CHILD


@pytest.mark.o3
def test_a_test_marked_o3_runs_in_a_process_of_its_own_at_o3():
  # Run in the suite's process, it would find neither the child's mark nor the level: it would fail.
  assert os.environ.get(O3_CHILD) == "1"
  flags = os.environ["XLA_FLAGS"]
  assert "--xla_backend_optimization_level=3" in flags and O0 not in flags
  import jax

  assert float(jax.jit(lambda x: x * 2.0)(1.5)) == 3.0  # and jax runs there with those flags
