# Sourced by the experiments/*_gpu.sh scripts: `script.sh PART OUT ...` -> $part, $out, $res (= OUT/res, created).
set -uo pipefail
part=$1
out=$2
res=$out/res
mkdir -p "$res"
export PYTHONUNBUFFERED=1
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader
