"""map_masked_rows against the dense computation, for every count of selected rows."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from eden_jax.masked_rows import map_masked_rows


def _fn(rows):
  # Row-wise, with a pytree in and out and a non-float leaf.
  return {"sum": jnp.sum(rows["x"], axis=-1) * rows["k"], "id": rows["k"].astype(jnp.int32) + 1}


@pytest.mark.parametrize("selected", [0, 1, 3, 4, 9, 16])
def test_selected_rows_equal_the_dense_result_and_the_rest_are_zero(selected):
  rng = np.random.default_rng(selected)
  b, chunk = 16, 4
  rows = {"x": jnp.asarray(rng.normal(size=(b, 5)), jnp.float32), "k": jnp.arange(b, dtype=jnp.float32)}
  mask = np.zeros(b, bool)
  mask[rng.choice(b, selected, replace=False)] = True
  got = jax.jit(lambda m: map_masked_rows(_fn, m, chunk, rows))(jnp.asarray(mask))
  dense = _fn(rows)
  for k in dense:
    ref = np.where(mask, np.asarray(dense[k]), 0)
    np.testing.assert_array_equal(np.asarray(got[k]), ref)


@pytest.mark.parametrize("selected", [0, 5, 16])
def test_with_a_base_the_unselected_rows_are_the_bases(selected):
  rng = np.random.default_rng(10 + selected)
  b, chunk = 16, 4
  rows = {"x": jnp.asarray(rng.normal(size=(b, 5)), jnp.float32), "k": jnp.arange(b, dtype=jnp.float32)}
  base = {"sum": jnp.asarray(rng.normal(size=b), jnp.float32), "id": jnp.full((b,), -7, jnp.int32)}
  mask = np.zeros(b, bool)
  mask[rng.choice(b, selected, replace=False)] = True
  got = jax.jit(lambda m, base: map_masked_rows(_fn, m, chunk, rows, base=base))(jnp.asarray(mask), base)
  dense = _fn(rows)
  for k in dense:
    np.testing.assert_array_equal(np.asarray(got[k]), np.where(mask, np.asarray(dense[k]), np.asarray(base[k])))


def test_under_vmap_each_batch_element_keeps_its_own_rows():
  b, chunk = 8, 3
  x = jnp.asarray(np.random.default_rng(0).normal(size=(2, b, 4)), jnp.float32)
  masks = jnp.asarray([[1, 0, 0, 0, 0, 0, 0, 0], [1, 1, 1, 1, 1, 1, 1, 0]], bool)  # 1 chunk and 3 chunks
  f = lambda r: jnp.max(r, axis=-1)
  got = jax.jit(jax.vmap(lambda m, xs: map_masked_rows(f, m, chunk, xs)))(masks, x)
  np.testing.assert_array_equal(np.asarray(got), np.where(np.asarray(masks), np.asarray(jnp.max(x, -1)), 0.0))


def test_chunk_must_be_positive():
  with pytest.raises(ValueError, match="chunk"):
    map_masked_rows(lambda r: r, jnp.ones(2, bool), 0, jnp.ones(2))
