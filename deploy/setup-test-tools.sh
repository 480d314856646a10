#!/usr/bin/env bash
# Installs the PyPI tools arsim's tests use as independent checks into the git-ignored virtualenv .venv-test/
# at the repository root: the official `mcap` reader (tests/mcap_independent_reader.py), pyzmq and protobuf.
# Idempotent: a quick no-op when the pinned versions are already there.
# Usage: deploy/setup-test-tools.sh       (no root needed; needs python3 with the venv module)
set -euo pipefail

repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$repo/.venv-test"

# Pinned so a test run does not change under us; all have wheels for CPython 3.11.
# protobuf 4.21.x is the runtime that matches Debian 12's protoc 3.21.12, whose generated _pb2 modules we load.
requirements=(
  mcap==1.2.2
  lz4==4.3.3
  zstandard==0.22.0
  pyzmq==25.1.2
  protobuf==4.21.12
)

# The stamp records the exact requirement list; a changed pin reinstalls.
stamp="$venv/.arsim-requirements"
wanted="$(printf '%s\n' "${requirements[@]}")"
if [ -x "$venv/bin/python" ] && [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$wanted" ]; then
  echo "setup-test-tools: $venv already has ${requirements[*]}"
  exit 0
fi

if [ ! -x "$venv/bin/python" ]; then
  echo "setup-test-tools: creating $venv"
  python3 -m venv "$venv"
fi
echo "setup-test-tools: installing ${requirements[*]}"
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check "${requirements[@]}"
# Proves the imports work before declaring success.
"$venv/bin/python" -c "import mcap.reader, zmq, google.protobuf, lz4.frame, zstandard"
printf '%s\n' "$wanted" >"$stamp"
echo "setup-test-tools: done"
