"""A function of a batch's rows, computed only for the rows a mask selects (jittable, vmappable, exact).

Under `jit` shapes are static, so "render the terminal image of the envs whose
episode was truncated" would otherwise render all of them. `map_masked_rows`
gathers the selected rows in chunks of a fixed size and loops (`lax.while_loop`)
only as many chunks as the mask needs: its cost follows the number of selected
rows, and a step with none costs nothing but the bookkeeping. Under `vmap` (seeds
side by side) the loop runs as many chunks as the batch element that needs most.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def map_masked_rows(fn, mask: jax.Array, chunk: int, rows, base=None):
  """`fn(rows)` on the rows where `mask` (B,) is true, zeros on the others (or `base`'s rows).

  `rows` is a pytree of arrays with a leading batch axis B; `fn` maps such a pytree of `chunk` rows to a
  pytree of arrays with a leading axis of `chunk`; the result has those leaves with a leading axis of B.
  Row i of the result is exactly row i of `fn` applied to the whole batch (where `fn` is row-wise), for
  any number of selected rows: 0, fewer than `chunk`, several chunks' worth, all.

  `base`, a pytree of `fn`'s output structure with a leading axis B, gives the unselected rows instead of zeros:
  the result is ``where(mask, fn(rows), base)`` row by row, written by scattering only the selected rows into
  `base` (a step's resets: the envs that ended get a fresh episode, the others keep theirs, without a pass over
  the whole batch to pick between the two)."""
  if chunk < 1:
    raise ValueError(f"chunk must be >= 1, got {chunk}")
  b = mask.shape[0]
  # Selected rows first, then b (out of range: gathers clamp it, scatters drop it); padded by a chunk so
  # that every chunk's slice lies inside the index array.
  idx = jnp.concatenate([jnp.nonzero(mask, size=b, fill_value=b)[0], jnp.full((chunk,), b, jnp.int32)])
  count = jnp.sum(mask.astype(jnp.int32))
  take = lambda i: jax.tree.map(lambda a: a[jnp.minimum(i, b - 1)], rows)
  if base is None:
    shapes = jax.eval_shape(fn, take(idx[:chunk]))
    out = jax.tree.map(lambda s: jnp.zeros((b,) + s.shape[1:], s.dtype), shapes)
  else:
    out = base

  def body(carry):
    k, out = carry
    i = jax.lax.dynamic_slice_in_dim(idx, k * chunk, chunk)
    res = fn(take(i))
    return k + 1, jax.tree.map(lambda o, r: o.at[i].set(r, mode="drop"), out, res)

  return jax.lax.while_loop(lambda c: c[0] * chunk < count, body, (jnp.zeros((), jnp.int32), out))[1]
