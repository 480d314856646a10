#!/usr/bin/env bash
# One short GPU lease, everything at once (the device tool's machines are often
# refused, a fresh one costs minutes to start, and one call may run 10 minutes):
# build, then the measurements in the order the open issues need them, each
# under its own time limit so that a slow step leaves the rest its turn, and
# all within ARSIM_SESSION_S seconds (default 540; a step that would not fit
# gets what is left, or is skipped):
#   fusion at 512^3 (synthetic room, TUM fr2/desk, TUM without brick skipping),
#   the solver benchmarks up to 1M particles (and a baseline commit's, built
#   here, when gpu-snapshot.sh was given one), the solver's tests, every
#   arsim-validate case, the neighbour-loop kernels' memory bandwidth at 1M
#   (deploy/gpu-bandwidth.sh), the stream's bytes and latency, the accuracy sweep, then the unit, validation
#   and stability tests of everything and the kernel benchmarks.
# Run there with .deps and .gpu-data carried (deploy/gpu-deps.sh, deploy/gpu-ffmpeg.sh,
# deploy/gpu-data.sh tum_fr2_desk_50).
# Usage: deploy/gpu-session.sh [all|fusion|solver|render]   render: only the stream, the
#   renderer, the video and the server with video on the synthetic room (what
#   deploy/gpu-prebuild.sh's binaries cover, so nothing compiles there).
set -uo pipefail
cd "$(dirname "$0")/.."
only=${1:-all}
want() { [ "$only" = all ] || [ "$only" = "$1" ]; }
out=${OUT:-$PWD/build-gpu/out}
logs=$PWD/build-gpu/session-logs  # each step's log, kept on the machine
mkdir -p "$out" "$logs"
exec > >(tee "$out/session.txt") 2>&1
start=$SECONDS
deploy/gpu-run.sh exec true || exit 1
echo "gpu-session: built in $((SECONDS - start)) s"
export LD_LIBRARY_PATH="${ARSIM_DEPS_PREFIX:-/tmp/arsim-deps}/usr/lib/x86_64-linux-gnu${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"

# step NAME LIMIT_S COMMAND...: output in $logs/NAME.log, rc and seconds printed.
deadline=${ARSIM_SESSION_S:-540}
step() {
  local name=$1 limit=$2 t0=$SECONDS
  shift 2
  local left=$((deadline - (SECONDS - start)))
  if [ "$left" -lt 15 ]; then
    echo "gpu-session: $name skipped (session time spent)"
    return
  fi
  [ "$limit" -gt "$left" ] && limit=$left
  timeout "$limit" "$@" >"$logs/$name.log" 2>&1
  echo "gpu-session: $name rc $? in $((SECONDS - t0)) s (at $((SECONDS - start)) s)"
}

if want fusion; then
step fusion_synthetic_512 60 build-gpu/server/arsim-bench-fusion --source synthetic:room --frames 100 \
  --volume-size 4.096 --voxel-sizes 0.008,0.004 --icp-iterations "10,5,4" \
  --json "$logs/synthetic_512.json" --markdown "$logs/synthetic_512.md"
if [ -d .gpu-data/tum_fr2_desk_50 ]; then
  step fusion_tum_512 60 build-gpu/server/arsim-bench-fusion --config deploy/configs/tum.json \
    --source tum:.gpu-data/tum_fr2_desk_50 --frames 50 --volume-size 4.096 --voxel-sizes 0.008 \
    --icp-iterations "10,5,4" --json "$logs/tum_512.json" --markdown "$logs/tum_512.md"
  # What the raycast's brick skipping saves on real depth.
  sed 's/"volume": {/"volume": {"skip_free_bricks": false, /' deploy/configs/tum.json >"$logs/tum_no_brick_skip.json"
  step fusion_tum_512_no_brick_skip 60 build-gpu/server/arsim-bench-fusion --config "$logs/tum_no_brick_skip.json" \
    --source tum:.gpu-data/tum_fr2_desk_50 --frames 50 --volume-size 4.096 --voxel-sizes 0.008 \
    --icp-iterations "10,5,4" --markdown "$logs/tum_512_no_brick_skip.md"
fi
cat "$logs"/synthetic_512.md "$logs"/tum_512.md "$logs"/tum_512_no_brick_skip.md 2>/dev/null
fi
if want solver; then
step bench_solver 120 build-gpu/server/arsim-bench-solver --workloads --scaling --max-particles 1000000 \
  --json "$logs/bench_solver.json"
cat "$logs/bench_solver.log"
if [ -d .gpu-base ]; then
  # The baseline commit's solver, timed in this same lease (gpu-snapshot.sh REV BASELINE_REV).
  ln -sfn ../.deps .gpu-base/.deps
  step base_build 150 env OUT="$logs/base" ARSIM_GPU_TARGETS=arsim-bench-solver .gpu-base/deploy/gpu-run.sh exec true
  step base_bench_solver 90 .gpu-base/build-gpu/server/arsim-bench-solver --workloads --scaling \
    --max-particles 1000000
  echo "baseline $(cat .gpu-base/COMMIT):"
  cat "$logs/base_bench_solver.log"
fi
for t in test_solver_unit test_solver_validation test_solver_stability; do
  step "$t" 150 build-gpu/tests/$t
  grep -E "^\[  (PASSED|FAILED) |^\[  FAILED  \]" "$logs/$t.log"
done
fi
if want render; then
# The compositing renderer on the NVIDIA driver's OpenGL (issue #5: render <= 4 ms a 640x480 frame with a 100k fluid).
if [ -x build-gpu/server/arsim-bench-render ]; then
  step bench_render 90 build-gpu/server/arsim-bench-render --frames 100 --json "$logs/bench_render.json"
  cat "$logs/bench_render.log"
  # NVIDIA's driver can run the GL calls on a thread of its own: what that does to the CPU's part of a frame.
  step bench_render_threaded 90 env __GL_THREADED_OPTIMIZATIONS=1 build-gpu/server/arsim-bench-render --frames 100
  echo "the same with __GL_THREADED_OPTIMIZATIONS=1:"
  cat "$logs/bench_render_threaded.log"
  step bench_render_nvenc 30 build-gpu/server/arsim-bench-render --frames 20 --encoder h264_nvenc
  tail -4 "$logs/bench_render_nvenc.log"
  step test_render 60 build-gpu/tests/test_render
  grep -E "^\[  (PASSED|FAILED) |^\[  FAILED  \]|renderer" "$logs/test_render.log"
fi
# The encoder and MP4 writer on the FFmpeg that deploy/gpu-ffmpeg.sh built (carried in .deps/ffmpeg).
if [ -x build-gpu/tests/test_video ]; then
  step test_video 60 build-gpu/tests/test_video
  grep -E "^\[  (PASSED|FAILED) |^\[  FAILED  \]" "$logs/test_video.log"
fi
# The whole server with video on the synthetic room: a fluid poured, then solids and cloth dropped.
# The pour also with each picture encoded in the frame it is drawn (a file's default is a frame behind).
for run in desk_pour desk_drop desk_pour:off; do
  scene=${run%%:*}
  read_behind=auto
  [ "$run" != "$scene" ] && read_behind=${run#*:}
  step "server_${run/:/_}" 90 build-gpu/server/arsim-server --source synthetic:room --initial-pose groundtruth \
    --scene "deploy/scenes/$scene.json" --no-stream --frames 200 --video-read-behind "$read_behind" \
    --video "$logs/${run/:/_}.mp4"
  echo "server, $scene, --video-read-behind $read_behind:"
  grep -E "^(render|encode|video|solver |solver:|track|integrate|raycast)" "$logs/server_${run/:/_}.log"
done
cp "$logs/desk_pour.mp4" "$out/" 2>/dev/null
# The stream's bytes and loopback latency (issue #4: <= 5 ms added at 100k particles).
step bench_stream 60 build-gpu/server/arsim-bench-stream --frames 60 --json "$logs/bench_stream.json"
cat "$logs/bench_stream.log"
fi
if want solver; then
step validate 120 build-gpu/server/arsim-validate
grep -E "^(ok|FAIL)|<--" "$logs/validate.log"
step bandwidth 220 env OUT="$logs" deploy/gpu-bandwidth.sh 1000000
cat "$logs/bandwidth.md" 2>/dev/null
step bench_sweep 90 build-gpu/server/arsim-bench-solver --sweep --json "$logs/bench_sweep.json"
cat "$logs/bench_sweep.log"
step ctest 240 ctest --test-dir build-gpu --output-on-failure --timeout 200 -L "unit|validation|stability" \
  -E "SevenScenes|Fakenect|SolverValidation|SolverStability"
tail -15 "$logs/ctest.log"
step bench_kernels 60 build-gpu/tests/bench_kernels --benchmark_min_time=0.2 --benchmark_out="$logs/kernels.json" \
  --benchmark_out_format=json
tail -12 "$logs/bench_kernels.log"
fi
# Few files come back from the device tool: the session's output (every
# table above) and the benchmarks' JSON.
cp "$logs"/bench_render.json "$logs"/bench_solver.json "$logs"/bench_sweep.json "$logs"/bench_stream.json "$logs"/tum_512.json "$logs"/synthetic_512.json "$out"/ 2>/dev/null
