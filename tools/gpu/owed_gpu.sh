#!/usr/bin/env bash
# The GPU figures the open issues still owe, in one command, from the repository root (after the wheels' prelude):
#
#   tools/gpu/owed_gpu.sh SECONDS OUT
#
# Stages, in order, each within the time left (STAGES="a b" runs only those):
#   bench_env    bench env on procedural layouts and on complex_room, 65,536 envs, one after the other (issue 68's
#                target, within 2x; 2.10x on the H200 before the states stopped carrying unread tags)
#   sweeps       both office_complex sweeps of experiments/sweeps/ (kinematic tier, 16 PPO settings x 3 seeds, 1 M env
#                steps each, 0.05 s and 1 s a step) side by side, stopped by SIGTERM before the time left and
#                resumed by the next call (issue 64: does any setting reach the paper's > 94 % within 1 M steps?)
#   profile      tools/profile_procedural.py at 65,536 envs (issue 68: where the rest of the gap goes)
#   zs_progress  zero-shot, grid with --progress-reward 0.1 on drawn layouts, 100 M steps (issue 68; grid alone: 22.9 %)
#   zs_lidar     zero-shot, grid + LiDAR on both floorplans, 20 M steps (issue 68: the record; drawn's log read 21.4 %)
#   zs_recurrent zero-shot, grid with the recurrent policy on drawn layouts, 20 M steps (issue 68)
#   physics      bench recurrent, office_complex, physics tier, paper preset, 5 seeds, alone on the card (issue 64:
#                plans the physics office rows)
# A stage that finished is marked in runs/owed/ and skipped by the next call on the same warm machine; a zero-shot
# stage cut by the time limit resumes there (zero_shot_gpu.sh). What comes back stays within the machine's 8 files:
# OUT/owed.log (every stage's output), four bench records, OUT/sweeps.tgz (each sweep's folder: sweep.json once
# done, curves and logs so far) and one all.tgz per zero-shot stage (OUT/<stage>/);
# copy the records into experiments/results/ with the card's name.
set -uo pipefail
secs=$1
out=$2
mkdir -p "$out" runs/owed
export PYTHONUNBUFFERED=1 XLA_PYTHON_CLIENT_PREALLOCATE=false
export JAX_COMPILATION_CACHE_DIR=$PWD/runs/xla_cache
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader
stages=${STAGES:-bench_env sweeps profile zs_progress zs_lidar zs_recurrent physics}

left() { echo $((secs - SECONDS - 15)); }
stage() {  # stage NAME CAP COMMAND...: COMMAND within min(CAP, the time left), marked done on exit 0
  local name=$1 cap=$2
  shift 2
  [[ " $stages " == *" $name "* && ! -f runs/owed/$name.done ]] || return 0
  local t
  t=$(left)
  ((t > cap)) && t=$cap
  ((t < 60)) && { echo "$name: skipped, ${t}s left"; return 0; }
  echo "== $name: up to ${t}s at ${SECONDS}s" | tee -a "$out/owed.log"
  OWED_SECS=$t "$@" 2>&1 | grep -v "Constant folding\|slow_operation" >> "$out/owed.log"
  local rc=${PIPESTATUS[0]}
  echo "== $name: exit $rc at ${SECONDS}s" | tee -a "$out/owed.log"
  [[ $rc == 0 ]] && touch "runs/owed/$name.done"
}
zs() {  # zs FLOORPLANS FLAGS STEPS: zero_shot_gpu.sh's grid rows with those flags
  ZS_SKIP_BENCH=1 ZS_MODALITIES=grid ZS_FLOORPLANS=$1 ZS_FLAGS=$2 ZS_STEPS=$3 \
    tools/gpu/zero_shot_gpu.sh "$OWED_SECS" "$out/$OWED_STAGE"
  grep -q "^zero_shot: exit 0" <(tar xzf "$out/$OWED_STAGE/all.tgz" -O zero_shot.log 2>/dev/null)
}
bench_env() {
  for s in procedural complex_room; do
    timeout $((OWED_SECS / 2)) python -m eden_jax.bench env --scene "$s" --num-envs 65536 --steps 200 --repeats 3 \
      --out "$out/bench_env_${s}_65536.json" || return 1
  done
}
profile() {
  timeout "$OWED_SECS" python tools/profile_procedural.py --num-envs 65536 --steps 200 --repeats 3 \
    --out "$out/profile_procedural_65536.json"
}
sweeps() {  # both sweeps side by side (each is latency-bound: 48 members of 6 envs), each resumed where it stopped
  local rc=0 pids=() n lim=$((OWED_SECS - 60))  # SIGTERM then, SIGKILL 45 s later: the tar below still runs
  ((lim >= 30)) || { echo "sweeps: ${OWED_SECS}s is too short"; return 1; }  # (timeout 0 would mean no limit)
  for n in 005s 1s; do
    timeout -s TERM -k 45 "$lim" python -m eden_jax.sweep \
      "experiments/sweeps/office_complex_kinematic_$n.json" --out "runs/sweeps/kinematic_$n" \
      > "runs/sweeps_$n.log" 2>&1 &
    pids+=($!)
  done
  for p in "${pids[@]}"; do wait "$p" || rc=1; done
  mkdir -p runs/sweeps
  cp runs/sweeps_*.log runs/sweeps/ 2>/dev/null
  tail -n 5 runs/sweeps_*.log
  tar czf "$out/sweeps.tgz" --exclude '*/checkpoints' -C runs sweeps
  return $rc
}
physics() {
  timeout "$OWED_SECS" python -m eden_jax.bench recurrent --scene office_complex --physics --unrolls 16 \
    --num-seeds 5 --iterations 1 --repeats 1 --out "$out/bench_recurrent_office_complex_physics.json"
}

stage bench_env 200 bench_env
stage sweeps 100000 sweeps
stage profile 120 profile
OWED_STAGE=zs_progress stage zs_progress 420 zs drawn "--progress-reward 0.1" 100e6
OWED_STAGE=zs_lidar stage zs_lidar 560 zs "drawn complex_room" "--lidar" 20e6
OWED_STAGE=zs_recurrent stage zs_recurrent 560 zs drawn "--policy recurrent" 20e6
stage physics 300 physics
tail -30 "$out/owed.log"
