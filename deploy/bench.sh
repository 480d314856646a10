#!/usr/bin/env bash
# What accuracy costs in time for fusion: the sweeps of docs/performance.md
# ("Accuracy against time"), the kernel benchmarks, and the 512^3 runs on the
# recordings where they are found. Each run writes JSON (what
# docs/tools/plot_tradeoffs.py draws) and a Markdown table.
# Usage: deploy/bench.sh BUILD_DIR OUT_DIR [quick]
#   BUILD_DIR  a configured and built tree (CPU or CUDA backend)
#   OUT_DIR    where the JSON and Markdown results go
#   quick      20 frames a sweep instead of 60, and no 7-Scenes run
set -euo pipefail
if [ $# -lt 2 ]; then
  echo "usage: deploy/bench.sh BUILD_DIR OUT_DIR [quick]" >&2
  exit 2
fi
build=$1
out=$2
mode=${3:-full}
configs="$(cd "$(dirname "$0")" && pwd)/configs"
bench="$build/bin/arsim-bench-fusion"
[ -x "$bench" ] || { echo "bench: $bench not found: build $build first" >&2; exit 2; }
mkdir -p "$out"
# The recordings: the environment's ARSIM_DATA_DIR, else the build's (its CMake cache).
data=${ARSIM_DATA_DIR:-$(sed -n 's/^ARSIM_DATA_DIR:[A-Z]*=//p' "$build/CMakeCache.txt" 2>/dev/null || true)}

# Per-kernel timings (Google Benchmark).
"$build/bin/arsim-bench-kernels" --benchmark_min_time=0.2 --benchmark_out="$out/kernels.json" \
  --benchmark_out_format=json | tee "$out/kernels.txt"

frames=60
[ "$mode" = quick ] && frames=20
# Accuracy against time: voxel size over one 2.048 m volume, and ICP iterations.
"$bench" --source synthetic:room --frames $frames --volume-size 2.048 --voxel-sizes 0.016,0.008,0.004,0.002 \
  --icp-iterations "10,5,4" --json "$out/voxel_sweep.json" --markdown "$out/voxel_sweep.md"
"$bench" --source synthetic:room --frames $frames --volume-size 2.048 --voxel-sizes 0.004 \
  --icp-iterations "10,5,4;5,3,2;2,2,1;1,1,1;20,10,8" --json "$out/icp_sweep.json" --markdown "$out/icp_sweep.md"
# The 512^3 volume on the recordings, when they are there.
if [ -n "$data" ] && [ -d "$data/tum_fr2_desk_50" ]; then
  "$bench" --config "$configs/tum.json" --source "tum:$data/tum_fr2_desk_50" --frames 50 \
    --volume-size 4.096 --voxel-sizes 0.008 --icp-iterations "10,5,4" \
    --json "$out/tum_512.json" --markdown "$out/tum_512.md"
else
  echo "bench: no tum_fr2_desk_50 under '${data}' (set ARSIM_DATA_DIR): TUM run left out" >&2
fi
if [ "$mode" != quick ] && [ -n "$data" ] && [ -d "$data/7scenes_redkitchen_0000_0299" ]; then
  "$bench" --source "7scenes:$data/7scenes_redkitchen_0000_0299" \
    --frames 300 --volume-size 4.096 --voxel-sizes 0.008 --icp-iterations "10,5,4" \
    --json "$out/7scenes_512.json" --markdown "$out/7scenes_512.md"
fi
