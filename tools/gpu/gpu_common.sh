# Sourced by the tools/gpu/*_gpu.sh scripts: `script.sh PART OUT ...` -> $part, $out, $res (= OUT/res, created).
set -uo pipefail
part=$1
out=$2
res=$out/res
mkdir -p "$res"
export PYTHONUNBUFFERED=1
# One XLA compilation cache per machine, in the ignored runs/ that a warm machine keeps between calls: a run that
# the next call resumes loads its programs instead of compiling them again (`python -m eden_jax.bench cache`:
# experiments/results/bench_cache_cpu-2core.json, a small office_open physics run 36.2 s cold, 16.4 s from the
# cache in the next process). Short calls then cost little, and a call lost to a machine taken back mid-run
# (~460 s gone once, nothing came back) loses less.
export JAX_COMPILATION_CACHE_DIR=${JAX_COMPILATION_CACHE_DIR:-$PWD/runs/xla_cache}
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader

# card_tag: this machine's part of a results file name (experiments/common.py device_tag), e.g. NVIDIA_H100_80GB_HBM3.
card_tag() {
  python -c "import sys; sys.path.insert(0, 'experiments'); from common import device_tag; print(device_tag())"
}

# run_pairs SECONDS FUNCTION PAIR...: `FUNCTION PAIR SECONDS_LEFT` for each pair, one after the other within SECONDS
# for them all (each given what is left, so that the call's limit holds); with PARALLEL=1 `FUNCTION PAIR SECONDS N`
# for all N side by side on the one GPU, each with a share of its memory.
run_pairs() {
  local seconds=$1 fn=$2 pr left deadline
  shift 2
  if [[ -n ${PARALLEL:-} ]]; then
    export XLA_PYTHON_CLIENT_MEM_FRACTION=$(python -c "print(round(0.9 / $#, 2))")
    for pr in "$@"; do "$fn" "$pr" "$seconds" $# & done
    wait
  else
    deadline=$((SECONDS + seconds))
    for pr in "$@"; do
      left=$((deadline - SECONDS))
      (( left > 30 )) || { echo "$pr: no time left of the $seconds s; not started"; continue; }
      "$fn" "$pr" "$left"
    done
  fi
}

# setup_egl: unpack the GL loader packages carried in .gl/ (tools/gpu/fetch_gl_debs.sh) and point them at the
# NVIDIA driver's EGL and Vulkan files, so that mujoco.Renderer runs headless with MUJOCO_GL=egl.
setup_egl() {
  local f
  ls .gl/*.deb > /dev/null 2>&1 || { echo "no .gl/*.deb carried (tools/gpu/fetch_gl_debs.sh, carry .gl)"; return 1; }
  for f in .gl/*.deb; do dpkg -x "$f" /; done
  ldconfig
  export MUJOCO_GL=egl
  local egl=/usr/local/nvidia/share/glvnd/egl_vendor.d/10_nvidia.json vk=/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json
  [[ -f $egl ]] && export __EGL_VENDOR_LIBRARY_FILENAMES=$egl
  [[ -f $vk ]] && export VK_DRIVER_FILES=$vk
  return 0
}
