"""Put a re-evaluated run's per-seed records into its committed result file.

``python -m eden_jax.evaluate RUN_DIR`` recomputes a finished run's own episodes (its evaluation key and
episode count) and writes fields added to eval.json since the run, e.g. success_by_shortest_path. This copies
them into the `ppo_*.json` written by ppo_ground_truth.py, after checking that every field the file already
had is unchanged (the same episodes):

    python experiments/merge_eval.py results/ppo_office_complex_detector_1M_cpu-2core.json RUN_DIR/eval.json
"""

from __future__ import annotations

import json
import sys


def main(argv=None) -> int:
  args = sys.argv[1:] if argv is None else argv
  if len(args) != 2:
    print(__doc__, file=sys.stderr)
    return 2
  result_path, eval_path = args
  result, ev = json.load(open(result_path)), json.load(open(eval_path))
  if len(result["per_seed"]) != len(ev["per_seed"]):
    print(f"error: {result_path} has {len(result['per_seed'])} seeds, {eval_path} {len(ev['per_seed'])}",
          file=sys.stderr)
    return 2
  for seed, (old, new) in enumerate(zip(result["per_seed"], ev["per_seed"])):
    changed = [k for k in old if old[k] != new.get(k)]
    if changed:
      print(f"error: seed {seed}: {', '.join(changed)} differ: not the same episodes", file=sys.stderr)
      return 2
  result["per_seed"] = ev["per_seed"]
  result["success_by_shortest_path_from"] = (
      "python -m eden_jax.evaluate RUN_DIR on the run's final checkpoint: its own evaluation starts, the same "
      "episodes, plus the success per band of shortest path (experiments/merge_eval.py)")
  with open(result_path, "w") as f:
    f.write(json.dumps(result, indent=1) + "\n")
  print(f"merged {eval_path} into {result_path}")
  return 0


if __name__ == "__main__":
  sys.exit(main())
