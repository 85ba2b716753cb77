"""Export runs and record each one's parity with its JAX policy and its files' sizes:

    python tools/export_parity.py RUN_DIR [RUN_DIR ...] [--steps 1000] [--out experiments/results/]

For every run: `python -m eden_jax.export RUN_DIR --check STEPS` (into RUN_DIR/export), then one record
``export_parity_<device>.json`` with, per run, its scene, modality, policy, encoder, the largest difference between
the exported controller's action and the JAX policy's over STEPS recorded steps, and the ONNX files' sizes.
Parity does not depend on how far a run trained, so tiny runs serve. With ``--closed-loop EPISODES`` each run's
env is also driven for EPISODES episodes by the exported controller and by the JAX policy (the same episodes), and
the record is ``export_closed_loop_<device>.json`` with both success rates (a trained run serves there).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from eden_jax import export  # noqa: E402
from eden_jax.bench import _device_record, _write, device_tag  # noqa: E402


def main(argv: list[str] | None = None) -> int:
  p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
  p.add_argument("runs", nargs="+", type=Path)
  p.add_argument("--steps", type=int, default=1000)
  p.add_argument("--closed-loop", type=int, default=0, metavar="EPISODES")
  p.add_argument("--out", type=Path, default=Path("experiments/results"))
  args = p.parse_args(argv)
  rows = []
  for run in args.runs:
    try:
      out = export.export_run(run)
      par = export.check_parity(run, out, args.steps)
      loop = export.closed_loop(run, out, args.closed_loop) if args.closed_loop else None
    except export.ExportError as e:
      print(f"error: {run}: {e}", file=sys.stderr)
      return 2
    card = json.loads((out / export.CARD).read_text())
    rows.append({"run": str(run), "scene": card["scene"], "modality": card["modality"], "policy": card["policy"],
                 "tier": card["tier"], "encoder": card["encoder"] is not None, "steps": par["steps"],
                 "max_abs_action_difference": par["max_abs_action_difference"],
                 "files_bytes": {f: (out / f).stat().st_size for f in card["files"].values()},
                 "env_steps_per_seed": card["env_steps_per_seed"], "test_success_rate": card["test_success_rate"],
                 **({"closed_loop": loop} if loop else {})})
    print(f"{run}: {card['scene']} / {card['modality']} ({card['policy']}, encoder {card['encoder'] is not None}): "
          f"largest action difference {par['max_abs_action_difference']:.2e} over {par['steps']} steps")
  rec = {**_device_record(), "benchmark": "ONNX export parity: exported controller vs the JAX policy", "rows": rows}
  _write(args.out, f"export_{'closed_loop' if args.closed_loop else 'parity'}_{device_tag(rec)}", rec)
  return 0


if __name__ == "__main__":
  sys.exit(main())
