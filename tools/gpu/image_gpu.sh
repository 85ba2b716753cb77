#!/usr/bin/env bash
# The image modality's GPU results (issue 5), in parts that each fit a 10-minute GPU command:
#
#   tools/gpu/image_gpu.sh bench OUT   # bench train --modality image for the CNN variants, same card
#   tools/gpu/image_gpu.sh epochs OUT  # bf16 + space-to-depth at 4, 3 and 2 PPO epochs (EPOCHS: which), and the
#                                        # rollout's share
#   tools/gpu/image_gpu.sh seeds OUT   # open_room image at 1 seed and at 5 seeds, vmapped and lax.mapped
#                                        # (--seed-loop; the modality figure trains 5 seeds in one program)
#   CNN_ARGS="--cnn-dtype bfloat16" tools/gpu/image_gpu.sh train OUT [SCENE] [SEEDS]
#                                        # the image modality at the grid modality's budget
#                                        # (open_room 20 M, complex_room 120 M env steps per seed)
#
# Both write into OUT/res. `train` keeps its run folder in runs/img (ignored by git, so it stays on a warm machine
# between commands, unlike OUT, which every command gets empty) and copies it without checkpoints and TensorBoard
# to OUT/runs; a run cut by the command's limit (stopped with SIGINT, which checkpoints first) is continued by the
# next command on the same warm machine by running `train` again (it resumes a run it finds in runs/img).
source "$(dirname "$0")/gpu_common.sh"
card=$(card_tag)  # every file it writes names the card (NVIDIA_H200, ...)

if [[ $part == bench ]]; then
  i=0
  for v in "" "--cnn-dtype bfloat16" "--cnn-space-to-depth" "--cnn-dtype bfloat16 --cnn-space-to-depth"; do
    timeout 100 python -m eden_jax.bench train --modality image --iterations 3 --repeats 3 $v \
      --out "$res/bench_train_image_${i}_$card.json" 2>&1 | grep -v "^wrote"
    i=$((i + 1))
  done
elif [[ $part == epochs ]]; then
  for e in ${EPOCHS:-4 3 2}; do
    timeout 120 python -m eden_jax.bench train --modality image --iterations 3 --repeats 3 --epochs $e \
      --cnn-dtype bfloat16 --cnn-space-to-depth --out "$res/bench_train_image_bf16_s2d_epochs${e}_$card.json" 2>&1 | grep -v "^wrote"
  done
elif [[ $part == seeds ]]; then
  # On the H200: 5 seeds vmapped in one program trained at 127 k env steps/s, where one seed alone had
  # made ~300 k on the H100: vmap turns the CNN's convolutions into convolutions grouped over the seeds.
  # Each case ~70-150 s with compile; the three within 500 s (give the device command 560).
  for case in "1 vmap 100" "5 vmap 200" "5 map 200"; do
    read -r n loop secs <<< "$case"
    timeout "$secs" python -m eden_jax.bench train --scene open_room --modality image --num-seeds "$n" \
      --seed-loop "$loop" --iterations 2 --repeats 3 --out "$res/bench_train_fast_open_room_image_x${n}_${loop}_$card.json" 2>&1 |
      grep -v "^wrote"
  done
elif [[ $part == train ]]; then
  scene=${3:-complex_room}
  seeds=${4:-1}
  steps=$([[ $scene == open_room ]] && echo 20e6 || echo 120e6)
  timeout -s INT -k 30 "${TRAIN_TIMEOUT:-540}" python experiments/ppo_ground_truth.py --scenes "$scene" --modalities image \
    --num-seeds "$seeds" --steps "$scene=$steps" --out "$res" --work runs/img --resume --train-args ${CNN_ARGS:-} \
    > "$out/train_$scene.log" 2>&1
  echo "experiment exit $?"
  tail -6 "$out/train_$scene.log"
  mkdir -p "$out/runs" && tar cf - --exclude=tb --exclude=checkpoints -C runs/img . | tar xf - -C "$out/runs"
fi
ls -la "$out" "$res"
