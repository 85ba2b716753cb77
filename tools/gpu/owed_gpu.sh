#!/usr/bin/env bash
# The GPU figures the open issues still owe, in one command, from the repository root (after the wheels' prelude):
#
#   tools/gpu/owed_gpu.sh SECONDS OUT
#
# Stages, run in the order of the stage lines at the bottom, each within the time left (STAGES="a b" runs only
# those; the default runs those still owed, in this order):
#   profile_train issue 70: tools/profile_train.py's trace summary of the fast preset's one seed, grid and image, at
#                the GPU's size of the preset (4,096 envs x 32): kernels an iteration, their lengths, the device's
#                busy fraction (bound by its kernels or by what lies between them?). Its first GPU run timed the
#                CPU's 64 x 64 by mistake (4,989 kernels an iteration, the device busy 27 %); not committed
#   physics005   issue 64: bench recurrent, office_complex, physics tier, paper preset, 5 seeds, alone on the card,
#                at 0.05 s a step (the 10 physics rows of that reading; ~650 env steps/s a seed would let a row
#                finish in one session)
#   pb_image     issue 64: the four image rows (the offices' kinematic ones at 1 s a step, complex_room,
#                open_room), in turn in one process, stopped by SIGTERM before the time left and resumed by the
#                next call on the same machine (paper_budget_gpu.sh, IN_TURN=1); rows committed under
#                experiments/results/paper_budget_rows/ (any card) are skipped. Alone on an H200 a row trained
#                2,290 env steps/s a seed with --seed-loop map: ~8.5 min with its compile and test, one a call
#   speed        issue 70's GPU figures again on today's code: bench solve (cold: an empty compile cache, a new
#                process), bench train one seed (fast, complex_room, grid) and the image modality
#   gpu_flags    issue 70: XLA:GPU options against the defaults, alternated (tools/xla_flags_rounds.py): gemm
#                autotuning off, Triton gemms off, both; bench train (grid, 2 rounds), bench solve and the image
#                modality (1 round, autotuning off only). Its first run (H200, cut after one round of two sets):
#                autotuning off compiled in 15.1 s against 18.9 s and trained 4.29 M against 8.94 M env steps/s
#   zs_lidar     zero-shot, grid + LiDAR on both floorplans, 20 M steps (issue 68: drawn's log read 21.4 %)
#   zs_recurrent zero-shot, grid with the recurrent policy on drawn layouts, 20 M steps (issue 68)
# Done, kept for a re-run by STAGES=... (records in experiments/results/ with the card's name):
#   physics (the same bench at 1 s a step: 250 env steps/s a seed on an H200), pb_owed (the offices' vector rows
#   on the kinematic tier at 1 s a step, H100 and H200), image_loop (bench train --preset paper, open_room image,
#   5 seeds, vmapped 12,308 against in turn 16,313 env steps/s on an H200; writes runs/image_loop_flags for
#   pb_image), bench_env (procedural 1.38x slower than complex_room at 65,536 envs), sweeps (both office_complex
#   sweeps), profile (tools/profile_procedural.py), zs_progress (grid with --progress-reward 0.1 at 100 M: 32.4 %).
# A stage that finished is marked in runs/owed/ and skipped by the next call on the same warm machine; a zero-shot
# stage cut by the time limit resumes there (zero_shot_gpu.sh), as do pb_owed, pb_image and sweeps. What comes
# back stays within the machine's 8 files a call: OUT/owed.log (every stage's output), the profile and bench
# records, OUT/speed.tgz, gpu_flags' three records, OUT/pb_owed.tgz, OUT/pb_image.tgz and one all.tgz per
# zero-shot stage (OUT/<stage>/); copy the records into experiments/results/ with the card's name.
set -uo pipefail
secs=$1
out=$2
mkdir -p "$out" runs/owed
export PYTHONUNBUFFERED=1 XLA_PYTHON_CLIENT_PREALLOCATE=false
export JAX_COMPILATION_CACHE_DIR=$PWD/runs/xla_cache
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader
stages=${STAGES:-profile_train physics005 pb_image speed gpu_flags zs_lidar zs_recurrent}

left() { echo $((secs - SECONDS - 15)); }
stage() {  # stage NAME CAP COMMAND...: COMMAND within min(CAP, the time left), marked done on exit 0
  local name=$1 cap=$2
  shift 2
  [[ " $stages " == *" $name "* && ! -f runs/owed/$name.done ]] || return 0
  local t
  t=$(left)
  ((t > cap)) && t=$cap
  ((t < 60)) && { echo "$name: skipped, ${t}s left"; return 0; }
  echo "== $name: up to ${t}s at ${SECONDS}s${PB_FLAGS:+ (PB_FLAGS $PB_FLAGS)}" | tee -a "$out/owed.log"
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
speed() {  # issue 70: each bench in a new process (bench solve turns the persistent compilation cache off itself)
  mkdir -p runs/speed
  timeout $((OWED_SECS / 3)) python -m eden_jax.bench solve --scene complex_room --modality grid --out runs/speed/bench_solve.json || return 1
  timeout $((OWED_SECS / 4)) python -m eden_jax.bench train --preset fast --scene complex_room --modality grid \
    --repeats 3 --out runs/speed/bench_train_fast_grid.json || return 1
  timeout $((OWED_SECS / 3)) python -m eden_jax.bench train --preset fast --scene complex_room --modality image \
    --repeats 3 --out runs/speed/bench_train_fast_image.json
  local rc=$?
  tar czf "$out/speed.tgz" -C runs speed
  return $rc
}
profile_train() {  # where a call's time goes: kernels, their lengths, the device's busy fraction (grid, image)
  local m rc=0
  for m in grid image; do
    timeout $((OWED_SECS / 2)) python tools/profile_train.py --scene complex_room --modality $m \
      --out "$out/profile_train_fast_complex_room_$m.json" || rc=1
  done
  return $rc
}
gpu_flags() {
  local a=--xla_gpu_autotune_level=0 t=--xla_gpu_enable_triton_gemm=false rc=0
  timeout $((OWED_SECS / 2)) python tools/xla_flags_rounds.py --rounds 2 --set base= --set autotune0=$a \
    --set no_triton_gemm=$t --set both="$a $t" --out "$out/xla_gpu_flags_train_grid.json" \
    --bench "train --preset fast --scene complex_room --modality grid --repeats 3" || rc=1
  timeout $((OWED_SECS / 4)) python tools/xla_flags_rounds.py --rounds 1 --set base= --set autotune0=$a \
    --bench "solve --scene complex_room --modality grid" --out "$out/xla_gpu_flags_solve_grid.json" || rc=1
  timeout $((OWED_SECS / 4)) python tools/xla_flags_rounds.py --rounds 1 --set base= --set autotune0=$a \
    --bench "train --preset fast --scene complex_room --modality image --repeats 3" \
    --out "$out/xla_gpu_flags_train_image.json" || rc=1
  return $rc
}
image_loop() {  # the paper preset's image rows: seeds vmapped or in turn, one timed iteration (10,240 env steps a seed)
  local l
  for l in vmap map; do
    timeout $((OWED_SECS / 2)) python -m eden_jax.bench train --preset paper --scene open_room --modality image \
      --num-seeds 5 --iterations 1 --repeats 2 --seed-loop $l --out "$out/bench_train_paper_open_room_image_x5_$l.json" \
      || return 1
  done
  # The faster loop, for pb_image in this call and the later ones on this machine (each call's OUT starts empty).
  python - "$out" > runs/image_loop_flags <<'PY'
import json, sys, pathlib
r = {l: json.loads((pathlib.Path(sys.argv[1]) / f"bench_train_paper_open_room_image_x5_{l}.json").read_text())
     ["env_steps_per_s"] for l in ("vmap", "map")}
print(f"--seed-loop {max(r, key=r.get)}")
PY
}
pb_rows() {  # pb_rows NAME "ROW ...": paper_budget.py's rows in turn, resumed by the next call where they stopped
  local name=$1 want="" r rows=0
  for r in $2; do  # a row committed already (experiments/results/paper_budget_rows/<any card>/) is not trained again
    compgen -G "experiments/results/paper_budget_rows/*/$r.json" > /dev/null && echo "$r: committed already" || want+="$r "
  done
  [[ -n $want ]] || return 0
  # SIGTERM 40 s before the stage's time: a call in flight (one iteration) and its checkpoint take seconds
  IN_TURN=1 ROWS="$want" tools/gpu/paper_budget_gpu.sh $((OWED_SECS - 40)) "runs/${name}_out"
  cp "runs/${name}_out/all.tgz" "$out/$name.tgz"  # the script tars its own OUT (no outer tar: NOTES.md)
  for r in $want; do tar tzf "$out/$name.tgz" | grep -q "paper_budget_rows/.*/$r.json" && rows=$((rows + 1)); done
  ((rows == $(wc -w <<< "$want")))  # done once every row has its record
}
physics() {  # physics PERIOD: the paper preset's physics rows at that control period
  timeout "$OWED_SECS" python -m eden_jax.bench recurrent --scene office_complex --physics --unrolls 16 \
    --control-period "$1" --num-seeds 5 --iterations 1 --repeats 1 \
    --out "$out/bench_recurrent_office_complex_physics_$1s.json"
}

stage profile_train 200 profile_train
stage physics005 300 physics 0.05
stage physics 300 physics 1
vector_rows=$(for m in position detector position-heading; do
  for o in office_complex office_open; do echo "$o-$m-kinematic-1s"; done; done)
stage pb_owed 100000 pb_rows pb_owed "$vector_rows"
# The image rows: in turn beat vmapped on an H200 (16,313 against 12,308 env steps/s, 5 seeds of open_room), so
# --seed-loop map unless image_loop ran on this machine; alone, a row trains ~2,290 env steps/s a seed (~8.5 min)
PB_FLAGS=$(cat runs/image_loop_flags 2>/dev/null || echo --seed-loop map) stage pb_image 100000 pb_rows pb_image \
  "office_complex-image-kinematic-1s office_open-image-kinematic-1s complex_room-image open_room-image"
stage speed 360 speed  # H100 before: solve 27.5 s, train 13 s + 1 s, image 23 s + 13 s, each + imports
stage image_loop 240 image_loop
stage gpu_flags 420 gpu_flags
OWED_STAGE=zs_lidar stage zs_lidar 560 zs "drawn complex_room" "--lidar" 20e6
OWED_STAGE=zs_recurrent stage zs_recurrent 560 zs drawn "--policy recurrent" 20e6
stage bench_env 200 bench_env
stage sweeps 100000 sweeps
stage profile 120 profile
OWED_STAGE=zs_progress stage zs_progress 420 zs drawn "--progress-reward 0.1" 100e6
tail -30 "$out/owed.log"
