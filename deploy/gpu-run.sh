#!/usr/bin/env bash
# Builds arsim's CUDA backend on a bare GPU machine (nvcc, CMake and ninja, no
# package manager, no network) and runs its tests and benchmarks there.
#
# Before: deploy/gpu-deps.sh here gathers the .deb files into .deps/debs;
# carry .deps (and .gpu-data, if deploy/gpu-data.sh made it) to the machine.
# Usage there:  deploy/gpu-run.sh [tests|bench|all|quick] [extra ctest arguments]
#               (quick: unit tests, kernel benchmarks and one 512^3 run, for a short lease)
#               deploy/gpu-run.sh exec COMMAND...   (build, then run COMMAND in the same environment;
#               with binaries from deploy/gpu-prebuild.sh for this commit, no build)
# Results go to $OUT (the device tool's output folder) or build-gpu/out.
set -euo pipefail
cd "$(dirname "$0")/.."
what=${1:-tests}
shift || true

prefix=${ARSIM_DEPS_PREFIX:-/tmp/arsim-deps}
if [ ! -d .deps/debs ]; then
  echo "gpu-run: .deps/debs is missing: run deploy/gpu-deps.sh first and carry .deps" >&2
  exit 2
fi
mkdir -p "$prefix"
for f in .deps/debs/*.deb; do dpkg -x "$f" "$prefix"; done
# FFmpeg built by deploy/gpu-ffmpeg.sh (Debian's binary packages are too big to carry).
[ -d .deps/ffmpeg/usr ] && cp -a .deps/ffmpeg/usr/. "$prefix/usr/"
lib="$prefix/usr/lib/x86_64-linux-gnu"
export CMAKE_PREFIX_PATH="$prefix/usr${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
export CPATH="$prefix/usr/include${CPATH:+:$CPATH}"
export LIBRARY_PATH="$lib${LIBRARY_PATH:+:$LIBRARY_PATH}"
export LD_LIBRARY_PATH="$lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
out=${OUT:-$PWD/build-gpu/out}
mkdir -p "$out"

nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader | tee "$out/gpu.txt"
# Binaries that deploy/gpu-prebuild.sh built here for this commit: exec runs
# them as they are when every library they need is found, so the lease does
# not spend its minutes compiling.
prebuilt=0
if [ "$what" = exec ] && [ -f .gpu-bin/bin.tgz ] && [ "$(cat .gpu-bin/COMMIT 2>/dev/null)" = "$(cat COMMIT 2>/dev/null)" ]; then
  nvcc_bin=$(command -v nvcc || echo /usr/local/cuda/bin/nvcc)
  export LD_LIBRARY_PATH="$LD_LIBRARY_PATH:$(dirname "$nvcc_bin")/../lib64"
  mkdir -p build-gpu
  tar -xzf .gpu-bin/bin.tgz -C build-gpu
  missing=$(for f in $(tar -tzf .gpu-bin/bin.tgz); do ldd "build-gpu/$f" | grep "not found" || true; done | sort -u)
  if [ -z "$missing" ]; then
    prebuilt=1
    echo "gpu-run: running the binaries prebuilt for $(cat COMMIT)"
  else
    echo "gpu-run: the prebuilt binaries lack libraries here, building instead:" "$missing"
    (cd build-gpu && rm -f $(tar -tzf ../.gpu-bin/bin.tgz))
  fi
fi
if [ "$prebuilt" = 1 ]; then
  exec "$@"
fi

data_args=()
[ -d .gpu-data ] && data_args=(-DARSIM_DATA_DIR="$PWD/.gpu-data")
cmake -S . -B build-gpu -G Ninja -DCMAKE_BUILD_TYPE=Release -DARSIM_CUDA=ON \
  -DCMAKE_CUDA_ARCHITECTURES=90-real "${data_args[@]}" >"$out/configure.log" 2>&1 || {
  tail -40 "$out/configure.log"
  exit 1
}
# ARSIM_GPU_TARGETS (e.g. "test_kernels bench_kernels") limits the build for a short lease.
targets=()
for t in ${ARSIM_GPU_TARGETS:-}; do targets+=(--target "$t"); done
cmake --build build-gpu -j"$(nproc)" "${targets[@]}" >"$out/build.log" 2>&1 || {
  grep -E "error|Error" "$out/build.log" | head -40
  exit 1
}
echo "gpu-run: built"

if [ "$what" = exec ]; then
  exec "$@"
fi
status=0
if [ "$what" = tests ] || [ "$what" = all ]; then
  ctest --test-dir build-gpu --output-on-failure --timeout 900 "$@" 2>&1 | tee "$out/ctest.log" | tail -40 || status=1
  grep -q "100% tests passed" "$out/ctest.log" || status=1
fi
if [ "$what" = bench ] || [ "$what" = all ]; then
  deploy/bench.sh build-gpu "$out" || status=1
fi
if [ "$what" = quick ]; then
  ctest --test-dir build-gpu --output-on-failure --timeout 300 -L unit 2>&1 | tee "$out/ctest.log" | tail -15 || status=1
  build-gpu/tests/bench_kernels --benchmark_min_time=0.2 --benchmark_out="$out/kernels.json" \
    --benchmark_out_format=json 2>&1 | tee "$out/kernels.txt" | tail -12 || status=1
  build-gpu/server/arsim-bench-fusion --source synthetic:room --frames 100 --volume-size 4.096 --voxel-sizes 0.008 \
    --icp-iterations "10,5,4" --json "$out/synthetic_512.json" --markdown "$out/synthetic_512.md" 2>&1 | tail -4 || status=1
  ctest --test-dir build-gpu --output-on-failure --timeout 300 -L "validation|stability" -E "SevenScenes|Fakenect" 2>&1 \
    | tee "$out/validation.log" | tail -15 || status=1
fi
exit $status
