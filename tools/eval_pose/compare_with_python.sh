#!/usr/bin/env bash
# Speed of the C++ pose pipeline against the Python reference of the paper's steps, in the same run on
# the same volume (issue 5). Needs a release build and the training packages (tools/setup.sh --training).
#   tools/eval_pose/compare_with_python.sh [RUNS]
# Prints both medians and their ratio. For benchmarks unset OPENBLAS_CORETYPE and use OpenBLAS:
#   env -u OPENBLAS_CORETYPE LD_LIBRARY_PATH=/usr/lib/x86_64-linux-gnu/openblas-openmp \
#       OMP_WAIT_POLICY=PASSIVE tools/eval_pose/compare_with_python.sh
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
runs=${1:-10}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
"$root/build/bin/ioct-sim" render --scene tissue --seed 11 --out "$work/volume" > /dev/null
cpp=()
for engine in opencv libtorch; do
  totals=()
  for ((n = 0; n < runs; ++n)); do
    out=$("$root/build/bin/ioct-host" estimate --volume "$work/volume/volume.nrrd" --json --warmup 2 \
          --engine "$engine" --projection-model "$root/host/models/projection.$([[ $engine == opencv ]] && echo onnx || echo pt)" \
          --bscan-model "$root/host/models/bscan.$([[ $engine == opencv ]] && echo onnx || echo pt)" 2>/dev/null || true)
    total=$(printf '%s' "$out" | /usr/bin/python3 -c 'import json,sys; d=json.load(sys.stdin); print(d.get("timing_ms",{}).get("total",""))' 2>/dev/null || true)
    [[ -n "$total" ]] && totals+=("$total")
  done
  if ((${#totals[@]})); then
    median=$(printf '%s\n' "${totals[@]}" | sort -g | awk '{a[NR]=$1} END {print (NR%2 ? a[(NR+1)/2] : (a[NR/2]+a[NR/2+1])/2)}')
    echo "C++ ioct-host ($engine): median total ${median} ms over ${#totals[@]} runs"
    cpp+=("$engine=$median")
  else
    echo "C++ ioct-host ($engine): not available in this build"
  fi
done
py=$(/usr/bin/python3 "$root/tools/eval_pose/python_reference.py" --volume "$work/volume/volume.nrrd" --runs "$runs")
echo "Python reference: $py"
py_total=$(printf '%s' "$py" | /usr/bin/python3 -c 'import json,sys; print(json.load(sys.stdin)["timing_ms_median"]["total"])')
for entry in "${cpp[@]}"; do
  echo "ratio python / C++ (${entry%%=*}): $(/usr/bin/python3 -c "print(round($py_total / ${entry#*=}, 2))")"
done
