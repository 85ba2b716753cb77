"""The trainer against the metrics it gave before a redesign of the training core (issue 65): three tiny CPU
configs (grid MLP, recurrent, online encoder), trained from the same seeds, give the metrics pinned in
tests/regression/reference.json by `tests/regression/make_reference.py` on the commit named there.

On the CPU that wrote the reference the numbers agree to the last bit; elsewhere XLA may round differently
(another instruction set), hence the small relative tolerance, and an absolute one of 1e-4 of the metric's
largest magnitude over its iterations: the policy loss is a mean of terms of both signs that nearly cancel
(-0.0015 where its terms are ~1e-2), so its rounding on another CPU is large relative to it (on a 2-core AMD EPYC
of family 26, AVX-512: at most 1.3e-7 absolute, 2.3e-4 relative, every other metric within 2e-5 relative). A
genuine change of what is computed moves them by far more (a different minibatch order, loss or normalization
changes the first iteration's losses at the 1e-3 level or beyond).
"""

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).resolve().parent / "regression"
REFERENCE = json.loads((HERE / "reference.json").read_text())


def _maker():
  spec = importlib.util.spec_from_file_location("make_reference", HERE / "make_reference.py")
  mod = importlib.util.module_from_spec(spec)
  spec.loader.exec_module(mod)
  return mod


@pytest.mark.parametrize("name", sorted(REFERENCE["configs"]))
def test_metrics_equal_the_commit_before_the_redesign(name):
  want = REFERENCE["configs"][name]
  got = _maker().metrics_of(name)
  assert sorted(got) == sorted(want), f"metrics differ in name from commit {REFERENCE['commit'][:10]}"
  for k in want:
    scale = float(np.max(np.abs(np.asarray(want[k], float)))) if np.size(want[k]) else 0.0
    np.testing.assert_allclose(np.asarray(got[k]), np.asarray(want[k]), rtol=2e-5, atol=max(1e-8, 1e-4 * scale),
                               err_msg=f"{name}: {k} differs from commit {REFERENCE['commit'][:10]}")
