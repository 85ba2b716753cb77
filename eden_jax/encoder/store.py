"""Trained encoders on disk: a folder with ``encoder.json`` and ``params.npz``.

``encoder.json`` holds the architecture (`EncoderConfig`), the input and
output sizes, the scene it was trained in and how (steps, losses);
``params.npz`` holds every parameter under its flax path ("params/lstm/hi/kernel").
`load_encoder` rebuilds the module from the JSON, checks every stored array
against the shapes that architecture has, and checks the sizes against what
the caller will feed it; anything else is an `EncoderCheckpointError` that
names the folder and the mismatch.

Both the supervised pipeline (``python -m eden_jax.encoder train``) and the
online mode (``python -m eden_jax.train --encoder online``, into
``RUN_DIR/encoder``) write this format, so either can be evaluated drop-in.
"""

from __future__ import annotations

import dataclasses
import json
import zipfile
from pathlib import Path

import jax
import numpy as np
from flax import traverse_util

import eden_jax
from eden_jax.atomic_write import write_atomic
from eden_jax.networks.grid_encoder import EncoderConfig, GridEncoder, init_encoder


class EncoderCheckpointError(ValueError):
  """An encoder folder that cannot be used; the message names it and the problem."""


def save_encoder(path: str | Path, params, cfg: EncoderConfig, input_size: int, scene: str, **meta) -> Path:
  """Writes `params` and their description into the folder `path` (replacing an older save)."""
  path = Path(path)
  path.mkdir(parents=True, exist_ok=True)
  flat = traverse_util.flatten_dict(jax.device_get(params), sep="/")
  tmp = path / "params.tmp.npz"
  np.savez(tmp, **{k: np.asarray(v) for k, v in flat.items()})
  record = {"config": dataclasses.asdict(cfg), "input_size": int(input_size), "output_size": cfg.output_size,
            "scene": scene, "eden_jax": eden_jax.__version__, **meta}
  tmp.replace(path / "params.npz")
  write_atomic(path / "encoder.json", json.dumps(record, indent=1) + "\n")
  return path


def load_encoder(path: str | Path, input_size: int | None = None, output_size: int | None = None):
  """(module, params, record) of the encoder in folder `path`.

  `input_size` / `output_size`: what the caller feeds it and reads from it
  (e.g. 40 = 38 landmark features + velocity; 74 = 72 cells + heading);
  None skips that check.
  """
  path = Path(path)
  js, npz = path / "encoder.json", path / "params.npz"
  if not path.is_dir() or not js.is_file() or not npz.is_file():
    raise EncoderCheckpointError(f"encoder {path}: expected a folder with encoder.json and params.npz")
  try:
    record = json.loads(js.read_text())
    raw = dict(record["config"])
    for k in ("hidden_in", "hidden_out"):
      raw[k] = tuple(raw[k])
    cfg = EncoderConfig(**raw)
    stored_in = int(record["input_size"])
  except (ValueError, KeyError, TypeError) as e:  # truncated or overwritten: not JSON, not UTF-8, fields missing
    raise EncoderCheckpointError(f"encoder {path}: encoder.json is unreadable ({e!r})") from None
  try:
    with np.load(npz) as f:
      arrays = {k: f[k] for k in f.files}
  except (zipfile.BadZipFile, ValueError, OSError, EOFError) as e:
    raise EncoderCheckpointError(f"encoder {path}: params.npz is truncated or not an .npz file ({e})") from None
  # Only the architecture's shapes are needed: eval_shape traces the init without running it (run op by op, the
  # init compiled each of its ~70 small ops, ~3.5 s a load on a 2-core CPU).
  module = GridEncoder(cfg)
  template = jax.eval_shape(lambda key: init_encoder(key, cfg, stored_in)[1], jax.random.PRNGKey(0))
  expect = {k: v.shape for k, v in traverse_util.flatten_dict(template, sep="/").items()}
  missing = sorted(set(expect) - set(arrays))
  extra = sorted(set(arrays) - set(expect))
  if missing or extra:
    raise EncoderCheckpointError(
        f"encoder {path}: params.npz does not match the architecture in encoder.json "
        f"(missing {missing[:3]}, unexpected {extra[:3]})")
  wrong = [f"{k} has shape {arrays[k].shape}, the architecture in encoder.json needs {shape}"
           for k, shape in sorted(expect.items()) if arrays[k].shape != shape]
  if wrong:
    more = f" (and {len(wrong) - 3} more)" if len(wrong) > 3 else ""
    raise EncoderCheckpointError(f"encoder {path}: parameter {'; '.join(wrong[:3])}{more}")
  if input_size is not None and stored_in != input_size:
    raise EncoderCheckpointError(
        f"encoder {path} takes {stored_in} inputs, but this env gives {input_size} "
        f"(landmark features + velocity of scene {record.get('scene')!r} vs this scene)")
  if output_size is not None and cfg.output_size != output_size:
    raise EncoderCheckpointError(
        f"encoder {path} predicts {cfg.output_size} values, but this env's grid code + heading has {output_size}")
  params = traverse_util.unflatten_dict({k: jax.numpy.asarray(v) for k, v in arrays.items()}, sep="/")
  return module, params, record
