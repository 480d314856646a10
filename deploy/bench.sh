#!/usr/bin/env bash
# The fusion benchmarks recorded in docs/benchmarks.md.
# Usage: deploy/bench.sh BUILD_DIR OUT_DIR [quick]
#   BUILD_DIR  a configured and built tree (CPU or CUDA backend)
#   OUT_DIR    where the JSON and Markdown results go
set -euo pipefail
build=$1
out=$2
mode=${3:-full}
mkdir -p "$out"
bench="$build/server/arsim-bench-fusion"
data=${ARSIM_DATA_DIR:-$(cd "$(dirname "$0")/.." && pwd)/../shared/data}
[ -d "$(dirname "$0")/../.gpu-data" ] && data="$(cd "$(dirname "$0")/.." && pwd)/.gpu-data"

# Per-kernel timings (Google Benchmark).
"$build/tests/bench_kernels" --benchmark_min_time=0.2 --benchmark_out="$out/kernels.json" --benchmark_out_format=json \
  | tee "$out/kernels.txt"

frames=60
[ "$mode" = quick ] && frames=20
# Accuracy against time: voxel size over one 2.048 m volume, and ICP iterations.
"$bench" --source synthetic:room --frames $frames --volume-size 2.048 --voxel-sizes 0.016,0.008,0.004,0.002 \
  --icp-iterations "10,5,4" --json "$out/voxel_sweep.json" --markdown "$out/voxel_sweep.md"
"$bench" --source synthetic:room --frames $frames --volume-size 2.048 --voxel-sizes 0.004 \
  --icp-iterations "10,5,4;5,3,2;2,2,1;1,1,1;20,10,8" --json "$out/icp_sweep.json" --markdown "$out/icp_sweep.md"
# The 512^3 target on real data, when the recording is there.
if [ -d "$data/tum_fr2_desk_50" ]; then
  "$bench" --config "$(dirname "$0")/configs/tum.json" --source "tum:$data/tum_fr2_desk_50" --frames 50 \
    --volume-size 4.096 --voxel-sizes 0.008 --icp-iterations "10,5,4" \
    --json "$out/tum_512.json" --markdown "$out/tum_512.md"
fi
if [ "$mode" != quick ] && [ -d "$data/7scenes_redkitchen_0000_0299" ]; then
  "$bench" --config "$(dirname "$0")/configs/7scenes.json" --source "7scenes:$data/7scenes_redkitchen_0000_0299" \
    --frames 300 --volume-size 4.096 --voxel-sizes 0.008 --icp-iterations "10,5,4" \
    --json "$out/7scenes_512.json" --markdown "$out/7scenes_512.md"
fi
