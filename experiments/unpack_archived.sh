# Sourced by experiments/gpu_common.sh and experiments/office_image_cpu.sh.
# unpack_archived ARCHIVE DIR: a run that an earlier session archived in git (experiments/archive_run.sh) is put
# back into DIR to go on from its checkpoint, unless DIR already holds that run (a warm machine, or a piece of
# the CPU route whose folder is still there).
#
# An archive that was committed and later `git rm`-ed (to keep the GPU call's payload, the tracked tree, under the
# device tool's 64 MiB) is read from git history: the version in the parent of the commit that removed it, or
# HEAD's if only the working tree lacks it. That needs the repository's .git, so it works here, not on the GPU
# machine (which gets the working tree only).

# git_version FILE DEST: FILE's last committed version written to DEST, from git history if the working tree lacks
# it: HEAD's if it is still committed there, else the version in the parent of the commit that removed it (the
# parent of the last commit alone would be an older piece here). Prints where it came from; returns 1 if FILE was
# never committed.
git_version() {
  local commit rev why
  if git cat-file -e "HEAD:./$1" 2>/dev/null; then
    rev=HEAD why="as committed in HEAD (the working tree lacks it)"
  else
    commit=$(git rev-list -n 1 HEAD -- "$1" 2>/dev/null) || return 1
    rev=$commit^ why="as it was before ${commit:0:7} removed it"
    [[ -n $commit ]] && git cat-file -e "$rev:./$1" 2>/dev/null || return 1
  fi
  git show "$rev:./$1" > "$2" || return
  echo "(from git history: $1 $why)"
}

unpack_archived() {
  local name src=$1
  name=$(basename "$1" .tgz)
  [[ -d $2/$name ]] && return 0
  if [[ ! -f $1 ]]; then
    src=$(mktemp)
    git_version "$1" "$src" || { rm -f "$src"; return 0; }
  fi
  mkdir -p "$2" && tar xzf "$src" -C "$2" && echo "resuming $1"
  [[ $src == "$1" ]] || rm -f "$src"
}

# unpack_uploaded ARCHIVE DIR: a run carried to this machine in parts (experiments/parts.sh split ARCHIVE runs/upload
# 30, one part a call) is joined, checked and put into DIR, unless DIR already holds it or no parts came. Returns 1
# if the parts do not make the file they were cut from, so that a run is not started afresh by mistake.
unpack_uploaded() {
  local name
  name=$(basename "$1" .tgz)
  [[ -d $2/$name ]] && return 0
  ls "$1".part_* > /dev/null 2>&1 || return 0
  bash "$(dirname "${BASH_SOURCE[0]}")/parts.sh" join "$1" "$1" || return 1
  mkdir -p "$2" && tar xzf "$1" -C "$2" && echo "resuming $1 (uploaded in parts)"
}
