#!/usr/bin/env bash
# One short GPU lease, everything at once (the device tool's machines are often
# refused, and a fresh one costs minutes to start): build, the unit, validation
# and stability tests, kernel benchmarks, fusion at 512^3 on the synthetic room and
# on TUM fr2/desk, every solver case, and the solver benchmarks up to 1M particles.
# Run there with .deps and .gpu-data carried (deploy/gpu-deps.sh, deploy/gpu-data.sh tum_fr2_desk_50).
set -uo pipefail
cd "$(dirname "$0")/.."
out=${OUT:-$PWD/build-gpu/out}
deploy/gpu-run.sh quick
export LD_LIBRARY_PATH="${ARSIM_DEPS_PREFIX:-/tmp/arsim-deps}/usr/lib/x86_64-linux-gnu${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
if [ -d .gpu-data/tum_fr2_desk_50 ]; then
  build-gpu/server/arsim-bench-fusion --config deploy/configs/tum.json --source tum:.gpu-data/tum_fr2_desk_50 \
    --frames 50 --volume-size 4.096 --voxel-sizes 0.008 --icp-iterations "10,5,4" \
    --json "$out/tum_512.json" --markdown "$out/tum_512.md" 2>&1 | tail -2
fi
build-gpu/server/arsim-validate > "$out/validate.txt" 2>&1
grep -E "^(ok|FAIL)|<--" "$out/validate.txt"
build-gpu/server/arsim-bench-solver --workloads --sweep --scaling --max-particles 1000000 \
  --json "$out/bench_solver.json" 2>&1 | tee "$out/bench_solver.md"
grep -h -E "tests passed" "$out"/*.log
