#!/usr/bin/env bash
# Videos of evaluation episodes on the GPU machine (issue 7: `python -m eden_jax.render` with MUJOCO_GL=egl):
#
#   tools/gpu/render_gpu.sh OUT RUN_DIR...     # carry .gl (tools/gpu/fetch_gl_debs.sh) and .whl
#
# Each RUN_DIR is a run on this machine (trained by an earlier command of the same warm session). Each video goes to
# OUT/res/<name>_episodes_<card>.gif (EPISODES episodes, 2 by default).
source "$(dirname "$0")/gpu_common.sh" render "$1"
shift 1
(( $# )) || { echo "usage: tools/gpu/render_gpu.sh OUT RUN_DIR ..." >&2; exit 2; }
setup_egl || exit 1
card=$(card_tag)
for run in "$@"; do
  name=$(basename "$run")
  [[ -f $run/config.json ]] || { echo "$name: no run there (train it on this machine first)"; continue; }
  timeout "${RENDER_TIMEOUT:-240}" python -m eden_jax.render "$run" --episodes "${EPISODES:-2}" \
    --out "$res/${name}_episodes_$card.gif" 2>&1 | tail -5
  echo "$name: render exit ${PIPESTATUS[0]}"
done
ls -la "$res"
