#!/usr/bin/env bash
# Pack a run folder for a later session: experiments/archive_run.sh RUN_DIR [SUBDIR] -> experiments/runs/[SUBDIR/]<name>.tgz
# (SUBDIR: fig for the modality figure's runs, which experiments/fig_gpu.sh looks for in experiments/runs/fig)
#
# A new session's checkout has no runs/ (it is ignored), so a run that a later step needs (a 100 M policy for an
# encoder drop-in, a run cut by a GPU call's time limit) is kept in git this way: its config, devices, metrics,
# evaluation and last checkpoint (not the TensorBoard events nor older checkpoints). Unpack it where the step
# expects it, e.g. `tar xzf experiments/runs/office_open-grid_100M.tgz -C runs/office`; `--resume` and
# `eden_jax.evaluate` take the folder as it was.
set -euo pipefail
run=${1:?usage: experiments/archive_run.sh RUN_DIR [SUBDIR]}
run=${run%/}
name=$(basename "$run")
if [[ ! -f $run/config.json || ! -d $run/checkpoints ]]; then
  echo "error: $run is not a run folder (no config.json or checkpoints/)" >&2
  exit 2
fi
last=$(ls "$run/checkpoints" | grep -E '^[0-9]+$' | sort -n | tail -1)
[[ -n $last ]] || { echo "error: $run/checkpoints holds no checkpoint" >&2; exit 2; }
files=()
for f in config.json devices.jsonl metrics.jsonl eval.json eval_trajectories.png eval_stochastic.json eval_stochastic_trajectories.png; do
  [[ -f $run/$f ]] && files+=("$name/$f")
done
dest="$(dirname "$0")/runs${2:+/$2}"
mkdir -p "$dest"
tar czf "$dest/$name.tgz" -C "$(dirname "$run")" "${files[@]}" "$name/checkpoints/$last"
echo "wrote $dest/$name.tgz (checkpoint at step $last, $(du -h "$dest/$name.tgz" | cut -f1))"
