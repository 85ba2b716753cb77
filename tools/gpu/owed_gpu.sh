#!/usr/bin/env bash
# The GPU figures the open issues still owe, in one command, from the repository root (after the wheels' prelude):
#
#   tools/gpu/owed_gpu.sh SECONDS OUT
#
# Stages, run in the order of the stage lines at the bottom, each within the time left (STAGES="a b" runs only
# those; the default runs those still owed, in this order):
#   speed        issue 70's GPU figures again on today's code: bench solve (cold: an empty compile cache, a new
#                process) at the GPU's fast preset (4,096 x 32) and at the CPU's (64 x 64, which every earlier GPU
#                solve took by mistake: H100 27.5 s, H200 43.5 s), bench train one seed (fast, complex_room, grid)
#                and the image modality; about 4 min
#   render_layout issue 70: tools/render_layout.py, the camera's per-pixel argmin over boxes (49 % of the image
#                profile's device time) laid out box-major against the library's box-minor, alternated; exact and
#                2.6x slower on the 2-core CPU; about 1 min
#   gpu_flags    issue 70: XLA:GPU options against the defaults, alternated (tools/xla_flags_rounds.py): CUDA graphs
#                for while loops (+WHILE,+CONDITIONAL command buffers: the grid profile's device sat idle 30 % of
#                the wall time between 4,779 kernels an iteration) and Triton gemms off; one round each of bench
#                train (grid), bench solve at the GPU's size, the image modality. One round on an H200 before: Triton
#                gemms off compiled in 9.3 s against 17.0 and trained 6.18 M against 8.97 M env steps/s; gemm
#                autotuning off 12.2 s, 4.32 M (a net loss, dropped); about 6 min
#   pb_image     issue 64: the image rows (office_open's kinematic one at 1 s a step, complex_room, open_room), in
#                turn in one process, stopped by SIGTERM before the time left and resumed by the next call on the
#                same machine (paper_budget_gpu.sh, IN_TURN=1); rows committed under
#                experiments/results/paper_budget_rows/ (any card) are skipped. Alone on an H200 a row trained
#                2,290-2,521 env steps/s a seed with --seed-loop map: ~8.5 min with its compile and test
#   pb_physics005 issue 64: the physics-tier office rows at 0.05 s a step, in turn (vector inputs first). Alone on an
#                H200 the bench trained 957 env steps/s a seed (physics005 below): ~17 min of training a row, one
#                row a session over three calls on the warm machine
#   zs_lidar     zero-shot, grid + LiDAR on both floorplans, 20 M steps (issue 68: drawn's log read 21.4 %)
#   zs_recurrent zero-shot, grid with the recurrent policy on drawn layouts, 20 M steps (issue 68)
# Done, kept for a re-run by STAGES=... (records in experiments/results/ with the card's name):
#   profile_train (tools/profile_train.py at the GPU's 4,096 x 32, H200: grid 4,779 kernels an iteration, 2.8 us each,
#   the device busy 70 %; image 96 % busy, one reduce fusion of the renderer half of it), physics005 and physics
#   (bench recurrent, office_complex, physics tier, paper preset, 5 seeds alone: 957 env steps/s a seed at 0.05 s a
#   step, 250 at 1 s), pb_owed (the offices' vector rows on the
#   kinematic tier at 1 s a step, H100 and H200), image_loop (bench train --preset paper, open_room image, 5 seeds,
#   vmapped 12,308 against in turn 16,313 env steps/s on an H200; writes runs/image_loop_flags for pb_image),
#   bench_env (procedural 1.38x slower than complex_room at 65,536 envs), sweeps (both office_complex sweeps),
#   profile (tools/profile_procedural.py), zs_progress (grid with --progress-reward 0.1 at 100 M: 32.4 %).
# A stage that finished is marked in runs/owed/ and skipped by the next call on the same warm machine; a zero-shot
# stage cut by the time limit resumes there (zero_shot_gpu.sh), as do the pb_ stages and sweeps. What comes
# back stays within the machine's 8 files a call: OUT/owed.log (every stage's output), the profile and bench
# records, OUT/speed.tgz, gpu_flags' three records, OUT/pb_<rows>.tgz and one all.tgz per
# zero-shot stage (OUT/<stage>/); copy the records into experiments/results/ with the card's name.
set -uo pipefail
secs=$1
out=$2
mkdir -p "$out" runs/owed
export PYTHONUNBUFFERED=1 XLA_PYTHON_CLIENT_PREALLOCATE=false
export JAX_COMPILATION_CACHE_DIR=$PWD/runs/xla_cache
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader
stages=${STAGES:-speed render_layout gpu_flags pb_image pb_physics005 zs_lidar zs_recurrent}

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
  timeout $((OWED_SECS / 4)) python -m eden_jax.bench solve --scene complex_room --modality grid --out runs/speed/bench_solve.json || return 1
  # The CPU's size too (64 envs x 64 steps: fewer env steps to 95 %, latency-bound on a GPU), which every GPU solve
  # before took by mistake: H100 27.5 s, H200 43.5 s
  timeout $((OWED_SECS / 4)) python -m eden_jax.bench solve --scene complex_room --modality grid --num-envs 64 \
    --rollout-length 64 --minibatch-size 1024 --out runs/speed/bench_solve_64x64.json || return 1
  timeout $((OWED_SECS / 6)) python -m eden_jax.bench train --preset fast --scene complex_room --modality grid \
    --repeats 3 --out runs/speed/bench_train_fast_grid.json || return 1
  timeout $((OWED_SECS / 4)) python -m eden_jax.bench train --preset fast --scene complex_room --modality image \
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
gpu_flags() {  # CUDA graphs for the while loops (the grid profile: 30 % of the wall time between kernels), Triton gemms off
  local c=--xla_gpu_enable_command_buffer=+WHILE,+CONDITIONAL t=--xla_gpu_enable_triton_gemm=false rc=0
  timeout $((OWED_SECS / 3)) python tools/xla_flags_rounds.py --rounds 1 --set base= --set cmdbuf_while=$c \
    --set no_triton_gemm=$t --out "$out/xla_gpu_flags_train_grid.json" \
    --bench "train --preset fast --scene complex_room --modality grid --repeats 3" || rc=1
  timeout $((OWED_SECS / 3)) python tools/xla_flags_rounds.py --rounds 1 --set base= --set cmdbuf_while=$c \
    --bench "solve --scene complex_room --modality grid" --out "$out/xla_gpu_flags_solve_grid.json" || rc=1
  timeout $((OWED_SECS / 3)) python tools/xla_flags_rounds.py --rounds 1 --set base= --set cmdbuf_while=$c \
    --bench "train --preset fast --scene complex_room --modality image --repeats 3" \
    --out "$out/xla_gpu_flags_train_image.json" || rc=1
  return $rc
}
render_layout() {
  timeout "$OWED_SECS" python tools/render_layout.py --scene complex_room --out "$out/render_layout_complex_room.json"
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

stage speed 300 speed  # H200: the 64 x 64 solve 43.5 s, train 19.6 s + 1 s, image 29.5 s + 12 s, each + imports
stage render_layout 150 render_layout
stage gpu_flags 400 gpu_flags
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
physics_rows=$(for m in grid position detector position-heading image; do
  for o in office_complex office_open; do echo "$o-$m"; done; done)
stage pb_physics005 100000 pb_rows pb_physics005 "$physics_rows"
stage image_loop 240 image_loop
OWED_STAGE=zs_lidar stage zs_lidar 560 zs "drawn complex_room" "--lidar" 20e6
OWED_STAGE=zs_recurrent stage zs_recurrent 560 zs drawn "--policy recurrent" 20e6
stage bench_env 200 bench_env
stage sweeps 100000 sweeps
stage profile 120 profile
OWED_STAGE=zs_progress stage zs_progress 420 zs drawn "--progress-reward 0.1" 100e6
tail -30 "$out/owed.log"
