#!/usr/bin/env bash
# Move a file larger than the device tool's limits in parts, checked by sha256:
#
#   experiments/parts.sh split FILE DIR [MIB]   -> DIR/<name>.part_00, _01, ... of MIB MiB (15) and DIR/<name>.sha256
#   experiments/parts.sh join DIR/<name> DEST   -> DEST, the parts put together, its sha256 checked (exit 1 if off)
#   experiments/parts.sh fetch PATH/<name> DIR  -> DIR/<name>.part_* and .sha256, as last committed under PATH
#
# Why: a device call brings back at most 8 files of 16 MiB each (64 MiB together) and sends at most 64 MiB (tree
# and carry). A 5-seed image run's checkpoint (~65 MB: params and Adam moments of 5 CNNs) fits neither way whole.
# Back: split it there into 15 MiB parts and copy them to $OUT over two calls. Out, to a later session's machine:
# split it here into parts that fit beside the tree (`split FILE runs/upload 30`), carry one part a call (calls
# on the one warm machine keep what earlier ones left in the ignored runs/), then join it there.
# Ignored files here do not outlast the session's checkout (session 38 found runs/upload gone), so parts that must
# wait for a later session are committed (`split FILE experiments/runs/upload 21`, commit) and then `git rm`-ed in
# the next commit, which keeps them out of the tracked tree a call sends; `fetch experiments/runs/upload/<name>
# runs/upload` takes them back out of git history (experiments/unpack_archived.sh: git_version).
set -euo pipefail
case ${1:-} in
  split)
    file=${2:?usage: parts.sh split FILE DIR [MIB]} dir=${3:?usage: parts.sh split FILE DIR [MIB]} mib=${4:-15}
    name=$(basename "$file")
    mkdir -p "$dir"
    rm -f "$dir/$name".part_*
    split -d -a 2 -b "${mib}M" "$file" "$dir/$name.part_"
    (cd "$(dirname "$file")" && sha256sum "$name") > "$dir/$name.sha256"
    ls -l "$dir/$name".part_* "$dir/$name.sha256"
    ;;
  join)
    base=${2:?usage: parts.sh join DIR/NAME DEST} dest=${3:?usage: parts.sh join DIR/NAME DEST}
    ls "$base".part_* > /dev/null 2>&1 || { echo "error: no parts $base.part_*" >&2; exit 1; }
    [[ -f $base.sha256 ]] || { echo "error: no $base.sha256 to check the parts against" >&2; exit 1; }
    mkdir -p "$(dirname "$dest")"
    cat "$base".part_* > "$dest"
    want=$(cut -d' ' -f1 "$base.sha256") got=$(sha256sum "$dest" | cut -d' ' -f1)
    if [[ $want != "$got" ]]; then
      echo "error: $dest has sha256 $got, the parts' file had $want (a part missing or cut?)" >&2
      rm -f "$dest"
      exit 1
    fi
    echo "joined $(ls "$base".part_* | wc -l) parts into $dest (sha256 checked)"
    ;;
  fetch)
    base=${2:?usage: parts.sh fetch PATH/NAME DIR} dir=${3:?usage: parts.sh fetch PATH/NAME DIR}
    source "$(dirname "$0")/unpack_archived.sh"
    mkdir -p "$dir"
    name=$(basename "$base")
    git_version "$base.sha256" "$dir/$name.sha256" \
      || { rm -f "$dir/$name.sha256"; echo "error: $base.sha256 was never committed" >&2; exit 1; }
    for i in $(seq -w 0 99); do
      git_version "$base.part_$i" "$dir/$name.part_$i" > /dev/null || { rm -f "$dir/$name.part_$i"; break; }
    done
    [[ $i != 00 ]] || { echo "error: no committed parts $base.part_*" >&2; exit 1; }
    ls -l "$dir/$name".part_* "$dir/$name.sha256"
    ;;
  *)
    echo "usage: experiments/parts.sh split FILE DIR [MIB] | join DIR/NAME DEST | fetch PATH/NAME DIR" >&2
    exit 2
    ;;
esac
