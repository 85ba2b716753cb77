#!/usr/bin/env bash
# Issue 68's GPU figures on one GPU machine, from the repository root (after the wheels' prelude):
#
#   tools/gpu/zero_shot_gpu.sh SECONDS OUT
#
# 1. bench env on procedural layouts beside complex_room, 65,536 envs each, one after the other in this call;
# 2. experiments/zero_shot.py (ZS_MODALITIES, default grid, position and detector, on drawn layouts and on
#    complex_room's held-out goals, 5 seeds, 1,000 test episodes a seed, ZS_STEPS env steps a seed) in the time left,
#    its runs in runs/zero_shot (a second call on the same warm machine resumes them; ZS_MODALITIES=image for the
#    image rows, ~30x slower a step; ZS_FLOORPLANS, default drawn and complex_room; ZS_FLAGS, training flags such as
#    "--lidar" or "--policy recurrent", which name the runs' variant; ZS_SKIP_BENCH=1 skips step 1). Everything lands
#    in OUT.
set -uo pipefail
secs=$1
out=$2
mkdir -p "$out"
export PYTHONUNBUFFERED=1 XLA_PYTHON_CLIENT_PREALLOCATE=false
export JAX_COMPILATION_CACHE_DIR=$PWD/runs/xla_cache
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader
for s in $([[ -n ${ZS_SKIP_BENCH:-} ]] || echo procedural complex_room); do
  timeout 120 python -m eden_jax.bench env --scene "$s" --num-envs 65536 --steps 200 --repeats 3 \
    --out "$out/bench_env_${s}_65536.json" 2>&1 | grep -v "Constant folding\|slow_operation" | tail -2
done
resume=""
[[ -d runs/zero_shot ]] && resume="--resume"
timeout -s TERM -k 20 $((secs - SECONDS)) python experiments/zero_shot.py --steps "${ZS_STEPS:-20e6}" $resume \
  --modalities ${ZS_MODALITIES:-grid position detector} --floorplans ${ZS_FLOORPLANS:-drawn complex_room} ${ZS_FLAGS:-} \
  --out "$out/zs" --work runs/zero_shot > "$out/zero_shot.log" 2>&1
echo "zero_shot: exit $? at ${SECONDS}s" >> "$out/zero_shot.log"
tail -5 "$out/zero_shot.log"
for d in runs/zero_shot/*/; do  # progress of every run, finished or cut by the time limit
  [[ -f $d/metrics.jsonl ]] && cp "$d/metrics.jsonl" "$out/zs_$(basename "$d")_metrics.jsonl"
done
(cd "$out" && tar czf all.tgz --remove-files -- *)  # one file back (the machine returns at most 8)
