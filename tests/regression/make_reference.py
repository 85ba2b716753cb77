"""Writes tests/regression/reference.json: the training metrics of three tiny CPU configs (grid MLP, recurrent,
online encoder) on the commit this is run on, for `tests/test_regression.py` to hold a later trainer to.

    python tests/regression/make_reference.py      # from the repository root, on the commit to pin

Run it on the commit before a change to the training core (issue 65's redesign); commit the JSON with that
commit's id in it. Never regenerate it on the changed code: that would make the test compare the code with
itself.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

# name -> (preset, TrainConfig overrides, iterations)
CONFIGS = {
    "grid_mlp": ("fast", dict(scene="open_room", modality="grid", num_envs=8, rollout_length=8, minibatch_size=32,
                              epochs=2, max_steps=50, num_seeds=2), 3),
    "recurrent": ("paper", dict(scene="open_room", modality="grid", policy="recurrent", num_envs=4, rollout_length=8,
                                minibatch_size=16, epochs=2, max_steps=50, num_seeds=2), 3),
    "online_encoder": ("fast", dict(scene="open_room", modality="grid", encoder="online", encoder_mix=(0.0, 0.5),
                                    num_envs=8, rollout_length=8, minibatch_size=32, epochs=2, max_steps=50,
                                    total_steps=8 * 8 * 3, num_seeds=2), 3),
}


def metrics_of(name: str) -> dict:
  """{metric: [[per seed] per iteration]} of config `name` trained `iterations` iterations from its seeds."""
  import jax
  import numpy as np

  from eden_jax.ppo.config import preset, validate
  from eden_jax.train import build_trainer

  preset_name, overrides, iterations = CONFIGS[name]
  cfg = preset(preset_name, "cpu", **overrides)
  validate(cfg)
  trainer = build_trainer(cfg)
  state = trainer.init_seeds(list(range(overrides.get("num_seeds", 1))))  # seeds 0, 1, ...: the same on any commit
  _, metrics = trainer.run(state, iterations)
  return {k: np.asarray(jax.device_get(v), np.float64).tolist() for k, v in sorted(metrics.items())}


def main() -> int:
  import jax

  from eden_jax.machine import cpu_model

  commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
  dirty = subprocess.run(["git", "status", "--porcelain", "eden_jax"], cwd=ROOT, capture_output=True,
                         text=True).stdout.strip()
  if dirty:
    print("error: eden_jax/ has uncommitted changes; the reference must come from a commit", file=sys.stderr)
    return 2
  record = {"commit": commit, "jax": jax.__version__, "platform": jax.default_backend(),
            "cpu": f"{os.cpu_count()}-core {cpu_model()}", "configs": {}}
  for name in CONFIGS:
    record["configs"][name] = metrics_of(name)
    print(f"{name}: {len(record['configs'][name])} metrics", flush=True)
  out = Path(__file__).with_name("reference.json")
  out.write_text(json.dumps(record, indent=1) + "\n")
  print(f"wrote {out} (commit {commit[:10]})")
  return 0


if __name__ == "__main__":
  sys.exit(main())
