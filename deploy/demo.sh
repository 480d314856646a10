#!/usr/bin/env bash
# Sets up arsim and runs the server on its built-in synthetic room (no data or
# sensor needed): fuses 300 frames, writes the trajectory, the true
# trajectory, a coloured mesh and per-stage statistics into demo-output/.
# Arguments are passed on to arsim-server (e.g. --source tum:DIR).
set -euo pipefail
cd "$(dirname "$0")/.."
deploy/setup.sh
backend=OFF
command -v nvcc >/dev/null && nvidia-smi >/dev/null 2>&1 && backend=ON
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DARSIM_CUDA=$backend
cmake --build build -j"$(nproc)" --target arsim-server
mkdir -p demo-output
build/server/arsim-server --no-stream --source synthetic:room \
  --trajectory demo-output/trajectory.txt --groundtruth demo-output/groundtruth.txt \
  --mesh demo-output/room.ply --stats demo-output/stats.json "$@"
echo "demo: outputs in demo-output/ (open room.ply in MeshLab or CloudCompare)"
