#!/usr/bin/env bash
# Copies shared recordings into .gpu-data (git-ignored) so that a GPU run can
# carry them: the device tool sends only the checkout, never ../shared, and at
# most 64 MiB a call. Usage: deploy/gpu-data.sh NAME... (folders of ../shared/data)
set -euo pipefail
cd "$(dirname "$0")/.."
src=${ARSIM_DATA_DIR:-../shared/data}
rm -rf .gpu-data
mkdir -p .gpu-data
for name in "$@"; do
  [ -d "$src/$name" ] || { echo "gpu-data: $src/$name not found" >&2; exit 1; }
  cp -r "$src/$name" .gpu-data/
done
echo "gpu-data: $(du -sh .gpu-data | cut -f1) in .gpu-data ($*)"
