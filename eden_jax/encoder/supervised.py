"""The paper's sequential pipeline, step 2: the encoder trained by MSE on recorded windows.

Each gradient step draws `batch` sub-sequences: a random window, a random
length L in [min_length, max_length] and a random offset into the window. The
carry starts from the paper's h0 built from the ground-truth code at the
sub-sequence's first step and is reset the same way wherever an episode starts
inside it (`starts`). Sequences are padded to max_length and the loss
(mean squared error over the 74 outputs) counts only their first L steps, so
one compiled step serves every length.

All of this is pure and jitted; `fit` (the loop with logging, checkpoints and
resume) lives in `eden_jax.encoder_cli`.
"""

from __future__ import annotations

import dataclasses
import functools

import flax.struct
import jax
import jax.numpy as jnp
import optax

from eden_jax.networks.grid_encoder import GridEncoder, initial_carry, unroll


@dataclasses.dataclass(frozen=True)
class SupervisedConfig:
  """How the encoder is trained on a dataset."""

  steps: int = 2000
  """Gradient steps."""
  batch: int = 64
  """Sub-sequences per gradient step."""
  min_length: int = 20
  """Shortest sub-sequence."""
  max_length: int = 200
  """Longest sub-sequence (at most the dataset's window length)."""
  learning_rate: float = 1e-3
  """Adam step size."""
  max_grad_norm: float = 1.0
  """Global gradient-norm clip."""
  steps_per_call: int = 50
  """Gradient steps per compiled call (logs and checkpoints come between calls)."""
  darkness: float = 0.0
  """Fraction of sub-sequences whose landmark features are zeroed from a random step on (0: the paper's
  training; > 0 asks the encoder to carry its map through stretches without landmarks)."""


@flax.struct.dataclass
class SupervisedState:
  params: dict
  opt_state: optax.OptState
  rng: jax.Array
  step: jax.Array


def make_optimizer(cfg: SupervisedConfig):
  return optax.chain(optax.clip_by_global_norm(cfg.max_grad_norm), optax.adam(cfg.learning_rate))


def sample_batch(key, data: dict, batch: int, min_length: int, max_length: int, darkness: float = 0.0) -> dict:
  """Time-major padded sub-sequences [max_length, batch, ...] with a validity mask.

  With `darkness` > 0 that fraction of them has its landmark features (all
  inputs but the last two, the velocity) zeroed from a random step on.
  """
  n, t_win = data["inputs"].shape[:2]
  k_i, k_l, k_o, k_d, k_t = jax.random.split(key, 5)
  idx = jax.random.randint(k_i, (batch,), 0, n)
  length = jax.random.randint(k_l, (batch,), min_length, max_length + 1)
  offset = jax.random.randint(k_o, (batch,), 0, t_win - length + 1)  # offset + length <= t_win
  t = jnp.arange(max_length)
  times = jnp.minimum(offset[:, None] + t[None, :], t_win - 1)  # [batch, max_length]
  take = lambda a: jnp.swapaxes(a[idx[:, None], times], 0, 1)
  starts = take(data["starts"]).astype(jnp.float32).at[0].set(1.0)  # h0 at every sub-sequence's start
  inputs = take(data["inputs"])
  if darkness > 0:
    dark = jax.random.uniform(k_d, (batch,)) < darkness
    dark_from = jax.random.randint(k_t, (batch,), 0, length)
    off = dark[None, :] & (t[:, None] >= dark_from[None, :])  # [max_length, batch]
    keep = jnp.concatenate([jnp.broadcast_to(~off[..., None], off.shape + (inputs.shape[-1] - 2,)),
                            jnp.ones(off.shape + (2,), bool)], axis=-1)
    inputs = jnp.where(keep, inputs, 0.0)
  return {"inputs": inputs, "targets": take(data["targets"]), "starts": starts,
          "mask": (t[:, None] < length[None, :]).astype(jnp.float32)}


def sequence_loss(encoder: GridEncoder, params, seq: dict, grid_cells: int, dropout_key=None, carry=None):
  """Masked MSE of the encoder's predictions over time-major sequences; (loss, predictions).

  The carry starts from `carry`, or (None) from the paper's h0 of the first step's target.
  """
  tgt = seq["targets"]
  if carry is None:
    carry = initial_carry(tgt[0, :, :grid_cells], tgt[0, :, grid_cells:], encoder.cfg.lstm_size)
  _, pred = unroll(encoder, params, carry, seq["inputs"], seq["starts"], tgt[..., :grid_cells],
                   tgt[..., grid_cells:], dropout_key)
  err = jnp.mean((pred - tgt) ** 2, axis=-1)
  mask = seq.get("mask", jnp.ones_like(err))
  return jnp.sum(err * mask) / jnp.maximum(jnp.sum(mask), 1.0), pred


@functools.partial(jax.jit, static_argnames=("encoder", "cfg", "tx", "grid_cells", "num_steps"))
def train_steps(state: SupervisedState, data: dict, count=None, *, encoder: GridEncoder, cfg: SupervisedConfig, tx,
                grid_cells: int, num_steps: int):
  """Up to `num_steps` gradient steps in one program; returns (state, per-step losses [num_steps]).

  Only the first `count` steps run (a traced integer; default all): the rest leave the state as it is and
  report a NaN loss. Calls of any length up to `num_steps` thus share one compilation (a last call shorter
  than the others does not compile a second program)."""
  dropout = encoder.cfg.dropout > 0
  count = num_steps if count is None else count

  def one(s, _):
    rng, k_b, k_d = jax.random.split(s.rng, 3)
    seq = sample_batch(k_b, data, cfg.batch, cfg.min_length, cfg.max_length, cfg.darkness)
    loss_fn = lambda p: sequence_loss(encoder, p, seq, grid_cells, k_d if dropout else None)[0]
    loss, grads = jax.value_and_grad(loss_fn)(s.params)
    updates, opt_state = tx.update(grads, s.opt_state, s.params)
    return SupervisedState(optax.apply_updates(s.params, updates), opt_state, rng, s.step + 1), loss

  def skip(s, _):
    return s, jnp.full((), jnp.nan, jnp.float32)

  body = lambda s, i: jax.lax.cond(i < count, one, skip, s, i)
  return jax.lax.scan(body, state, jnp.arange(num_steps))


@functools.partial(jax.jit, static_argnames=("encoder", "grid_cells"))
def predict_windows(encoder: GridEncoder, params, inputs, targets, starts, grid_cells: int):
  """Predictions [N, T, 74] over whole windows [N, T, ...] (carry from the paper's h0 at each start)."""
  sw = lambda a: jnp.swapaxes(a, 0, 1)
  seq = {"inputs": sw(inputs), "targets": sw(targets), "starts": sw(starts).astype(jnp.float32)}
  loss, pred = sequence_loss(encoder, params, seq, grid_cells)
  return loss, sw(pred)
