#!/usr/bin/env bash
# arsim's main job on the built-in synthetic room, with no sensor and no data:
# installs the Debian packages, builds (the CUDA backend where nvcc and a GPU
# are found, else the CPU backend), then runs arsim-server. It fuses the room
# into a model, drops boxes, a ball and a napkin onto the desk and pours water
# beside them, writes the composited camera view as MP4 and the session as an
# MCAP recording, and serves the stream on this machine while it runs.
#
# Usage: deploy/demo.sh [--out DIR] [--bin DIR] [ARSIM-SERVER ARGUMENTS...]
#   --out DIR   where the results go (default demo-output/)
#   --bin DIR   run the programs already built in DIR (e.g. build/bin): no
#               package installation, no build
#   Other arguments go to arsim-server after the demo's own, e.g. --frames 100.
#   With --source (another source: --source tum:DIR --config deploy/configs/tum.json)
#   the desk scene, which is in the synthetic room's frame, is left out.
set -euo pipefail
cd "$(dirname "$0")/.."
out=demo-output
bin=""
server_args=()
own_source=0
while [ $# -gt 0 ]; do
  case $1 in
    --out) out=${2:?--out needs a folder}; shift 2 ;;
    --bin) bin=${2:?--bin needs a folder}; shift 2 ;;
    --source|--source=*) own_source=1; server_args+=("$1"); shift ;;
    *) server_args+=("$1"); shift ;;
  esac
done

if [ -z "$bin" ]; then
  deploy/setup.sh
  backend=OFF
  command -v nvcc >/dev/null && nvidia-smi >/dev/null 2>&1 && backend=ON
  cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DARSIM_CUDA=$backend
  targets=(arsim-server arsim-play arsim-spawn arsim-record arsim-relay arsim-keys)
  cmake --build build --target help | grep -q "arsim-view" && targets+=(arsim-view)
  cmake --build build -j"$(nproc)" --target "${targets[@]}"
  bin=build/bin
fi
[ -x "$bin/arsim-server" ] || { echo "demo: $bin/arsim-server not found" >&2; exit 2; }
mkdir -p "$out"

scene_args=()
if [ "$own_source" = 0 ]; then
  scene_args=(--source synthetic:room --config deploy/configs/synthetic_room.json --initial-pose groundtruth
              --scene deploy/scenes/desk_demo.json)
fi
video_args=()
# The help text is read whole first: with pipefail, grep -q leaving early
# would fail the server's write (SIGPIPE) and the test with it.
server_help=$("$bin/arsim-server" --help)
if grep -q -- "--video " <<<"$server_help"; then
  video_args=(--video "$out/room.mp4")
else
  echo "demo: this build has no video (it needs FFmpeg's libraries and EGL): no MP4" >&2
fi

started=$SECONDS
"$bin/arsim-server" "${scene_args[@]}" "${video_args[@]}" --record "$out/session.mcap" \
  --trajectory "$out/trajectory.txt" --groundtruth "$out/groundtruth.txt" --mesh "$out/room.ply" \
  --stats "$out/stats.json" "${server_args[@]}"

echo
echo "demo: done in $((SECONDS - started)) s; in $out/:"
for f in room.ply trajectory.txt groundtruth.txt room.mp4 session.mcap stats.json; do
  [ -f "$out/$f" ] && printf '  %-16s %s\n' "$f" "$(du -h "$out/$f" | cut -f1)"
done
cat <<TEXT
How to look at it:
  the video           any player: ffplay $out/room.mp4 (or mpv, VLC)
  the session         $bin/arsim-play $out/session.mcap --loop
                      and, beside it: $bin/arsim-view --connect 127.0.0.1
  the fused room      $out/room.ply in MeshLab or CloudCompare
  the trajectory      $out/trajectory.txt against $out/groundtruth.txt (TUM format; ATE in the table above)
TEXT
