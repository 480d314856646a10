#!/usr/bin/env bash
# Sets up and runs arsim's tests on the CPU backend: the README's test command,
# and what CI runs. Extra arguments go to ctest (e.g. -L unit).
set -euo pipefail
cd "$(dirname "$0")/.."
deploy/setup.sh
deploy/setup-test-tools.sh  # PyPI readers the tests check our files against
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DARSIM_CUDA=OFF
cmake --build build -j"$(nproc)"
ctest --test-dir build --output-on-failure --timeout 1200 "$@"
