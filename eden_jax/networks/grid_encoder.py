"""The grid-cell encoder: landmark sightings + velocity -> predicted grid code + heading.

MiniWorld tier (paper, "Grid Cell Encoder and Training"): MLP 128, 128 (ELU)
-> LSTM with 72 units -> MLP 256, 256 (ELU) -> 74 with tanh (72 grid cells and
[sin, cos] of the heading). The Gazebo tier (`GAZEBO_ENCODER`): GELU and
LayerNorm, 512 / 256 in, 256 / 256 out with 20 % dropout.

Initial state. The paper sets h0 = 0.8 g0 + 0.2 theta0 with g0 the 72-d grid
code at the episode's start and theta0 its heading. The heading code is 2-d
([sin, cos]); we tile it over the 72 units (36 copies of [sin, cos]), so each
unit starts at 0.8 g0_i + 0.2 hd0_(i mod 2); the LSTM cell state c0 is zero.
The carry lives per env and is reset to this state at every episode start
(`reset_carry`), inside the jitted rollout.
"""

from __future__ import annotations

import dataclasses
from typing import Callable, Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp


@dataclasses.dataclass(frozen=True)
class EncoderConfig:
  """Encoder architecture (defaults: the paper's MiniWorld encoder)."""

  hidden_in: tuple[int, ...] = (128, 128)
  """Widths of the input MLP."""
  lstm_size: int = 72
  """LSTM units (= grid cells, so that h0 can be set from the grid code)."""
  hidden_out: tuple[int, ...] = (256, 256)
  """Widths of the output MLP."""
  activation: str = "elu"
  """elu | gelu."""
  layer_norm: bool = False
  """LayerNorm after each hidden layer."""
  dropout: float = 0.0
  """Dropout rate in the output MLP (training only)."""
  output_size: int = 74
  """72 grid cells + [sin, cos] of the heading."""


MINIWORLD_ENCODER = EncoderConfig()
GAZEBO_ENCODER = EncoderConfig(hidden_in=(512, 256), hidden_out=(256, 256), activation="gelu", layer_norm=True,
                               dropout=0.2)

_ACTIVATIONS: dict[str, Callable] = {"elu": nn.elu, "gelu": nn.gelu}


class GridEncoder(nn.Module):
  """One step: (carry, x [..., in]) -> (carry, prediction [..., 74] in [-1, 1]).

  `part` runs one piece, with the same parameters: "in" the input MLP
  (x -> LSTM input, any leading dims), "cell" the LSTM ((carry, z) ->
  (carry, h)), "out" the output MLP and head (h -> prediction). Only the cell
  is recurrent, so `unroll` applies the two MLPs to whole sequences at once and
  scans the cell alone: two matrix products per time step instead of seven.
  """

  cfg: EncoderConfig = MINIWORLD_ENCODER

  @nn.compact
  def __call__(self, carry, x, train: bool = False, part: str = "step"):
    if self.cfg.activation not in _ACTIVATIONS:
      raise ValueError(f"unknown encoder activation {self.cfg.activation!r}; choose {', '.join(_ACTIVATIONS)}")
    if part == "in":
      return self._in(x)
    if part == "cell":
      return self._cell(carry, x)
    if part == "out":
      return self._out(x, train)
    if part != "step":
      raise ValueError(f"unknown encoder part {part!r}; choose step, in, cell, out")
    carry, y = self._cell(carry, self._in(x))
    return carry, self._out(y, train)

  def _in(self, x):
    cfg, act = self.cfg, _ACTIVATIONS[self.cfg.activation]
    for i, w in enumerate(cfg.hidden_in):
      x = nn.Dense(w, name=f"in_{i}")(x)
      x = act(nn.LayerNorm(name=f"in_ln_{i}")(x) if cfg.layer_norm else x)
    return x

  def _cell(self, carry, z):
    return nn.OptimizedLSTMCell(self.cfg.lstm_size, name="lstm")(carry, z)

  def _out(self, y, train):
    cfg, act = self.cfg, _ACTIVATIONS[self.cfg.activation]
    for i, w in enumerate(cfg.hidden_out):
      y = nn.Dense(w, name=f"out_{i}")(y)
      y = act(nn.LayerNorm(name=f"out_ln_{i}")(y) if cfg.layer_norm else y)
      if cfg.dropout > 0:
        y = nn.Dropout(cfg.dropout, deterministic=not train, name=f"out_dropout_{i}")(y)
    return jnp.tanh(nn.Dense(cfg.output_size, name="head")(y))


def initial_carry(grid0: jnp.ndarray, hd0: jnp.ndarray, lstm_size: int = 72):
  """The paper's initial state: (c0, h0) = (0, 0.8 g0 + 0.2 tile(hd0)); shapes [..., lstm_size].

  `grid0` [..., 72] is the start's grid code, `hd0` [..., 2] its [sin, cos].
  """
  if grid0.shape[-1] != lstm_size:
    raise ValueError(f"h0 needs a grid code of {lstm_size} cells, got {grid0.shape[-1]}")
  reps = lstm_size // hd0.shape[-1]
  h0 = 0.8 * grid0 + 0.2 * jnp.tile(hd0, (1,) * (hd0.ndim - 1) + (reps,))
  return jnp.zeros_like(h0), h0


def reset_carry(carry, done: jnp.ndarray, grid0: jnp.ndarray, hd0: jnp.ndarray):
  """`carry` where not `done` [...], the initial carry of the new episode where it is."""
  fresh = initial_carry(grid0, hd0, carry[1].shape[-1])
  pick = lambda new, old: jnp.where(done[..., None] > 0, new, old)
  return jax.tree.map(pick, fresh, carry)


def unroll(encoder: GridEncoder, params, carry, inputs: jnp.ndarray, dones: jnp.ndarray, grid0: jnp.ndarray,
           hd0: jnp.ndarray, dropout_key: jax.Array | None = None):
  """Runs the encoder over a time-major sequence [T, B, in], resetting the carry where dones[t] [T, B].

  `dones[t]` marks that step t starts a new episode, whose start code is
  grid0[t], hd0[t] ([T, B, 72], [T, B, 2]). With a `dropout_key` the encoder
  runs in training mode (dropout on). The input and output MLPs see the whole
  sequence in one call; only the LSTM cell is scanned. Returns (final carry,
  predictions [T, B, 74]), the same as stepping the encoder through time.
  """
  z = encoder.apply(params, None, inputs, part="in")

  def step(c, xs):
    z_t, d, g0, h0 = xs
    return encoder.apply(params, reset_carry(c, d, g0, h0), z_t, part="cell")

  carry, hs = jax.lax.scan(step, carry, (z, dones, grid0, hd0))
  if dropout_key is None:
    return carry, encoder.apply(params, None, hs, part="out")
  return carry, encoder.apply(params, None, hs, train=True, part="out", rngs={"dropout": dropout_key})


def count_params(params) -> int:
  return int(sum(x.size for x in jax.tree.leaves(params)))


def init_encoder(key, cfg: EncoderConfig = MINIWORLD_ENCODER, input_size: int = 40):
  """(module, params) for inputs of `input_size` (40: the landmarks modality)."""
  enc = GridEncoder(cfg)
  carry = (jnp.zeros((1, cfg.lstm_size)), jnp.zeros((1, cfg.lstm_size)))
  # Jitted: one compile instead of one per op of the init (~70 of them, ~3.5 s on a 2-core CPU).
  return enc, jax.jit(enc.init)(key, carry, jnp.zeros((1, input_size)))


__all__: Sequence[str] = ("EncoderConfig", "GridEncoder", "MINIWORLD_ENCODER", "GAZEBO_ENCODER", "initial_carry",
                          "reset_carry", "unroll", "count_params", "init_encoder")
