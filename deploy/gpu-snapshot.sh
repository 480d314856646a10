#!/usr/bin/env bash
# A clean copy of one commit (default HEAD) in .gpu-src, for the device tool:
# usage: deploy/gpu-snapshot.sh [REV [BASELINE_REV]]; with a baseline, that
# commit goes to .gpu-src/.gpu-base, and gpu-session.sh times its solver in
# the same lease (timings compare only within one lease).
# it sends the working tree as it is when the call starts, so a GPU run of a
# commit can wait for a machine while the working tree moves on. The folder
# is kept out of git through .git/info/exclude; carry it with .deps and
# .gpu-data and run there:
#   cd .gpu-src && ln -sfn ../.deps .deps && ln -sfn ../.gpu-data .gpu-data && bash deploy/gpu-session.sh
set -euo pipefail
cd "$(dirname "$0")/.."
rev=${1:-HEAD}
exclude="$(git rev-parse --git-common-dir)/info/exclude"
mkdir -p "$(dirname "$exclude")"
grep -qx '/.gpu-src/' "$exclude" 2>/dev/null || echo '/.gpu-src/' >>"$exclude"
rm -rf .gpu-src
mkdir .gpu-src
git archive "$rev" | tar -x -C .gpu-src
git rev-parse "$rev" >.gpu-src/COMMIT
if [ -n "${2:-}" ]; then
  mkdir .gpu-src/.gpu-base
  git archive "$2" | tar -x -C .gpu-src/.gpu-base
  git rev-parse "$2" >.gpu-src/.gpu-base/COMMIT
  echo "gpu-snapshot: baseline $(cat .gpu-src/.gpu-base/COMMIT) in .gpu-src/.gpu-base"
fi
echo "gpu-snapshot: $(cat .gpu-src/COMMIT) in .gpu-src ($(du -sh .gpu-src | cut -f1))"
