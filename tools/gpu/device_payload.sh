#!/usr/bin/env bash
# What a GPU call sends, against the device tool's 64 MiB limit (tracked files, untracked files git does not
# ignore, and the carried paths), and the slimmer wheel folder for calls that do not render:
#
#   tools/gpu/device_payload.sh [CARRY...]     # e.g. .whl_train, or .whl .gl for tools/gpu/render_gpu.sh
#
# The limit was found the hard way: committed run archives (the CPU image route's is ~12.6 MB per
# scene) plus the full .whl (38.8 MB) came to 68.7 MB and the call was refused. Training never renders with
# mujoco.Renderer (the image modality is eden_jax's own ray-cast camera), and `import mujoco` goes on without
# PyOpenGL and glfw (it only skips mujoco.Renderer), so this script hard-links .whl minus those two into
# .whl_train (in .gitignore; 35.5 MB): carry .whl_train and start the command with the prelude that the
# project's wheel fetcher prints (tools/gpu/README.md), with .whl_train in place of .whl. Rendering calls need the full .whl.
# Exit 1 when the payload is over the limit, naming the largest files.
set -euo pipefail
cd "$(dirname "$0")/../.."
if [[ -d .whl ]]; then
  rm -rf .whl_train && mkdir .whl_train  # afresh: a wheel gone from .whl must not linger here
  for w in .whl/*.whl; do
    case $(basename "$w") in pyopengl-*|PyOpenGL-*|glfw-*) ;; *) ln -f "$w" .whl_train/ ;; esac
  done
fi
limit=$((64 * 1024 * 1024))
# (a tracked file deleted here is not sent: stat skips it, and its failure must not end the script)
tree=$( { git ls-files -z; git ls-files -z --others --exclude-standard; } |
  { xargs -0 -r stat -c %s 2>/dev/null || true; } | awk '{s += $1} END {print s + 0}')
carried=0
for c in "$@"; do
  [[ -e $c ]] || { echo "error: carry path $c does not exist here" >&2; exit 2; }
  carried=$((carried + $(du -sb "$c" | cut -f1)))
done
total=$((tree + carried))
mib() { awk -v b="$1" 'BEGIN {printf "%.1f MiB", b / 1048576}'; }
echo "tree $(mib "$tree") + carried ($*) $(mib "$carried") = $(mib "$total") of the 64 MiB limit"
if ((total > limit)); then
  echo "error: over the limit; the largest tracked files:" >&2
  git ls-files -z | { xargs -0 -r stat -c '%s %n' 2>/dev/null || true; } | sort -n | tail -5 >&2
  exit 1
fi
