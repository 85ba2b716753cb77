"""Orbax checkpoints of a whole training state (a TrainState of all seeds, or the supervised encoder's) plus the
config that made it, in a run directory's checkpoints/.

Saves are synchronous and orbax writes each step to a temporary folder that is
renamed when complete, so a run killed at any moment leaves the previous
checkpoint intact; two are kept.
"""

from __future__ import annotations

import json
from pathlib import Path

import jax
import orbax.checkpoint as ocp

from eden_jax.ppo.config import TrainConfig


def manager(run_dir: str | Path) -> ocp.CheckpointManager:
  """The checkpoints of the run in `run_dir` (its checkpoints/ folder, created when missing; two kept)."""
  return ocp.CheckpointManager(
      Path(run_dir).absolute() / "checkpoints",
      options=ocp.CheckpointManagerOptions(max_to_keep=2, create=True, enable_async_checkpointing=False),
  )


def save(mngr: ocp.CheckpointManager, env_steps: int, state, cfg: TrainConfig | None = None) -> None:
  """Checkpoint `state` under the number of env steps per seed it has trained (or the updates it has made),
  with `cfg` beside it when given."""
  # Save host copies: the caller's device buffers are donated to the next training call. Whole arrays, so
  # that the checkpoint restores on any device count. With several hosts no process holds every shard:
  # orbax writes the sharded arrays, coordinating the processes, once (the save is synchronous).
  if jax.process_count() == 1:
    state = jax.device_get(state)
  parts = {"state": ocp.args.StandardSave(state)}
  if cfg is not None:
    parts["config"] = ocp.args.JsonSave(json.loads(cfg.to_json()))
  mngr.save(env_steps, args=ocp.args.Composite(**parts))


def restore(mngr: ocp.CheckpointManager, like, step: int | None = None):
  """(env steps, state) of the latest (or given) checkpoint; `like` gives the tree structure and shapes: arrays,
  or shapes alone (`jax.eval_shape`, `Trainer.abstract_seeds`), whose leaves are put on the default device."""
  step = mngr.latest_step() if step is None else step
  if step is None:
    return None, None
  device = jax.sharding.SingleDeviceSharding(jax.devices()[0])

  def template(x):
    x = ocp.utils.to_shape_dtype_struct(x)
    # Without a sharding orbax would place the array as it was saved, on a device this machine may not have.
    if getattr(x, "sharding", None) is not None:
      return x
    return jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=device)

  abstract = jax.tree.map(template, like)
  out = mngr.restore(step, args=ocp.args.Composite(state=ocp.args.StandardRestore(abstract)))
  return step, out["state"]
