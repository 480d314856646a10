#!/usr/bin/env bash
# Sets up and runs arsim's tests on the CPU backend: the README's test command,
# and what CI runs. Extra arguments go to ctest (e.g. -L unit).
# The recorded datasets are found through ARSIM_DATA_DIR (default: the folder
# the top CMakeLists.txt names); with ARSIM_REQUIRE_DATA=1 a missing one is a
# failure, not a skip.
set -euo pipefail
cd "$(dirname "$0")/.."
deploy/setup.sh
deploy/setup-test-tools.sh  # PyPI readers the tests check our files against
data_args=(-DARSIM_REQUIRE_DATA="${ARSIM_REQUIRE_DATA:-OFF}")
[ -n "${ARSIM_DATA_DIR:-}" ] && data_args+=(-DARSIM_DATA_DIR="$ARSIM_DATA_DIR")
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DARSIM_CUDA=OFF "${data_args[@]}"
cmake --build build -j"$(nproc)"
ctest --test-dir build --output-on-failure --timeout 1200 "$@"
