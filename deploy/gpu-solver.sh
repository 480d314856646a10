#!/usr/bin/env bash
# The particle solver alone on a short GPU lease: builds only its targets, runs
# its unit, validation and stability tests on the CUDA backend, every
# arsim-validate case, the solver benchmarks up to 1M fluid particles, and the
# neighbour-loop kernels' memory bandwidth at 1M (deploy/gpu-bandwidth.sh).
# Run there with .deps carried (deploy/gpu-deps.sh); results in $OUT.
set -uo pipefail
cd "$(dirname "$0")/.."
out=${OUT:-$PWD/build-gpu/out}
ARSIM_GPU_TARGETS="test_solver_unit test_solver_validation test_solver_stability arsim-validate arsim-bench-solver" \
  deploy/gpu-run.sh exec true || exit 1
export LD_LIBRARY_PATH="${ARSIM_DEPS_PREFIX:-/tmp/arsim-deps}/usr/lib/x86_64-linux-gnu${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
for t in test_solver_unit test_solver_validation test_solver_stability; do
  timeout 240 build-gpu/tests/$t >"$out/$t.log" 2>&1
  echo "$t: rc $? $(grep -E "PASSED|FAILED" "$out/$t.log" | tr '\n' ' ')"
done
timeout 200 build-gpu/server/arsim-validate >"$out/validate.txt" 2>&1
grep -E "^(ok|FAIL)|<--" "$out/validate.txt"
timeout 240 build-gpu/server/arsim-bench-solver --workloads --sweep --scaling --max-particles 1000000 \
  --json "$out/bench_solver.json" 2>&1 | tee "$out/bench_solver.md"
deploy/gpu-bandwidth.sh 1000000
