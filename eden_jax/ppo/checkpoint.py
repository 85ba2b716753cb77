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

from eden_jax.ppo.config import ConfigError, TrainConfig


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


class CheckpointDamaged(ConfigError):
  """No checkpoint of a run directory could be read; the message names each one and what was wrong with it."""


DAMAGED_DIR = "checkpoints_damaged"


def _first_line(e: Exception) -> str:
  text = str(e).strip().splitlines()
  line = (text[0] if text else type(e).__name__).split(" See full TensorStore details")[0].rstrip(".")
  return line if len(line) <= 240 else line[:240] + "..."


def _quiet_abandoned_reads() -> None:
  """Silence what orbax's abandoned reads of a damaged checkpoint print: when one array fails, the reads of the
  others still in flight end after orbax has closed their asyncio loop, and each reaches `sys.unraisablehook`
  (Python's default prints it as a traceback on stderr: dozens of "RuntimeError: Event loop is closed"). The
  hook installed drops only those messages (a closed loop, a failed array read), for the rest of the process;
  everything else goes to the hook that was there. A read whose error nobody awaits any more is logged by
  asyncio's logger ("exception was never retrieved", or "unhandled exception during asyncio.run() shutdown" where
  orbax's loop is shut down with the read's task failed, each with its traceback): a filter there drops those of
  failed array reads (tensorstore's "... in OCDBT database", orbax's "... while reading array index")."""
  import logging
  import sys
  import warnings

  def abandoned(text: str) -> bool:
    return any(m in text for m in ("while reading array index", "Event loop is closed", "in OCDBT database"))

  previous = sys.unraisablehook
  if getattr(previous, "eden_jax_quiet", False):
    return
  # A read coroutine never started when its siblings failed: Python warns about it as the process exits.
  warnings.filterwarnings("ignore", message="coroutine '_read_array_index_and_device_put' was never awaited",
                          category=RuntimeWarning)
  unretrieved = ("exception was never retrieved", "unhandled exception during asyncio.run() shutdown")
  logging.getLogger("asyncio").addFilter(
      lambda record: not (any(m in record.getMessage() for m in unretrieved) and
                          (abandoned(record.getMessage()) or abandoned(str(record.exc_info and record.exc_info[1])))))

  def hook(unraisable):
    if abandoned(str(unraisable.exc_value)):
      return
    previous(unraisable)

  hook.eden_jax_quiet = True
  sys.unraisablehook = hook


def restore(mngr: ocp.CheckpointManager, like, step: int | None = None, *, set_aside: bool = False):
  """(env steps, state) of the latest (or given) checkpoint; `like` gives the tree structure and shapes: arrays,
  or shapes alone (`jax.eval_shape`, `Trainer.abstract_seeds`), whose leaves are put on the default device.
  (None, None) when there is none.

  A checkpoint that does not restore (a file of it truncated, overwritten or missing: orbax's reads check the
  data, so damage is an error, not wrong numbers) gives way to the one before it, with a warning on stderr;
  CheckpointDamaged when none restores. `set_aside` (a resume, which will write new checkpoints): the damaged
  ones move into checkpoints_damaged/ beside checkpoints/, kept for inspection, so that orbax neither lists them
  as the latest nor collides with them when it saves that step again."""
  import shutil
  import sys

  steps = sorted(mngr.all_steps(), reverse=True) if step is None else [step]
  if not steps:
    return None, None
  device = jax.sharding.SingleDeviceSharding(jax.devices()[0])

  def template(x):
    x = ocp.utils.to_shape_dtype_struct(x)
    # Without a sharding orbax would place the array as it was saved, on a device this machine may not have.
    if getattr(x, "sharding", None) is not None:
      return x
    return jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=device)

  abstract = jax.tree.map(template, like)
  _quiet_abandoned_reads()  # before the first read: a failing one's siblings report from other threads at once
  folder = Path(mngr.directory)
  damaged = []
  for s in steps:
    try:
      out = mngr.restore(s, args=ocp.args.Composite(state=ocp.args.StandardRestore(abstract)))
    except Exception as e:  # noqa: BLE001 (orbax and tensorstore raise ValueError, OSError, JSON, plain Exception)
      damaged.append(f"{folder / str(s)}: {_first_line(e)}")
      continue
    for d in damaged:
      print(f"warning: checkpoint {d}; it does not restore", file=sys.stderr)
    if damaged:
      print(f"warning: falling back to the checkpoint at step {s:,}", file=sys.stderr)
    if set_aside and damaged:
      aside = folder.parent / DAMAGED_DIR
      aside.mkdir(exist_ok=True)
      for bad in steps[:steps.index(s)]:
        target = aside / str(bad)
        n = 1
        while target.exists():
          target, n = aside / f"{bad}.{n}", n + 1
        shutil.move(str(folder / str(bad)), str(target))
        print(f"note: moved the damaged checkpoint {folder / str(bad)} to {target}", file=sys.stderr)
      mngr.reload()
    return s, out["state"]
  raise CheckpointDamaged("no checkpoint restores: " + "; ".join(damaged))
