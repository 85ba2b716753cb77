#!/usr/bin/env bash
# CPU check of why the online encoder fails off the policy's episodes (issue 4, NOTES.md): an online encoder
# trained beside a ground-truth-reading policy (--encoder-mix 1 1: the policy never reads it in training;
# the final evaluation does, as a drop-in), without and with explorer envs; then its error on random-agent
# episodes (`encoder analyze`). Writes experiments/results/encoder_online_explorers_check_complex_room_cpu-2core.json
# (~25 minutes on the 2-core CPU). Usage: experiments/online_explorers_cpu.sh [WORK] [STEPS] [EXPLORERS]
set -euo pipefail
work=${1:-runs/explorers_check}
steps=${2:-6000000}
explorers=${3:-32}
for e in 0 "$explorers"; do
  run=$work/explore$e
  python -m eden_jax.train --scene complex_room --encoder online --encoder-mix 1.0 1.0 --encoder-explore-envs "$e" \
    --total-steps "$steps" --eval-episodes 200 --run-dir "$run"
  python -m eden_jax.encoder analyze --encoder "$run/encoder" --windows 128 --length 400
done
python - "$work" 0 "$explorers" <<'PY'
import json, pathlib, sys
work, runs = pathlib.Path(sys.argv[1]), sys.argv[2:]
rec = {"what": "online encoder beside a ground-truth-reading policy (complex_room, fast CPU preset, 1 seed), evaluated "
               "as a drop-in (200 episodes) and on random-agent episodes (128 x 400 steps)",
       "script": "experiments/online_explorers_cpu.sh", "runs": {}}
for e in runs:
  run = work / f"explore{e}"
  ev = json.loads((run / "eval.json").read_text())
  rows = [json.loads(l) for l in (run / "metrics.jsonl").read_text().splitlines()]
  last = [r for r in rows if "encoder/rollout_mse" in r][-1]
  rec["device"] = ev["device"]
  rec["runs"][f"explorer_envs_{e}"] = {
      "dropin_success": ev["per_seed"][0]["success_rate"], "dropin_success_ci95": ev["per_seed"][0]["success_rate_ci95"],
      "episodes": ev["per_seed"][0]["episodes"], "env_steps": last["step"],
      "rollout_mse_policy_envs_last": last["encoder/rollout_mse"],
      "explore_mse_last": last.get("encoder/explore_mse"),
      "random_agent_analysis": json.loads((run / "encoder/analysis/summary.json").read_text())}
out = pathlib.Path("experiments/results/encoder_online_explorers_check_complex_room_cpu-2core.json")
out.write_text(json.dumps(rec, indent=1))
print(f"wrote {out}")
PY
