#!/usr/bin/env bash
# arsim's GPU tests and benchmarks on the GPU host, after install.sh. Each step
# runs under its own time limit (timeout), its output in OUT/logs/STEP.log; the
# benchmarks write their JSON and Markdown into OUT; a table of the steps
# (name, rc, seconds) ends the run, also in OUT/summary.md; the whole console
# output is in OUT/bench.txt.
# Usage: bench.sh [GROUP...] [--out DIR] [--build DIR] [--prefix DIR]
#                 [--step-timeout S | --step-timeout STEP=S]... [--list]
#   GROUP    all (default: fusion solver render stream tests kernels), or any of
#            fusion   arsim-bench-fusion: synthetic room at 512^3 (8 mm) and 1024^3 (4 mm)
#                     in a 4.096 m volume; TUM fr2/desk (50 frames) at 512^3, with and
#                     without the raycast's brick skipping, when that recording is there
#            solver   arsim-bench-solver (workloads and scaling to 1M particles, the
#                     sweep), arsim-validate (the exact scenes, then the fused room),
#                     the solver's tests, and the neighbour-loop
#                     kernels' DRAM bandwidth by Nsight Compute (bandwidth.sh)
#            render   arsim-bench-render (plain, with NVIDIA's threaded GL, with NVENC),
#                     test_render, test_video, arsim-server with --video on two scenes
#            stream   arsim-bench-stream: the stream's bytes and loopback latency
#            tests    ctest -L "unit|validation|stability"
#            kernels  arsim-bench-kernels (Google Benchmark)
#            accuracy deploy/bench.sh's accuracy-against-time sweeps (not in all: long)
#   --out DIR            results (default BUILD/results)
#   --build DIR          the build tree (default src/build-cuda beside this script's
#                        src/, or build-cuda of the checkout this script is in)
#   --prefix DIR         the install.sh prefix (default: the one install.sh recorded)
#   --step-timeout S     every step's limit in seconds; STEP=S for one step (repeatable)
#   --list               print the steps and their default limits, run nothing
# A step whose program is not built is skipped (rc "skip"); the exit status is 1
# when any step that ran failed or timed out (rc 124 or 137).
set -uo pipefail
here=$(cd "$(dirname "$0")" && pwd)

die() { echo "bench: $*" >&2; exit 2; }

groups=()
out=""
build=""
prefix=""
all_timeout=""
declare -A step_timeout=()
list=0
while [ $# -gt 0 ]; do
  case $1 in
    --out) out=$2; shift 2 ;;
    --build) build=$2; shift 2 ;;
    --prefix) prefix=$2; shift 2 ;;
    --step-timeout)
      case $2 in
        *=*) step_timeout[${2%%=*}]=${2#*=} ;;
        *) all_timeout=$2 ;;
      esac
      shift 2
      ;;
    --list) list=1; shift ;;
    -h|--help) sed -n '2,/^set -uo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
    all|fusion|solver|render|stream|tests|kernels|accuracy) groups+=("$1"); shift ;;
    *) die "unknown argument '$1' (see --help)" ;;
  esac
done
[ ${#groups[@]} -gt 0 ] || groups=(all)
want() {
  local g
  for g in "${groups[@]}"; do
    [ "$g" = "$1" ] && return 0
    [ "$g" = all ] && [ "$1" != accuracy ] && return 0
  done
  return 1
}

# The source tree: the bundle's src/ (this script's bundle copy) or this checkout.
if [ -f "$here/src/CMakeLists.txt" ]; then
  src=$here/src
elif [ -f "$here/../../CMakeLists.txt" ]; then
  src=$(cd "$here/../.." && pwd)
else
  die "no source tree beside $here"
fi
[ -n "$build" ] || build=$src/build-cuda
if [ "$list" = 0 ]; then
  build=$(cd "$build" 2>/dev/null && pwd) || die "no build tree $build: run install.sh first"
  [ -d "$build/bin" ] || die "$build has no bin/: run install.sh first"
fi
bin=$build/bin
tests=$build/tests
[ -n "$out" ] || out=$build/results
if [ "$list" = 0 ]; then
  mkdir -p "$out/logs" || die "cannot create $out"
  out=$(cd "$out" && pwd)
fi
logs=$out/logs

# The libraries install.sh unpacked, and the recordings.
[ -n "$prefix" ] || prefix=$(cat "$build/arsim-deps-prefix" 2>/dev/null || true)
if [ -n "$prefix" ] && [ "$list" = 0 ]; then
  [ -f "$prefix/env.sh" ] || die "$prefix/env.sh is missing: run install.sh (or pass --prefix)"
  # shellcheck disable=SC1091
  . "$prefix/env.sh"
fi
if [ -z "${ARSIM_DATA_DIR:-}" ]; then
  ARSIM_DATA_DIR=$(sed -n 's/^ARSIM_DATA_DIR:[A-Z]*=//p' "$build/CMakeCache.txt" 2>/dev/null || true)
  [ -d "${ARSIM_DATA_DIR:-/nonexistent}" ] || { [ -d "$src/../recordings" ] && ARSIM_DATA_DIR=$(cd "$src/../recordings" && pwd); }
fi
export ARSIM_DATA_DIR
data=$ARSIM_DATA_DIR

# step NAME DEFAULT_LIMIT COMMAND...: runs COMMAND in $src under its limit, output
# in $logs/NAME.log; its name, rc and seconds go into the summary.
names=()
rcs=()
secs=()
status=0
limit_of() { echo "${step_timeout[$1]:-${all_timeout:-$2}}"; }
step() {
  local name=$1 limit t0=$SECONDS rc prog a
  limit=$(limit_of "$1" "$2")
  shift 2
  if [ "$list" = 1 ]; then
    printf '  %-32s %5s s\n' "$name" "$limit"
    return
  fi
  prog=""
  for a in "$@"; do
    case $a in env|*=*) ;; *) prog=$a; break ;; esac
  done
  if [ "${prog#*/}" != "$prog" ] && [ ! -x "$prog" ]; then
    echo "bench: $name skipped ($prog is not built)"
    names+=("$name"); rcs+=(skip); secs+=(0)
    return
  fi
  echo "bench: $name (limit $limit s)"
  (cd "$src" && timeout --kill-after=15 "$limit" "$@") >"$logs/$name.log" 2>&1
  rc=$?
  names+=("$name"); rcs+=("$rc"); secs+=($((SECONDS - t0)))
  [ "$rc" = 0 ] || status=1
  case $rc in
    0) echo "bench: $name ok in $((SECONDS - t0)) s" ;;
    124|137) echo "bench: $name TIMED OUT after $limit s (rc $rc; see logs/$name.log)" ;;
    *) echo "bench: $name FAILED rc $rc in $((SECONDS - t0)) s (see logs/$name.log)" ;;
  esac
}
show() { [ "$list" = 1 ] || cat "$@" 2>/dev/null; }
show_grep() { [ "$list" = 1 ] || grep -E "$1" "$logs/$2.log" 2>/dev/null; }
gtest_lines='^\[  (PASSED|FAILED) |^\[  FAILED  \]|^\[  SKIPPED \]'

if [ "$list" = 1 ]; then
  echo "steps of ${groups[*]} (default limits):"
else
  exec > >(tee "$out/bench.txt") 2>&1
  echo "bench: $(date -u +%Y-%m-%dT%H:%M:%SZ), source $(cat "$src/COMMIT" 2>/dev/null || git -C "$src" rev-parse HEAD 2>/dev/null || echo unknown)"
  echo "bench: build $build, results $out, recordings ${data:-none}"
  if command -v nvidia-smi >/dev/null; then
    nvidia-smi --query-gpu=name,driver_version,memory.total,compute_cap --format=csv,noheader | tee "$out/gpu.txt"
  else
    echo "bench: no nvidia-smi: is this a GPU host?" | tee "$out/gpu.txt"
  fi
fi

if want fusion; then
  step fusion_synthetic 120 "$bin/arsim-bench-fusion" --source synthetic:room --frames 100 \
    --volume-size 4.096 --voxel-sizes 0.008,0.004 --icp-iterations "10,5,4" \
    --json "$out/fusion_synthetic.json" --markdown "$out/fusion_synthetic.md"
  if [ -d "$data/tum_fr2_desk_50" ] || [ "$list" = 1 ]; then
    step fusion_tum 90 "$bin/arsim-bench-fusion" --config deploy/configs/tum.json \
      --source "tum:$data/tum_fr2_desk_50" --frames 50 --volume-size 4.096 --voxel-sizes 0.008 \
      --icp-iterations "10,5,4" --json "$out/fusion_tum.json" --markdown "$out/fusion_tum.md"
    # What the raycast's brick skipping saves on real depth.
    [ "$list" = 1 ] || echo '{"depth_units_per_metre": 5200, "volume": {"skip_free_bricks": false}}' \
      >"$out/tum_no_brick_skip.json"
    step fusion_tum_no_brick_skip 90 "$bin/arsim-bench-fusion" --config "$out/tum_no_brick_skip.json" \
      --source "tum:$data/tum_fr2_desk_50" --frames 50 --volume-size 4.096 --voxel-sizes 0.008 \
      --icp-iterations "10,5,4" --json "$out/fusion_tum_no_brick_skip.json" --markdown "$out/fusion_tum_no_brick_skip.md"
  else
    echo "bench: no ${data:-recordings}/tum_fr2_desk_50: the TUM fusion steps are left out"
  fi
  show "$out"/fusion_synthetic.md "$out"/fusion_tum.md "$out"/fusion_tum_no_brick_skip.md
fi

if want solver; then
  step bench_solver 180 "$bin/arsim-bench-solver" --workloads --scaling --max-particles 1000000 \
    --json "$out/bench_solver.json"
  show "$logs/bench_solver.log"
  step bench_sweep 120 "$bin/arsim-bench-solver" --sweep --json "$out/bench_sweep.json"
  show "$logs/bench_sweep.log"
  step validate 180 "$bin/arsim-validate" --group validation --group stability
  show_grep "^(ok|FAIL)|<--" validate
  step validate_fused 240 "$bin/arsim-validate" --group fused
  show_grep "^(ok|FAIL)|<--" validate_fused
  for t in test_solver_unit test_solver_validation test_solver_stability; do
    step "$t" 300 "$tests/$t"
    show_grep "$gtest_lines" "$t"
  done
  # Four kernels, each under ncu's own 45 s limit in bandwidth.sh.
  step bandwidth 240 "$here/bandwidth.sh" --build "$build" --out "$out" 1000000
  show "$out/bandwidth.md"
fi

if want render; then
  # The compositing renderer on the NVIDIA driver's OpenGL through EGL.
  step bench_render 120 "$bin/arsim-bench-render" --frames 100 --json "$out/bench_render.json"
  show "$logs/bench_render.log"
  # The driver can run the GL calls on a thread of its own: what that does to the CPU's part of a frame.
  step bench_render_threaded 120 env __GL_THREADED_OPTIMIZATIONS=1 "$bin/arsim-bench-render" --frames 100 \
    --json "$out/bench_render_threaded.json"
  show "$logs/bench_render_threaded.log"
  step bench_render_nvenc 60 "$bin/arsim-bench-render" --frames 20 --encoder h264_nvenc
  show_grep "." bench_render_nvenc | tail -4
  step test_render 120 "$tests/test_render"
  show_grep "$gtest_lines|renderer" test_render
  # The encoder and MP4 writer on the bundle's FFmpeg subset.
  step test_video 120 "$tests/test_video"
  show_grep "$gtest_lines" test_video
  # The whole server with video on the synthetic room: a fluid poured, then
  # solids and cloth dropped; the pour also with each picture encoded in the
  # frame it is drawn (a file's default is a frame behind).
  for run in desk_pour:auto desk_drop:auto desk_pour:off; do
    scene=${run%%:*}
    read_behind=${run#*:}
    name=server_$scene
    [ "$read_behind" = auto ] || name=${name}_read_behind_$read_behind
    step "$name" 150 "$bin/arsim-server" --source synthetic:room --initial-pose groundtruth \
      --scene "deploy/scenes/$scene.json" --no-stream --frames 200 --video-read-behind "$read_behind" \
      --video "$out/$name.mp4"
    show_grep "^(render|encode|video|solver |solver:|track|integrate|raycast)" "$name"
  done
fi

if want stream; then
  # The stream's bytes and loopback latency.
  step bench_stream 90 "$bin/arsim-bench-stream" --frames 60 --json "$out/bench_stream.json"
  show "$logs/bench_stream.log"
fi

if want tests; then
  if [ -f "$build/CTestTestfile.cmake" ] || [ "$list" = 1 ]; then
    # The solver's validation and stability tests already ran as steps of this run.
    exclude=()
    want solver && exclude=(-E "SolverValidation|SolverStability")
    step ctest 900 ctest --test-dir "$build" --output-on-failure --timeout 300 -L "unit|validation|stability" \
      "${exclude[@]}"
    show_grep "tests passed|tests failed|\(Failed\)|\(Timeout\)|\*\*\*" ctest
  else
    echo "bench: ctest skipped: $build is not a CMake build tree (prebuilt binaries only)"
    names+=(ctest); rcs+=(skip); secs+=(0)
  fi
fi

if want kernels; then
  # --benchmark_min_time as a plain number of seconds: Debian 12's Google
  # Benchmark (1.7.1) ignores "0.2s" with a warning.
  step bench_kernels 180 "$bin/arsim-bench-kernels" --benchmark_min_time=0.2 \
    --benchmark_out="$out/bench_kernels.json" --benchmark_out_format=json
  show_grep "." bench_kernels | tail -12
fi

if want accuracy; then
  # deploy/bench.sh writes its JSON and Markdown into its own folder of results.
  step accuracy 1200 "$src/deploy/bench.sh" "$build" "$out/accuracy"
  show "$out"/accuracy/*.md
fi

[ "$list" = 1 ] && exit 0
{
  echo "| step | rc | seconds |"
  echo "|---|---|---|"
  for i in "${!names[@]}"; do
    echo "| ${names[$i]} | ${rcs[$i]} | ${secs[$i]} |"
  done
} >"$out/summary.md"
echo
echo "bench: summary (rc 0 ok, 124/137 timed out, skip: not built or no data)"
cat "$out/summary.md"
echo "bench: results in $out (logs/ holds each step's output)"
exit $status
