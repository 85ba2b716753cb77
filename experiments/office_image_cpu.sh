#!/usr/bin/env bash
# The image modality in an office at the paper's 1 M env steps on the 2-core CPU (issue 6), in pieces that each
# fit a session, for when no GPU comes:
#
#   experiments/office_image_cpu.sh SCENE [SECONDS]     # SCENE: office_open or office_complex; SECONDS: 9000
#
# It trains (or resumes) runs/office_cpu/SCENE-image_1M with the budget preset (16 envs x 256 steps, 10 epochs:
# ~36 env steps/s here, so 1 M steps is ~8 h of training plus the 1,000-episode evaluation), stops it after
# SECONDS with SIGINT (the call in flight, 2 iterations = 8,192 steps, finishes and is checkpointed: nothing is
# lost); the next run of this script on the same machine goes on from runs/office_cpu (run folders are not kept
# in git: on a fresh checkout it starts again). When the run is complete the results land in
# runs/office_cpu/res as ppo_SCENE_image_1M_cpu-2core.* and ..._stochastic.* (the same starts with sampled actions;
# each 1,000-episode evaluation takes ~40 min here; copy them to experiments/results/).
#
# A GPU does the same in minutes (`PAIRS=SCENE:image bash tools/gpu/office_gpu.sh train OUT 1e6`); this is the
# CPU route, kept apart (its own folder) so that the two never resume each other's run.
set -uo pipefail
cd "$(dirname "$0")/.."
scene=${1:?usage: experiments/office_image_cpu.sh SCENE [SECONDS]}
secs=${2:-9000}
case $scene in office_open|office_complex) ;; *) echo "error: SCENE is office_open or office_complex, not $scene" >&2; exit 2;; esac
work=runs/office_cpu
run=$work/$scene-image_1M
mkdir -p "$work"  # the log goes there
# -k: after the SIGINT the call in flight (~4 min here) and its checkpoint still have 15 min before a KILL.
timeout -s INT -k 900 "$secs" "${PYTHON:-python}" experiments/ppo_ground_truth.py --scenes "$scene" \
  --modalities image --num-seeds 1 --steps "$scene=1e6" --tag _1M --out "$work/res" --work "$work" --resume \
  --also-stochastic --train-args --preset budget --iterations-per-call 2 --checkpoint-every 1 >> "$work/$scene-image_1M.log" 2>&1
rc=$?
echo "training exit $rc (0: done and evaluated; 124: stopped by the time limit, checkpointed)"
tail -3 "$work/$scene-image_1M.log"
[[ $rc == 0 || $rc == 124 ]] || { echo "error: training failed (exit $rc): see $work/$scene-image_1M.log" >&2; exit "$rc"; }
