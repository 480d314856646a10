#!/usr/bin/env bash
# End-to-end latency of the server's frame loop (docs/performance.md,
# "Latency from capture"): the synthetic room with no objects, with
# deploy/scenes/desk_drop.json and with deploy/scenes/desk_flood.json (about
# 100,000 particles of water), each at the source's pace (--realtime) and
# flat out, with the composited video on the stream. Each run's --stats JSON
# goes to OUT_DIR, and latency.md there is the table.
# Usage: deploy/latency.sh BUILD_DIR OUT_DIR [FRAMES [SERVER_ARGS...]]
#   FRAMES       frames processed a run (default 60)
#   SERVER_ARGS  more arsim-server flags for every run (e.g. --volume-dims 512 --voxel-size 0.008)
set -euo pipefail
if [ $# -lt 2 ]; then
  echo "usage: deploy/latency.sh BUILD_DIR OUT_DIR [FRAMES [SERVER_ARGS...]]" >&2
  exit 2
fi
build=$1
out=$2
frames=${3:-60}
shift $(( $# < 3 ? $# : 3 ))
server="$build/bin/arsim-server"
[ -x "$server" ] || { echo "latency: $server not found: build $build first" >&2; exit 2; }
scenes="$(cd "$(dirname "$0")" && pwd)/scenes"
mkdir -p "$out"

run() {  # NAME PACE SCENE_ARGS...
  local name=$1 pace=$2
  shift 2
  local pace_args=""
  [ "$pace" = source ] && pace_args="--realtime --loop"
  echo "latency: $name, $pace" >&2
  # shellcheck disable=SC2086
  "$server" --source synthetic:room --initial-pose groundtruth --frames "$frames" $pace_args "$@" \
    --stream-video --stream-port 0 --command-port 0 --quiet --stats "$out/$name-$pace.json" "${extra[@]}" \
    > "$out/$name-$pace.log" 2>&1
}
extra=("$@")
for pace in source flat; do
  run room "$pace"
  run desk_drop "$pace" --scene "$scenes/desk_drop.json"
  run desk_flood "$pace" --scene "$scenes/desk_flood.json"
done

python3 - "$out" <<'EOF'
import json, sys, os
out = sys.argv[1]
rows = []
for name, label in [("room", "synthetic room, no objects"), ("desk_drop", "desk_drop.json"),
                    ("desk_flood", "desk_flood.json (~100k particles)")]:
    for pace, pace_label in [("source", "source's pace"), ("flat", "flat out")]:
        s = json.load(open(os.path.join(out, f"{name}-{pace}.json")))
        lat, st = s["latency"], s["stages"]
        def pct(key):
            r = lat.get(key)
            return "%.1f / %.1f / %.1f" % (r["median_ms"], r["p95_ms"], r["p99_ms"]) if r else "-"
        def med(*names):
            return "%.1f" % sum(st[n]["median_ms"] for n in names if n in st)
        fusion = med("upload", "preprocess", "track", "integrate", "raycast")
        rows.append(f"| {label} | {pace_label} | {s['processed_fps']:.2f} | {s['frames']['dropped_by_capture']} | "
                    f"{pct('state')} | {pct('video')} | {fusion} | {med('solver')} | {med('render', 'encode')} | "
                    f"{med('stream.frame')} |")
head = ("| scene | pace | frames a second | dropped by capture | capture -> state published, ms p50 / p95 / p99 | "
        "capture -> video packet published, ms p50 / p95 / p99 | fusion ms | solver ms | render + encode ms | "
        "stream ms |\n|---|---|---|---|---|---|---|---|---|---|\n")
open(os.path.join(out, "latency.md"), "w").write(head + "\n".join(rows) + "\n")
print(head + "\n".join(rows))
EOF
