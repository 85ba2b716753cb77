# Sourced by experiments/gpu_common.sh and experiments/office_image_cpu.sh.
# unpack_archived ARCHIVE DIR: a run that an earlier session archived in git (experiments/archive_run.sh) is put
# back into DIR to go on from its checkpoint, unless DIR already holds that run (a warm machine, or a piece of
# the CPU route whose folder is still there).
unpack_archived() {
  local name
  name=$(basename "$1" .tgz)
  if [[ ! -d $2/$name && -f $1 ]]; then
    mkdir -p "$2" && tar xzf "$1" -C "$2" && echo "resuming $1"
  fi
}
