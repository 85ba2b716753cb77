#!/usr/bin/env bash
# What produced experiments/results/encoder_complex_room_<card>.json and bench_online_encoder_*<card>.json,
# in two parts that each fit a 10-minute GPU command:
#
#   experiments/encoder_gpu.sh sequential OUT   # ground-truth policy, collect, supervised encoder, drop-in, analysis
#   experiments/encoder_gpu.sh online OUT       # bench the online encoder's settings, train with the heaviest
#                                               # one within 1.5x the ground-truth time, evaluate, analyze
#
# Both write into OUT/res and tar OUT/res plus the run folders (no dataset, no TensorBoard) into OUT/<part>.tgz.
set -uo pipefail
part=$1
out=$2
res=$out/res
mkdir -p "$res"
export PYTHONUNBUFFERED=1
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader

if [[ $part == sequential ]]; then
  timeout 560 python experiments/encoder_pipeline.py --work runs/ep --skip online --encoder-minutes "${MINUTES:-4.5}" \
    --results "$res" > "$out/sequential.log" 2>&1
  echo "pipeline exit $?"
  cp runs/ep/complex_room/encoder/metrics.jsonl "$res/supervised_metrics.jsonl"
elif [[ $part == online ]]; then
  # Lightest first: each is a full `bench online` (ground truth and online, same settings, same card).
  i=0
  for s in "1024 1 2" "1024 2 4" "0 1 1"; do
    set -- $s
    timeout 70 python -m eden_jax.bench online --iterations 5 --repeats 3 --encoder-envs "$1" --encoder-epochs "$2" --encoder-minibatches "$3" \
      --out "$res/bench_online_$i.json" 2>&1 | tail -1
    i=$((i + 1))
  done
  pick=$(python - "$res" <<'EOF'
import json, pathlib, sys
best = None
for p in sorted(pathlib.Path(sys.argv[1]).glob("bench_online_*.json")):
  r = json.loads(p.read_text())
  c = r["online"]["config"]
  work = (c["encoder_envs"] or c["num_envs"]) * c["encoder_epochs"]
  if r["time_per_env_step_ratio_online_over_ground_truth"] <= 1.5 and (best is None or work > best[0]):
    best = (work, c)
c = best[1] if best else {"encoder_envs": 1024, "encoder_epochs": 1, "encoder_minibatches": 2}
print(f"--encoder-envs {c['encoder_envs']} --encoder-epochs {c['encoder_epochs']} --encoder-minibatches {c['encoder_minibatches']}")
EOF
)
  echo "online settings: $pick"
  timeout "${ONLINE_TIMEOUT:-300}" python experiments/encoder_pipeline.py --work runs/ep \
    --skip gt collect train dropin --results "$res" --online-args $pick > "$out/online.log" 2>&1
  echo "pipeline exit $?"
fi
tar czf "$out/$part.tgz" --exclude=tb --exclude=data.npz "$res" runs/ep 2>/dev/null
ls -la "$out"
