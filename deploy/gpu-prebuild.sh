#!/usr/bin/env bash
# Builds CUDA binaries here (nvcc needs no GPU to compile) and packs them into
# .gpu-src/.gpu-bin, so that a short GPU lease spends its seconds measuring
# instead of compiling. deploy/gpu-run.sh there unpacks them into build-gpu and
# builds only when a binary is missing a library or is for another commit.
# Usage: deploy/gpu-prebuild.sh [BUILD_DIR] [TARGET...]   (after gpu-snapshot.sh)
#   BUILD_DIR defaults to build-cuda, configured the way gpu-run.sh configures.
# The binaries find their libraries there through the carried .deps prefix and
# the machine's own CUDA runtime (the toolkit there is CUDA 13, as here).
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build-cuda}
shift || true
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(arsim-server arsim-bench-render arsim-bench-stream arsim-bench-solver
  arsim-bench-fusion test_render test_video)
if [ ! -f .gpu-src/COMMIT ]; then
  echo "gpu-prebuild: no .gpu-src: run deploy/gpu-snapshot.sh first" >&2
  exit 2
fi
if [ "$(git rev-parse HEAD)" != "$(cat .gpu-src/COMMIT)" ] || [ -n "$(git status --porcelain --untracked-files=no)" ]; then
  echo "gpu-prebuild: the working tree is not the snapshot's commit $(cat .gpu-src/COMMIT): check it out first" >&2
  exit 2
fi
[ -f "$build/CMakeCache.txt" ] || cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release -DARSIM_CUDA=ON \
  -DCMAKE_CUDA_ARCHITECTURES=90-real >/dev/null
args=()
for t in "${targets[@]}"; do args+=(--target "$t"); done
cmake --build "$build" -j"$(nproc)" "${args[@]}"
files=()
for t in "${targets[@]}"; do
  f=$(cd "$build" && find server tests client -maxdepth 1 -type f -name "$t" | head -1)
  [ -n "$f" ] || { echo "gpu-prebuild: $t was not built in $build" >&2; exit 1; }
  files+=("$f")
done
mkdir -p .gpu-src/.gpu-bin
tar -czf .gpu-src/.gpu-bin/bin.tgz -C "$build" "${files[@]}"
cp .gpu-src/COMMIT .gpu-src/.gpu-bin/COMMIT
echo "gpu-prebuild: ${files[*]} for $(cat .gpu-src/COMMIT) in .gpu-src/.gpu-bin ($(du -sh .gpu-src/.gpu-bin | cut -f1))"
