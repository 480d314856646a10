#!/usr/bin/env bash
# One short GPU lease, everything at once (the device tool's machines are often
# refused, a fresh one costs minutes to start, and one call may run 10 minutes):
# build, then the measurements in the order the open issues need them, each
# under its own time limit so that a slow step leaves the rest its turn:
#   fusion at 512^3 (synthetic room, TUM fr2/desk), the solver's tests, every
#   arsim-validate case, the solver benchmarks up to 1M particles, the
#   neighbour-loop kernels' memory bandwidth at 1M (deploy/gpu-bandwidth.sh),
#   then the unit, validation and stability tests of everything and the kernel
#   benchmarks.
# Run there with .deps and .gpu-data carried (deploy/gpu-deps.sh, deploy/gpu-data.sh tum_fr2_desk_50).
set -uo pipefail
cd "$(dirname "$0")/.."
out=${OUT:-$PWD/build-gpu/out}
mkdir -p "$out"
start=$SECONDS
deploy/gpu-run.sh exec true || exit 1
echo "gpu-session: built in $((SECONDS - start)) s"
export LD_LIBRARY_PATH="${ARSIM_DEPS_PREFIX:-/tmp/arsim-deps}/usr/lib/x86_64-linux-gnu${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"

# step NAME LIMIT_S COMMAND...: output in $out/NAME.log, rc and seconds printed.
step() {
  local name=$1 limit=$2 t0=$SECONDS
  shift 2
  timeout "$limit" "$@" >"$out/$name.log" 2>&1
  echo "gpu-session: $name rc $? in $((SECONDS - t0)) s (at $((SECONDS - start)) s)"
}

step fusion_synthetic_512 60 build-gpu/server/arsim-bench-fusion --source synthetic:room --frames 100 \
  --volume-size 4.096 --voxel-sizes 0.008,0.004 --icp-iterations "10,5,4" \
  --json "$out/synthetic_512.json" --markdown "$out/synthetic_512.md"
if [ -d .gpu-data/tum_fr2_desk_50 ]; then
  step fusion_tum_512 60 build-gpu/server/arsim-bench-fusion --config deploy/configs/tum.json \
    --source tum:.gpu-data/tum_fr2_desk_50 --frames 50 --volume-size 4.096 --voxel-sizes 0.008 \
    --icp-iterations "10,5,4" --json "$out/tum_512.json" --markdown "$out/tum_512.md"
  # What the raycast's brick skipping saves on real depth.
  sed 's/"volume": {/"volume": {"skip_free_bricks": false, /' deploy/configs/tum.json >"$out/tum_no_brick_skip.json"
  step fusion_tum_512_no_brick_skip 60 build-gpu/server/arsim-bench-fusion --config "$out/tum_no_brick_skip.json" \
    --source tum:.gpu-data/tum_fr2_desk_50 --frames 50 --volume-size 4.096 --voxel-sizes 0.008 \
    --icp-iterations "10,5,4" --markdown "$out/tum_512_no_brick_skip.md"
fi
cat "$out"/synthetic_512.md "$out"/tum_512.md "$out"/tum_512_no_brick_skip.md 2>/dev/null
for t in test_solver_unit test_solver_validation test_solver_stability; do
  step "$t" 150 build-gpu/tests/$t
  grep -E "^\[  (PASSED|FAILED) |^\[  FAILED  \]" "$out/$t.log"
done
step validate 120 build-gpu/server/arsim-validate
grep -E "^(ok|FAIL)|<--" "$out/validate.log"
if [ -d .gpu-base ]; then
  # The baseline commit's solver, timed in this same lease (gpu-snapshot.sh REV BASELINE_REV).
  ln -sfn ../.deps .gpu-base/.deps
  step base_build 200 env OUT="$out/base" ARSIM_GPU_TARGETS=arsim-bench-solver .gpu-base/deploy/gpu-run.sh exec true
  step base_bench_solver 120 .gpu-base/build-gpu/server/arsim-bench-solver --workloads --scaling \
    --max-particles 1000000
  echo "baseline $(cat .gpu-base/COMMIT):"
  cat "$out/base_bench_solver.log"
fi
step bench_solver 150 build-gpu/server/arsim-bench-solver --workloads --sweep --scaling --max-particles 1000000 \
  --json "$out/bench_solver.json"
cat "$out/bench_solver.log"
step bandwidth 220 deploy/gpu-bandwidth.sh 1000000
cat "$out/bandwidth.md" 2>/dev/null
step ctest 240 ctest --test-dir build-gpu --output-on-failure --timeout 200 -L "unit|validation|stability" \
  -E "SevenScenes|Fakenect|SolverValidation|SolverStability"
tail -15 "$out/ctest.log"
step bench_kernels 60 build-gpu/tests/bench_kernels --benchmark_min_time=0.2 --benchmark_out="$out/kernels.json" \
  --benchmark_out_format=json
tail -12 "$out/bench_kernels.log"
