#!/usr/bin/env bash
# What produced experiments/results/encoder_complex_room_<card>.json and bench_online_encoder_*<card>.json,
# in two parts that each fit a 10-minute GPU command:
#
#   tools/gpu/encoder_gpu.sh sequential OUT   # ground-truth policy, collect, supervised encoder, drop-in, analysis
#   tools/gpu/encoder_gpu.sh online OUT       # bench the online encoder's settings, train with the heaviest
#                                               # one within 1.5x the ground-truth time, evaluate, analyze
#                                               # (ONLINE_EXTRA: more training options, e.g. "--encoder-mix 0.25 0.6";
#                                               # SETTINGS_4096, SETTINGS_16384: the settings benched)
#   VARIANTS="anneal=--anneal-lr;episode=--encoder-mix-mode episode" tools/gpu/encoder_gpu.sh variants OUT
#                                               # online runs side by side on the one GPU (each its own process
#                                               # with a share of its memory), each with ONLINE_BASE + its options,
#                                               # into OUT/res_<name> and runs/ep_<name>
#
# Both write into OUT/res and tar OUT/res plus the run folders (no dataset, no TensorBoard) into OUT/<part>.tgz.
source "$(dirname "$0")/gpu_common.sh"

if [[ $part == sequential ]]; then
  timeout 560 python experiments/encoder_pipeline.py --work runs/ep --skip online --encoder-minutes "${MINUTES:-4.5}" \
    --results "$res" > "$out/sequential.log" 2>&1
  echo "pipeline exit $?"
  cp runs/ep/complex_room/encoder/metrics.jsonl "$res/supervised_metrics.jsonl"
elif [[ $part == online ]]; then
  # A fresh machine has no sequential outputs: start from the committed record so that its drop-in part is kept.
  cp experiments/results/encoder_complex_room_*.json "$res/" 2>/dev/null
  rm -f "$res"/*first_pass*.json
  # One ground-truth baseline per env count, then each encoder-update setting (ENVS:EPOCHS:MINIBATCHES[:EXPLORE]),
  # same card;
  # SETTINGS_4096 / SETTINGS_16384 choose them (empty: skip that env count). Each JSON is written as it goes.
  s4096=${SETTINGS_4096-1024:1:1 1024:4:1 0:2:1 0:4:1}
  s16384=${SETTINGS_16384-0:1:1 0:4:1}
  # What the encoder's inputs (the landmark sensor's occlusion rays) cost the env alone, same card.
  for sens in ${SENSOR_BENCH-modality encoder}; do  # SENSOR_BENCH="": skip
    timeout 60 python -m eden_jax.bench env --num-envs 4096 --steps 32 --repeats 5 --sensors $sens \
      --out "$res/bench_env_sensors_$sens.json" 2>&1 | grep -v "^wrote"
  done
  [[ -n $s4096 ]] && timeout 150 python -m eden_jax.bench online --iterations 5 --repeats 3 \
    --settings $s4096 --out "$res/bench_online_4096.json" 2>&1 | grep -v "^wrote"
  [[ -n $s16384 ]] && timeout 100 python -m eden_jax.bench online --iterations 3 --repeats 3 --num-envs 16384 \
    --settings $s16384 --out "$res/bench_online_16384.json" 2>&1 | grep -v "^wrote"
  pick=$(python - "$res" <<'EOF'
import json, pathlib, sys
rows = []
for p in sorted(pathlib.Path(sys.argv[1]).glob("bench_online_*.json")):
  for r in json.loads(p.read_text())["settings"]:
    c = r["online"]["config"]
    # Encoder sequences trained per iteration (policy envs + explorer envs) x epochs.
    work = ((c["encoder_envs"] or c["num_envs"]) + c.get("encoder_explore_envs", 0)) * c["encoder_epochs"]
    rows.append((r["time_per_env_step_ratio_online_over_ground_truth"], work, c))
if not rows:
  sys.exit("no online bench measured a setting")
inside = [r for r in rows if r[0] <= 1.5]
# The most encoder training within the target; else the cheapest setting measured.
ratio, _, c = max(inside, key=lambda r: r[1]) if inside else min(rows, key=lambda r: r[0])
print(f"--num-envs {c['num_envs']} --encoder-envs {c['encoder_envs']} --encoder-epochs {c['encoder_epochs']} "
      f"--encoder-minibatches {c['encoder_minibatches']} --encoder-explore-envs {c.get('encoder_explore_envs', 0)}")
EOF
)
  [[ -n $pick ]] || { echo "no setting to train with"; exit 1; }
  echo "online settings: $pick ${ONLINE_EXTRA:-}"
  timeout "${ONLINE_TIMEOUT:-330}" python experiments/encoder_pipeline.py --work runs/ep \
    --skip gt collect train dropin --results "$res" --online-args $pick ${ONLINE_EXTRA:-} > "$out/online.log" 2>&1
  echo "pipeline exit $?"
  tail -5 "$out/online.log"
elif [[ $part == variants ]]; then
  base=${ONLINE_BASE:---num-envs 4096 --encoder-envs 512 --encoder-epochs 1 --encoder-minibatches 1 --encoder-mix 0.5 0.8 --total-steps 1000000000 --num-seeds 1}
  IFS=';' read -ra specs <<< "${VARIANTS:?VARIANTS=name=options;...}"
  export XLA_PYTHON_CLIENT_MEM_FRACTION=$(python -c "print(round(0.9 / ${#specs[@]}, 2))")
  names=()
  for spec in "${specs[@]}"; do
    name=${spec%%=*}; opts=${spec#*=}; names+=("$name")
    mkdir -p "$out/res_$name"
    cp experiments/results/encoder_complex_room_*.json "$out/res_$name/" 2>/dev/null
    rm -f "$out/res_$name"/*first_pass*.json
    (timeout "${ONLINE_TIMEOUT:-480}" python experiments/encoder_pipeline.py --work "runs/ep_$name" \
       --skip gt collect train dropin --results "$out/res_$name" --online-args $base $opts > "$out/$name.log" 2>&1
     echo "$name: pipeline exit $?") &
  done
  wait
  parts=()
  for name in "${names[@]}"; do
    parts+=("res_$name" "$name.log")
    python - "$out/res_$name" "$name" <<'EOF'
import json, pathlib, sys
for p in pathlib.Path(sys.argv[1]).glob("encoder_*.json"):
  o = json.loads(p.read_text()).get("online") or {}
  print(f"{sys.argv[2]}: online success {o.get('success_rate')} over {o.get('episodes')} episodes ({p.name})")
EOF
  done
  tar czf "$out/$part.tgz" --exclude=tb --exclude=checkpoints -C "$out" "${parts[@]}" -C "$PWD" \
    "${names[@]/#/runs/ep_}" 2>/dev/null
  (cd "$out" && rm -rf "${parts[@]}")
  ls -la "$out"
  exit 0
fi
tar czf "$out/$part.tgz" --exclude=tb --exclude=data.npz --exclude=checkpoints "$res" runs/ep 2>/dev/null
ls -la "$out"
