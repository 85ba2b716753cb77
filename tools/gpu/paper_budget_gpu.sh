#!/usr/bin/env bash
# The paper-budget experiment on one GPU machine, from the repository root (after the wheels' prelude):
#
#   tools/gpu/paper_budget_gpu.sh SECONDS OUT
#
# Trains every row of experiments/paper_budget.py and the two office_complex sweeps of experiments/sweeps/ side by
# side on the one GPU (the paper preset's 6-10 envs a seed leave it mostly idle, so processes share it), each
# process stopped by SIGTERM before SECONDS (it finishes the call in flight and checkpoints). Calling it again on
# the same warm machine goes on where it stopped (runs/ is kept there): rows with --resume, sweeps by themselves.
# Copies each finished row's record, the sweep records and every log into OUT; `paper_budget.py --collect` builds
# the record and figures from the rows once they are brought back into experiments/results/. JOBS="names" runs only
# those jobs; ROWS="row ids" runs only those rows, one process each, or with IN_TURN=1 one process that trains them
# one after the other (the faster way for the paper preset: a process alone trains an office kinematic row at
# 4,887 env steps/s a seed on an H100, bench_recurrent_office_complex_*, four side by side at ~515 each,
# progress_paper_budget_NVIDIA_H100_80GB_HBM3.json: the card's time slices go to processes that mostly wait).
set -uo pipefail
secs=$1
out=$2
mkdir -p "$out/logs" runs/pb_results runs/sweeps
export PYTHONUNBUFFERED=1 XLA_PYTHON_CLIENT_PREALLOCATE=false
export JAX_COMPILATION_CACHE_DIR=$PWD/runs/xla_cache
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader

job() {  # job NAME COMMAND...: COMMAND under the time limit, its output in OUT/logs/NAME.log
  local name=$1
  shift
  if [[ -n ${JOBS:-} && " $JOBS " != *" $name "* ]]; then return 0; fi  # JOBS="a b": run only those
  timeout -s TERM -k 20 "$secs" "$@" >> "$out/logs/$name.log" 2>&1
  echo "$name: exit $? at ${SECONDS}s" >> "$out/logs/exits.txt"
}

pb="python experiments/paper_budget.py --resume --out runs/pb_results ${PB_FLAGS:-} --rows"  # PB_FLAGS: e.g. --seed-loop map
if [[ -n ${ROWS:-} && -n ${IN_TURN:-} ]]; then  # one process, the rows in turn, resumed where the last call stopped
  job rows $pb $ROWS
elif [[ -n ${ROWS:-} ]]; then  # ROWS="a b": only those rows, one process each (no sweeps, no bench)
  for r in $ROWS; do job "$r" $pb "$r" & done
else
job mw_open $pb open_room-grid open_room-position open_room-position-heading open_room-detector &
job mw_complex $pb complex_room-grid complex_room-position complex_room-position-heading complex_room-detector &
job mw_open_image $pb open_room-image &
job mw_complex_image $pb complex_room-image &
for s in office_open office_complex; do
  job "${s}_grid" $pb $s-grid $s-grid-1s &
  job "${s}_position" $pb $s-position $s-position-heading $s-position-1s &
  job "${s}_detector" $pb $s-detector $s-detector-1s &
  job "${s}_image" $pb $s-image $s-image-1s &
  job "${s}_kinematic" $pb $s-grid-kinematic $s-grid-kinematic-1s &
done
job sweep_005s python -m eden_jax.sweep experiments/sweeps/office_complex_kinematic_005s.json --out runs/sweeps/kinematic_005s &
job sweep_1s python -m eden_jax.sweep experiments/sweeps/office_complex_kinematic_1s.json --out runs/sweeps/kinematic_1s &
[[ -f runs/pb_results/bench_control_period.json ]] || job bench_cp python -m eden_jax.bench control-period \
  --num-envs 256 --steps 50 --out runs/pb_results/bench_control_period.json &
fi
wait
cp -r runs/pb_results "$out/"
for d in runs/sweeps/*/; do
  n=$(basename "$d")
  mkdir -p "$out/sweeps/$n"
  cp "$d"/*.json "$out/sweeps/$n/" 2>/dev/null
  for g in "$d"group*/; do [[ -d $g ]] && cp "$g/curves.jsonl" "$out/sweeps/$n/$(basename "$g")_curves.jsonl"; done
done
for r in runs/paper_budget/*/; do  # progress of rows still running: their logs
  mkdir -p "$out/progress/$(basename "$r")"
  cp "$r"/metrics.jsonl "$r"/devices.jsonl "$out/progress/$(basename "$r")/" 2>/dev/null
done
cat "$out/logs/exits.txt"
grep -h "test success\|best setting" "$out"/logs/*.log
tar czf "$out.tgz" -C "$out" . && rm -rf "$out" && mkdir -p "$out" && mv "$out.tgz" "$out/all.tgz"  # the machine returns 8 files at most

