#!/usr/bin/env bash
# The documented training run of both networks (issue 4), from simulator export to the shipped models
# and their evaluation. Run from the repository root with a built ioct-sim:
#   tools/train/train_all.sh BUILD_DIR WORK_DIR [TRAIN_COUNT] [TEST_COUNT]
# Writes host/models/{projection,bscan}.{onnx,pt,json} + drift references, and WORK_DIR/*.log, *.json.
# Budget: <= ~60 min for both networks on a 2-core machine (they train concurrently, 48 min each).
set -euo pipefail
build=${1:?build dir with bin/ioct-sim}
work=${2:?work dir}
train_count=${3:-800}
test_count=${4:-60}
root=$(cd "$(dirname "$0")/../.." && pwd)
py=/usr/bin/python3  # Debian's interpreter, with python3-torch
mkdir -p "$work"

# Speed (measured on the 2-core VM): OpenBLAS instead of the reference BLAS, no malloc trimming,
# passive OpenMP waits. OPENBLAS_CORETYPE is unset for training only.
blas=/usr/lib/x86_64-linux-gnu/openblas-openmp
export LD_LIBRARY_PATH=$blas${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}
export GLIBC_TUNABLES=glibc.malloc.trim_threshold=2000000000:glibc.malloc.mmap_threshold=2000000000
export OMP_WAIT_POLICY=PASSIVE
unset OPENBLAS_CORETYPE

# Datasets, rendered in the background while training runs: the training export in two halves
# (seeds 4001, 4002; one render thread each) and the held-out test export (seed 9004).
half=$((train_count / 2))
"$build/bin/ioct-sim" dataset --out "$work/train_a" --count "$half" --seed 4001 --threads 1 > "$work/sim_a.log" 2>&1 &
"$build/bin/ioct-sim" dataset --out "$work/train_b" --count "$half" --seed 4002 --threads 1 > "$work/sim_b.log" 2>&1 &
"$build/bin/ioct-sim" dataset --out "$work/test" --count "$test_count" --seed 9004 --threads 1 > "$work/sim_test.log" 2>&1 &

# Both networks train at once, one thread each: on 2 cores shared with compilers, two 1-thread
# processes were 3-4x faster than one 2-thread process (OpenMP barriers stall when a thread is
# descheduled). They pick up new samples before each epoch for 38 min; 48 min budget each.
for net in projection bscan; do
  $py "$root/tools/train/train.py" --net $net --data "$work/train_a" --data "$work/train_b" \
    --out "$work/$net.ckpt" --epochs 200 --minutes 48 --grow-minutes 38 --seed 4 --threads 1 2>&1 \
    | grep --line-buffered -v Warning > "$work/$net.log" &
done
wait
first=$(ls "$work/test/meta" | head -1)
first=${first%.json}
$py "$root/tools/train/export.py" --ckpt "$work/projection.ckpt" \
  --drift-input "$work/test/projection/$first.png" --out "$root/host/models" | tee -a "$work/projection.log"
$py "$root/tools/train/export.py" --ckpt "$work/bscan.ckpt" \
  --drift-input "$work/test/bscan/$first.png" --out "$root/host/models" | tee -a "$work/bscan.log"
$py "$root/tools/train/evaluate.py" sim --data "$work/test" --overlays "$work/overlays" > "$work/eval_sim.json"
$py "$root/tools/train/evaluate.py" heidelberg --overlays "$work/overlays" > "$work/eval_heidelberg.json"
$py "$root/tools/train/evaluate.py" laves --overlays "$work/overlays" > "$work/eval_laves.json"
echo "train_all: done; figures in $work/eval_*.json, overlays in $work/overlays"
