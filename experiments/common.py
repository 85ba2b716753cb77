"""What the experiment scripts share: the device tag of result files, run folders that resume, the modality
figure's scenarios, modalities and budgets, and the paper's findings that results are put beside."""

from __future__ import annotations

import os
import sys
import shutil
from pathlib import Path

import jax

from eden_jax import bench

# The modality figure (paper Fig. 3): every scenario x modality, at the paper's env steps per seed, >= 5 seeds.
SCENARIOS = ("open_room", "complex_room", "office_open", "office_complex")
MODALITIES = ("grid", "position", "detector", "image")
BUDGET = {"open_room": 20e6, "complex_room": 120e6, "office_open": 1e6, "office_complex": 1e6}
FIGURE_SEEDS = 5
MODALITY_FIGURE = "modality comparison (paper Fig. 3)"  # the figure name its report lines carry

# The paper's findings per (scenario, method); None: every method (its Fig. 3 and text; the bars themselves are
# not given as numbers).
PAPER_FINDINGS = {
    ("open_room", None): "all modalities solve it near instantly (raw pixels: unstable training)",
    ("complex_room", "grid"): "> 94 % success (EDEN, learned grid cells)",
    ("complex_room", "position"): "0 successful episodes",
    ("complex_room", "detector"): "fails: never learns beyond swivelling",
    ("complex_room", "image"): "succeeds, learns slowly",
    ("office_open", None): "all modalities solve it near instantly",
    ("office_complex", "grid"): "> 94 %, comparable to the detector at 1 M steps",
    ("office_complex", "position"): "fails",
    ("office_complex", "detector"): "swiftest and most stable (with LiDAR and the recurrent policy)",
    ("office_complex", "image"): "succeeds",
}


def paper_finding(scene: str, method: str) -> str:
  return PAPER_FINDINGS.get((scene, method)) or PAPER_FINDINGS.get((scene, None), "")


def this_machine() -> dict:
  """This machine's row for `device_tag`."""
  return {"platform": jax.default_backend(), "device": jax.devices()[0].device_kind, "cpu_count": os.cpu_count()}


def device_tag(row: dict | None = None) -> str:
  """The device part of a results file name (`eden_jax.bench.device_tag`): of this machine, or of a line of a
  run's devices.jsonl (`eden_jax.train.training_devices`)."""
  return bench.device_tag(row or this_machine())


def prepare_run(run_dir: Path, resume: bool) -> bool:
  """True when `run_dir` holds a run to continue (`resume` asked and a config is there); otherwise empties it
  for a fresh run and returns False."""
  if resume and (run_dir / "config.json").exists():
    return True
  shutil.rmtree(run_dir, ignore_errors=True)
  return False


def train_run(run_dir: Path, resume: bool, train_args=(), **fields) -> int:
  """Train the config `eden_jax.preset(**fields)` in `run_dir` (or resume the run there), with the CLI's progress
  bar and summary (`eden_jax.train.train`); `train_args`: the script's pass-through training flags, applied on
  top (on a resume, only what a resume may change). The exit code: 2 for a config that cannot run."""
  from eden_jax import api, config_cli, train
  from eden_jax.ppo.config import TrainConfig

  extra = config_cli.parse_fields(TrainConfig, train_args)
  try:
    if resume:
      cfg = api.resume_config(run_dir, **extra)
    else:
      fields = {**fields, **extra, "run_dir": str(run_dir)}
      cfg = api.preset(fields.pop("preset", "fast"), **fields)
  except api.ConfigError as e:
    print(f"error: {e}", file=sys.stderr)
    return 2
  return train.train(cfg, resume)


def training_failure(scene: str, modality: str, rc: int) -> str:
  """What an experiment script says when `train_run` returned `rc` != 0 (130: stopped by a signal, its
  checkpoint kept)."""
  why = "stopped by a signal: run it again with --resume to go on from its checkpoint" if rc == 130 else \
      f"training failed with exit code {rc}"
  return f"{scene}/{modality}: {why}"
