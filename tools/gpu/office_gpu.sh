#!/usr/bin/env bash
# The high-fidelity tier's GPU results (issue 6), in parts that each fit a 10-minute GPU command:
#
#   tools/gpu/office_gpu.sh bench OUT            # env steps/s of the physics tier vs the kinematic one, and the
#                                                  # training loop on physics, office_complex, same card
#   tools/gpu/office_gpu.sh train OUT BUDGET [MODALITIES...]
#                                                  # every modality (default grid position detector image), with the
#                                                  # tier's LiDAR and physics, in both offices, at BUDGET env steps
#                                                  # per seed (1e6: the paper's; 1e8), SEEDS seeds (3), 1,000 test
#                                                  # episodes; SCENES: which offices (both);
#                                                  # PAIRS="office_open:grid office_complex:image": just
#                                                  # those (scene, modality) pairs, one after the other;
#                                                  # PARALLEL=1: side by side instead (it does not pay for
#                                                  # the 100 M runs: NOTES); each run is tested twice, the
#                                                  # deterministic policy and sampled actions from the same
#                                                  # starts (..._stochastic.json; STOCHASTIC_TOO=0: only the first)
#   GT_RUNS="office_open=RUN office_complex=RUN" tools/gpu/office_gpu.sh encoder OUT
#                                                  # the grid modality read through the Gazebo-tier encoder: for
#                                                  # each scene, collect with that ground-truth policy (e.g. a 1 M
#                                                  # CPU run, carried) and a random agent, train the encoder
#                                                  # (MINUTES each), evaluate the drop-in over 1,000 episodes, analyze
#                                                  # (ENCODER_TAG=_100M: results encoder_<scene>_100M_<card>.*;
#                                                  # a RUN trained on this machine, e.g.
#                                                  # office_open=runs/office/office_open-grid_100M)
#
# Runs live in runs/office (kept on a warm machine between commands; running the same part again resumes a run
# cut by the time limit; a later session trains it again). Results
# go to OUT/res as ppo_<scene>_<modality>_<budget>_<card>.json + figures, and the train and encoder parts
# pack OUT/res, their logs and run folders into OUT/<part>[_<budget>].tgz (train: each run's last checkpoint
# only, and OUT/train_<budget>_res.tgz, the results and logs alone, in case the first is over 16 MiB).
source "$(dirname "$0")/gpu_common.sh"

if [[ $part == bench ]]; then
  # One env count per call, so that a timeout loses only that case (the bench writes its JSON at the end).
  for case in "4096 --physics" "4096" "16384"; do
    n=${case%% *}; tier=${case#"$n"}; tier=${tier# }
    timeout 200 python -m eden_jax.bench env --scene office_complex --num-envs $n --lidar --steps 200 \
      --repeats 3 $tier --out "$res/bench_env${tier:+_physics}_office_complex_$n.json" 2>&1 | grep -v "^wrote"
  done
  timeout 150 python -m eden_jax.bench train --scene office_complex --iterations 3 --repeats 3 \
    --out "$res/bench_train_physics_office_complex.json" 2>&1 | grep -v "^wrote"
elif [[ $part == train ]]; then
  budget=${3:?budget in env steps per seed, e.g. 1e6}
  shift 3
  mods=${*:-grid position detector image}
  tag=_$(python -c "b=float('$budget'); print(f'{b/1e6:g}M')")
  # The paper's 1 M-step budget needs many PPO updates per sample: --preset budget (eden_jax.ppo.config) for
  # budgets <= 10 M; TRAIN_ARGS overrides the choice.
  small=$(python -c "print('--preset budget' if float('$budget') <= 1e7 else '')")
  scenes=${SCENES:-office_open office_complex}
  train_runs() {  # scenes modalities log [processes side by side]
    timeout -s INT -k 30 "${TRAIN_TIMEOUT:-560}" python experiments/ppo_ground_truth.py --scenes $1 --side-by-side "${4:-1}" \
      --modalities $2 --num-seeds "${SEEDS:-3}" --steps "office_open=$budget" "office_complex=$budget" --tag "$tag" \
      --out "$res" --work runs/office --resume $([[ ${STOCHASTIC_TOO:-1} == 1 ]] && echo --also-stochastic) \
      --train-args ${TRAIN_ARGS:-$small} > "$out/$3" 2>&1
    echo "$1 / $2: experiment exit $?"
    tail -12 "$out/$3"
  }
  pairs=(); for sc in $scenes; do for m in $mods; do pairs+=("$sc:$m"); done; done
  [[ -n ${PAIRS:-} ]] && read -ra pairs <<< "$PAIRS"
  train_pair() {  # scene:modality seconds [processes side by side]
    TRAIN_TIMEOUT=$2 train_runs "${1%%:*}" "${1#*:}" "train${tag}_${1/:/-}.log" "${3:-1}"
  }
  # PARALLEL=1 does not pay for the 100 M physics runs (H100: two office_open runs 228 k env steps/s
  # together, one alone 293 k): their env steps/s are shared, not each's own.
  run_pairs "${TRAIN_TIMEOUT:-560}" train_pair "${pairs[@]}"
  # What comes back from a GPU call is a few files of at most 16 MiB each: the results and logs on their own
  # (train<tag>_res.tgz), and the same with the run folders (train<tag>.tgz: without TensorBoard and with only each
  # run's last checkpoint; an office_open image run with all of its came to 28 MB and did not come
  # back). A cut run resumes from its folder: put it back under runs/office and run the part again.
  runs=(); for pr in "${pairs[@]}"; do [[ -d runs/office/${pr/:/-}$tag ]] && runs+=("runs/office/${pr/:/-}$tag"); done
  logs=$(cd "$out" && ls train"$tag"*.log)
  tar czf "$out/train${tag}_res.tgz" -C "$out" res $logs
  older=()
  for r in "${runs[@]}"; do
    steps=$(ls "$r/checkpoints" 2>/dev/null | grep -E '^[0-9]+$' | sort -n)
    for c in $(echo "$steps" | head -n -1); do older+=(--exclude="$r/checkpoints/$c"); done
  done
  tar czf "$out/train$tag.tgz" --exclude=tb "${older[@]}" -C "$out" res $logs -C "$PWD" "${runs[@]}" && rm -rf "$res"
  for f in "$out/train${tag}_res.tgz" "$out/train$tag.tgz"; do
    (( $(stat -c %s "$f") <= 16 * 1024 * 1024 )) || echo "warning: $f is over the 16 MiB a device call brings back" >&2
  done
elif [[ $part == encoder ]]; then
  for spec in ${GT_RUNS:?GT_RUNS="scene=run_dir ..."}; do
    scene=${spec%%=*}; run=${spec#*=}
    [[ -f $run/config.json ]] || { echo "$scene: no run in $run (train it on this machine first)"; continue; }
    opts=(--scene "$scene" --gt-run "$run" --work "runs/office_ep${ENCODER_TAG:-}" --tag "${ENCODER_TAG:-}" --results "$res")
    timeout "${ENCODER_TIMEOUT:-280}" python experiments/encoder_pipeline.py "${opts[@]}" --skip online \
      --encoder-minutes "${MINUTES:-2}" --collect-args "${COLLECT_ARGS:---length 400}" > "$out/encoder_$scene.log" 2>&1
    rc=$?
    echo "$scene: pipeline exit $rc"
    # Cut by ENCODER_TIMEOUT after the drop-in evaluation (a 1 M policy's failing episodes run to the step limit, and
    # the analysis comes last): the record of what finished, assembled from the encoder folder (~20 s).
    if (( rc == 124 )) && [[ -f runs/office_ep${ENCODER_TAG:-}/$scene/encoder/dropin_eval.json ]]; then
      python experiments/encoder_pipeline.py "${opts[@]}" --skip collect train dropin online >> "$out/encoder_$scene.log" 2>&1
      echo "$scene: the record of the stages that finished, exit $?"
    fi
    tail -4 "$out/encoder_$scene.log"
  done
  # The results, logs and encoder folders (not the datasets), as one file.
  tar czf "$out/encoder.tgz" --exclude=data.npz -C "$out" res $(cd "$out" && ls encoder_*.log) -C "$PWD" "runs/office_ep${ENCODER_TAG:-}" \
    && rm -rf "$res"
fi
ls -la "$out"
[[ -d $res ]] && ls -la "$res"
exit 0
