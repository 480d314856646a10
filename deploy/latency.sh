#!/usr/bin/env bash
# End-to-end latency of the server's frame loop (docs/performance.md,
# "Latency from capture"): the synthetic room with no objects, with
# deploy/scenes/desk_drop.json and with deploy/scenes/desk_flood.json (about
# 100,000 particles of water), each at the source's pace (--realtime) and
# flat out, with the composited video on the stream. A headless arsim-view on
# this machine decodes that video beside each run (when the build has one) and
# times each picture from its capture to its decoding. Each run's --stats JSON
# and the viewer's CSV go to OUT_DIR, and latency.md there is the table.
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

viewer="$build/bin/arsim-view"
run_index=0
run() {  # NAME PACE SCENE_ARGS...
  local name=$1 pace=$2
  shift 2
  local pace_args=""
  [ "$pace" = source ] && pace_args="--realtime --loop"
  local port=$(( 7790 + 2 * run_index ))
  run_index=$(( run_index + 1 ))
  echo "latency: $name, $pace" >&2
  # The viewer connects first (its requests wait for the server to bind) and
  # decodes until it is stopped after the server's last frame.
  local viewer_pid=""
  rm -f "$out/$name-$pace-viewer.csv"
  if [ -x "$viewer" ]; then
    "$viewer" --headless --video --frames 1000000 --timeout 120000 --stream-port "$port" \
      --command-port $(( port + 1 )) --latency-csv "$out/$name-$pace-viewer.csv" > "$out/$name-$pace-viewer.log" 2>&1 &
    viewer_pid=$!
  fi
  # shellcheck disable=SC2086
  "$server" --source synthetic:room --initial-pose groundtruth --frames "$frames" $pace_args "$@" \
    --stream-video --stream-port "$port" --command-port $(( port + 1 )) --quiet --stats "$out/$name-$pace.json" \
    "${extra[@]}" > "$out/$name-$pace.log" 2>&1
  if [ -n "$viewer_pid" ]; then
    sleep 1  # the last packets' way to the viewer
    kill "$viewer_pid" 2>/dev/null || true
    wait "$viewer_pid" 2>/dev/null || true
  fi
}
extra=("$@")
for pace in source flat; do
  run room "$pace"
  run desk_drop "$pace" --scene "$scenes/desk_drop.json"
  run desk_flood "$pace" --scene "$scenes/desk_flood.json"
done

python3 - "$out" <<'EOF'
import csv, json, math, sys, os
out = sys.argv[1]

# The server's conventions (core/stage_timer.h): the median of an even count
# is the mean of the middle two, other percentiles are nearest-rank.
def nearest_rank(values, q):
    v = sorted(values)
    return v[min(max(math.ceil(q * len(v)) - 1, 0), len(v) - 1)]

def median(values):
    v = sorted(values)
    n = len(v)
    return v[n // 2] if n % 2 else 0.5 * (v[n // 2 - 1] + v[n // 2])

def decoded(name, pace):
    path = os.path.join(out, f"{name}-{pace}-viewer.csv")
    if not os.path.exists(path):
        return "-"
    rows = list(csv.DictReader(open(path)))
    if not rows:
        return "-"
    ms = [(int(r["decoded_ns"]) - int(r["capture_ns"])) * 1e-6 for r in rows]
    hop = [(int(r["decoded_ns"]) - int(r["publish_ns"])) * 1e-6 for r in rows]
    return "%.1f / %.1f / %.1f (%d pictures; %.1f after publishing)" % (
        median(ms), nearest_rank(ms, 0.95), nearest_rank(ms, 0.99), len(ms), median(hop))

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
                    f"{pct('state')} | {pct('video')} | {decoded(name, pace)} | {fusion} | {med('solver')} | {med('render', 'encode')} | "
                    f"{med('stream.frame')} |")
head = ("| scene | pace | frames a second | dropped by capture | capture -> state published, ms p50 / p95 / p99 | "
        "capture -> video packet published, ms p50 / p95 / p99 | capture -> picture decoded in a viewer on this "
        "machine, ms p50 / p95 / p99 | fusion ms | solver ms | render + encode ms | stream ms |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|\n")
open(os.path.join(out, "latency.md"), "w").write(head + "\n".join(rows) + "\n")
print(head + "\n".join(rows))
EOF
