#!/usr/bin/env bash
# CPU check of the online encoder's full schedule (issue 4, NOTES.md): the policy reads the ground truth,
# then a blend (--encoder-mix 0.5 0.8), then only the online encoder's prediction, with 32 random-agent
# explorer envs for the encoder; evaluated over 200 episodes reading the prediction. With COMPARE=<commit>
# the same run is made on that commit too (a git worktree), e.g. COMPARE=ce97fc8, the last commit before the
# value bootstrap read the code the policy reads next. Writes
# experiments/results/encoder_online_mix_check_complex_room_cpu-2core.json (~12 minutes a run on 2 cores).
# Usage: [COMPARE=<commit>] [SKIP_TRAIN=1] experiments/online_mix_cpu.sh [WORK] [STEPS]
set -euo pipefail
work=$(realpath -m "${1:-runs/online_mix_check}")
steps=${2:-6000000}
repo=$(git rev-parse --show-toplevel)
mkdir -p "$work"
runs="current:$repo"
if [[ -n ${COMPARE:-} ]]; then
  [[ -n ${SKIP_TRAIN:-} ]] || git -C "$repo" worktree add -f "$work/src_$COMPARE" "$COMPARE" > /dev/null
  runs="$runs compare_$COMPARE:$work/src_$COMPARE"
fi
for r in $runs; do
  [[ -n ${SKIP_TRAIN:-} ]] && break  # SKIP_TRAIN=1: only summarize the runs already in WORK
  name=${r%%:*}; src=${r#*:}
  git -C "$src" rev-parse --short HEAD > "$work/$name.commit"  # the code the run is made with (its tree clean)
  (cd "$src" && PYTHONPATH="$src" python -m eden_jax.train --scene complex_room --encoder online \
     --encoder-mix 0.5 0.8 --encoder-explore-envs 32 --total-steps "$steps" --eval-episodes 200 \
     --run-dir "$work/$name") > "$work/$name.log" 2>&1
done
python - "$work" $(for r in $runs; do echo "${r%%:*}"; done) <<'PY'
import json, pathlib, subprocess, sys
work, names = pathlib.Path(sys.argv[1]), sys.argv[2:]
rec = {"what": "online encoder, complex_room, fast CPU preset, 1 seed: the policy reads the ground truth, a blend "
               "from 50 % to 80 % of the run, then the prediction (32 random-agent explorer envs); test success "
               "over 200 episodes reading the prediction", "script": "experiments/online_mix_cpu.sh", "runs": {}}
for name in names:
  run = work / name
  ev = json.loads((run / "eval.json").read_text())["per_seed"][0]
  rows = [json.loads(l) for l in (run / "metrics.jsonl").read_text().splitlines()]
  rows = [r for r in rows if "encoder/mix" in r]
  at = lambda w: next(r for r in rows if r["encoder/mix"] >= w)  # the first iteration at that mix
  rec["device"] = json.loads((run / "eval.json").read_text()).get("device", "cpu")
  commit = work / f"{name}.commit"
  rec["runs"][name] = {
      "commit": commit.read_text().strip() if commit.is_file() else None,
      "success": ev["success_rate"], "success_ci95": ev["success_rate_ci95"], "episodes": ev["episodes"],
      "spl": ev.get("spl"), "env_steps": rows[-1]["step"],
      "training_by_mix": {f"{w:g}": {k: at(w)[k] for k in ("step", "encoder/mix", "train/success_rate",
                                                           "train/episode_length", "encoder/rollout_mse")}
                          for w in (0.0, 0.5, 0.8, 1.0)},
      "last_iterations": {k: rows[-1][k] for k in ("train/success_rate", "train/episode_length",
                                                   "train/collisions_per_step", "encoder/rollout_mse",
                                                   "encoder/explore_mse")}}
out = pathlib.Path(subprocess.check_output(["git", "rev-parse", "--show-toplevel"], text=True).strip()) / \
    "experiments/results/encoder_online_mix_check_complex_room_cpu-2core.json"
out.write_text(json.dumps(rec, indent=1))
print(f"wrote {out}")
PY
