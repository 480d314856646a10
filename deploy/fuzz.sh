#!/usr/bin/env bash
# Builds the libFuzzer targets (tests/fuzz: clang, the project instrumented with
# the fuzzer's coverage, AddressSanitizer and UndefinedBehaviorSanitizer) and
# runs each on top of its corpus in tests/fuzz/corpus/<target>/ for SECONDS
# (default 60), the targets side by side. A crash, a sanitizer report, an input
# that runs past 10 s or past 2 GiB fails the run; the input that did it is
# kept in build-fuzz/findings/<target>/ and the fuzzer's report in
# build-fuzz/findings/<target>.log. What the run found new stays in
# build-fuzz/corpus/<target>/ (merge it into the repository's corpus with
# libFuzzer's -merge=1 when it is worth keeping).
# Usage: deploy/fuzz.sh [SECONDS]     (deploy/setup.sh installs clang)
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-60}"
targets=(fuzz_commands fuzz_mcap_reader)

# -O1 and line tables only: the instrumented build is compiled on every CI
# run, and a sanitizer's report needs file and line, not full debug info.
cmake -S . -B build-fuzz -G Ninja -DARSIM_CUDA=OFF -DARSIM_FUZZ=ON -DCMAKE_C_COMPILER=clang \
  -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -gline-tables-only" -DCMAKE_C_FLAGS_RELWITHDEBINFO="-O1 -gline-tables-only"
cmake --build build-fuzz -j"$(nproc)" --target "${targets[@]}"

pids=()
for t in "${targets[@]}"; do
  mkdir -p "build-fuzz/corpus/$t" "build-fuzz/findings/$t"
  cp -n "tests/fuzz/corpus/$t/"* "build-fuzz/corpus/$t/"
  # One thread each (the command target's solver would take every core), so
  # the targets run side by side on a two-core machine.
  OMP_NUM_THREADS=1 "build-fuzz/bin/$t" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -max_len=8192 \
    -print_final_stats=1 -artifact_prefix="build-fuzz/findings/$t/" "build-fuzz/corpus/$t" \
    >"build-fuzz/findings/$t.log" 2>&1 &
  pids+=($!)
done
status=0
for i in "${!targets[@]}"; do
  t="${targets[$i]}"
  if wait "${pids[$i]}"; then
    runs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "build-fuzz/findings/$t.log" | grep -o '[0-9]*$' || true)
    echo "fuzz: $t: no crash in ${seconds} s (${runs:-?} inputs run)"
  else
    echo "fuzz: $t FAILED; its report (build-fuzz/findings/$t.log) ends:" >&2
    tail -n 60 "build-fuzz/findings/$t.log" >&2
    status=1
  fi
done
exit "$status"
