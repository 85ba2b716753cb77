#!/usr/bin/env bash
# The full-budget modality figure (issue 7, experiments/fig_modalities.py) in parts that each fit a 10-minute GPU
# command:
#
#   tools/gpu/fig_gpu.sh OUT SCENARIO:MODALITY ...     e.g. open_room:grid complex_room:image
#
# Each pair trains 5 seeds in one program at the figure's budget (fig_modalities.BUDGET; the offices with the
# budget preset) and tests each over 1,000 episodes, the pairs one after the other within FIG_TIMEOUT seconds
# (540) for them all. The record this card already has in experiments/results (modalities_<card>.json and
# modalities_runs/) is copied into OUT/res first and every pair is merged into it (`--merge`), so OUT/res comes
# back with the figures and report lines of all pairs run so far on this card: copy OUT/res/* into
# experiments/results, run `python experiments/fig_modalities.py --combine` (every card's pairs in one set of
# figures) and `python experiments/report.py`.
#
# A pair cut by the time limit resumes when it is given again on the same warm machine (its folder stays in
# runs/fig there); a later session trains it again (run folders are not kept in git). Everything comes back packed:
# OUT/fig_res.tgz (the record, figures, logs) and OUT/fig.tgz (the same and the run folders without TensorBoard and
# checkpoints, from which `fig_modalities.py --from-runs` rebuilds the record).
# FIG_GRACE (30 s): how long a pair may finish its call in flight and checkpoint after FIG_TIMEOUT's SIGINT before
# it is killed. 5 image seeds take ~100 s a call (H200): give them FIG_GRACE=120, and the device command
# FIG_TIMEOUT + FIG_GRACE + ~40 s.
# PARALLEL=1: the pairs side by side instead (their records merge under a lock); it does not pay on one card (below).
# FIG_ARGS: more fig_modalities options, e.g. "--steps open_room=16384 --seeds 2 --episodes 20" for a CPU check
# (the record is merged only with one of the same seeds and episodes).
source "$(dirname "$0")/gpu_common.sh" fig "$1"
shift 1
(( $# )) || { echo "usage: tools/gpu/fig_gpu.sh OUT SCENARIO:MODALITY ..." >&2; exit 2; }
card=$(card_tag)
cp experiments/results/modalities_"$card".json "$res"/ 2>/dev/null && cp -r experiments/results/modalities_runs "$res"/ \
  && echo "merging into the committed modalities_$card.json"
# An earlier call on this warm machine left its record in the ignored runs/fig_record: its pairs are not in the
# committed record yet (the tree is copied afresh each call), so they are merged in first and come back too.
warm=runs/fig_record/modalities_$card.json
if [[ -f $warm ]]; then
  mkdir -p "$res/modalities_runs" && cp -r runs/fig_record/modalities_runs/. "$res/modalities_runs/" \
    && python experiments/fig_modalities.py --merge-record "$warm" --out "$res" > /dev/null \
    && echo "merged the pairs of an earlier call on this machine ($warm)"
fi
mkdir -p runs/fig
fig_pair() {  # scenario:modality seconds
  local scene=${1%%:*} mod=${1#*:}
  timeout -s INT -k "${FIG_GRACE:-30}" "$2" python experiments/fig_modalities.py --scenarios "$scene" --modalities "$mod" --merge \
    --resume --out "$res" --work runs/fig ${FIG_ARGS:-} > "$out/fig_$scene-$mod.log" 2>&1
  local rc=$?
  echo "$1: exit $rc"
  # A finished pair's log (its per-seed test lines) goes into the record beside its trajectories.
  if (( rc == 0 )); then
    mkdir -p "$res/modalities_runs" && cp "$out/fig_$scene-$mod.log" "$res/modalities_runs/$scene-${mod}_$card.log"
  fi
  tail -6 "$out/fig_$scene-$mod.log"
}
# PARALLEL=1 does not pay on one card, not even for the latency-bound offices at 1 M (budget preset, 16 envs a seed),
# where it was meant to fill the idle card: the processes' CUDA contexts take turns on the GPU. On an H200, all
# eight office pairs side by side: 1.1-1.7 k env steps/s a pair (5 seeds), so the four that checkpointed reached
# 123-164 k of 1 M steps in 480 s and the other four none. One pair alone (H100, 5 seeds): 328 k of 1 M in 130 s
# with the compile, then 3.3-4.3 k a seed, ~330-360 s for the pair. Give the office pairs one after the other, one
# a call, each resumed on a warm machine if cut.
# (For the big-batch runs, two 100 M office runs side by side made 0.78x the env steps/s of one alone: NOTES.)
run_pairs "${FIG_TIMEOUT:-540}" fig_pair "$@"
rm -rf runs/fig_record && cp -r "$res" runs/fig_record  # for the next call on this machine (above)
# The device tool brings back files of at most 16 MiB each: the record and figures come back on their own in
# fig_res.tgz, and fig.tgz leaves out every checkpoint (what the record needs is the runs' eval.json, metrics and
# trajectories).
tar czf "$out/fig_res.tgz" -C "$out" res $(cd "$out" && ls fig_*.log)
tar czf "$out/fig.tgz" --exclude=tb --exclude=checkpoints -C "$out" res $(cd "$out" && ls fig_*.log) -C "$PWD" runs/fig \
  && rm -rf "$res"
for f in fig_res.tgz fig.tgz; do
  (( $(stat -c %s "$out/$f") <= 16 * 1024 * 1024 )) || echo "warning: $f is over the 16 MiB a device call brings back" >&2
done
ls -la "$out"
exit 0
