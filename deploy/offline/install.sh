#!/usr/bin/env bash
# Installs arsim from a bundle made by bundle.sh on an offline (air-gapped) GPU
# host: nvcc, CMake and ninja there, no package manager, no network.
#   1. checks the bundle's files against its SHA256SUMS
#   2. unpacks every .deb of debs/ with dpkg -x (or ar and tar where dpkg is
#      absent) into a prefix, never into /, and copies ffmpeg/ into it
#   3. writes PREFIX/env.sh, which exports CMAKE_PREFIX_PATH, CPATH, LIBRARY_PATH
#      and LD_LIBRARY_PATH (and ARSIM_DATA_DIR when the bundle has recordings):
#      `source PREFIX/env.sh` before running anything by hand
#   4. configures and builds the CUDA backend of src/ into src/build-cuda, or,
#      when the bundle holds binaries built for src/'s commit, puts them into
#      src/build-cuda/bin and src/build-cuda/tests and uses them if ldd finds
#      every library they need (building only if not)
# Nothing outside the prefix and src/build-cuda is written.
# Usage: install.sh [BUNDLE] [--prefix DIR] [--cuda-arch ARCH] [--targets "T1 T2 ..."]
#                   [--jobs N] [--no-build] [--no-verify]
#   BUNDLE           the unpacked bundle (default: the one this script is in)
#   --prefix DIR     where the libraries go (default /opt/arsim-deps when writable,
#                    else $HOME/.local/arsim-deps)
#   --cuda-arch A    CMAKE_CUDA_ARCHITECTURES (default 90-real: H100/H200; e.g. 80-real for A100)
#   --targets "..."  only these CMake targets (default: all)
#   --jobs N         parallel build jobs (default: all cores)
#   --no-build       stop after the prefix and env.sh (no CMake, no nvcc needed)
#   --no-verify      skip the SHA256SUMS check
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)

die() { echo "install: $*" >&2; exit 2; }
log() { echo "install: $*"; }

bundle=""
prefix=""
cuda_arch=90-real
targets=""
jobs=$(nproc 2>/dev/null || echo 4)
build=1
verify=1
while [ $# -gt 0 ]; do
  case $1 in
    --prefix) prefix=$2; shift 2 ;;
    --cuda-arch) cuda_arch=$2; shift 2 ;;
    --targets) targets=$2; shift 2 ;;
    --jobs) jobs=$2; shift 2 ;;
    --no-build) build=0; shift ;;
    --no-verify) verify=0; shift ;;
    -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
    -*) die "unknown option '$1' (see --help)" ;;
    *) [ -z "$bundle" ] || die "one bundle only"; bundle=$1; shift ;;
  esac
done

# The bundle: given, or the folder this script is in (a bundle's own copy), or
# three levels up (the copy in src/deploy/offline/).
if [ -z "$bundle" ]; then
  if [ -d "$here/debs" ] || [ -f "$here/MANIFEST" ]; then
    bundle=$here
  elif [ -d "$here/../../../debs" ]; then
    bundle=$(cd "$here/../../.." && pwd)
  else
    die "no bundle here: run this from an unpacked bundle, or give its path (install.sh BUNDLE)"
  fi
fi
[ -d "$bundle" ] || die "$bundle is not a directory"
bundle=$(cd "$bundle" && pwd)
[ -d "$bundle/debs" ] || die "$bundle has no debs/: not a bundle from bundle.sh (or an incomplete copy)"
ls "$bundle"/debs/*.deb >/dev/null 2>&1 || die "$bundle/debs holds no .deb files"
[ -d "$bundle/ffmpeg/usr" ] || die "$bundle has no ffmpeg/: rerun bundle.sh"
src=$bundle/src
[ -f "$src/CMakeLists.txt" ] || die "$bundle has no src/ with a CMakeLists.txt"

if [ "$verify" = 1 ]; then
  if [ -f "$bundle/SHA256SUMS" ]; then
    command -v sha256sum >/dev/null || die "no sha256sum to check the bundle (--no-verify skips the check)"
    log "checking $(wc -l <"$bundle/SHA256SUMS") files against SHA256SUMS"
    (cd "$bundle" && sha256sum -c --quiet SHA256SUMS) || die "the bundle does not match its SHA256SUMS (a damaged or changed copy)"
  else
    log "warning: no SHA256SUMS in the bundle, not checked"
  fi
fi

# ---------------------------------------------------------------- the prefix
if [ -z "$prefix" ]; then
  if [ -w /opt/arsim-deps ] || { [ ! -e /opt/arsim-deps ] && [ -w /opt ]; }; then
    prefix=/opt/arsim-deps
  else
    [ -n "${HOME:-}" ] || die "no HOME and /opt is not writable: pass --prefix DIR"
    prefix=$HOME/.local/arsim-deps
  fi
fi
case $prefix in /*) ;; *) prefix=$PWD/$prefix ;; esac
mkdir -p "$prefix" || die "cannot create $prefix: pass --prefix DIR"
prefix=$(cd "$prefix" && pwd -P)
[ "$prefix" != / ] || die "the prefix cannot be / (the bundle's packages never go into the system)"
case $prefix in /usr|/usr/local|/etc|/opt|"${HOME:-/nonexistent}") die "the prefix cannot be $prefix: pass a folder of its own" ;; esac
marker=$prefix/.arsim-offline-prefix
if [ -n "$(ls -A "$prefix")" ] && [ ! -f "$marker" ]; then
  die "$prefix is not empty and was not made by install.sh: pass an empty or new folder with --prefix"
fi
[ -w "$prefix" ] || die "$prefix is not writable: pass --prefix DIR"
# A prefix made by an earlier install: emptied, so no file of an older bundle stays.
touch "$marker"
find "${prefix:?}" -mindepth 1 -maxdepth 1 ! -name .arsim-offline-prefix -exec rm -rf {} +

log "unpacking $(find "$bundle/debs" -name "*.deb" | wc -l) packages into $prefix"
if command -v dpkg >/dev/null; then
  for f in "$bundle"/debs/*.deb; do dpkg -x "$f" "$prefix"; done
else
  # A .deb is an ar archive whose data.tar.* holds the files.
  command -v ar >/dev/null || die "neither dpkg nor ar (binutils) is here to unpack the .deb files"
  for f in "$bundle"/debs/*.deb; do
    member=$(ar t "$f" | grep '^data\.tar') || die "$f has no data.tar"
    case $member in
      *.xz) ar p "$f" "$member" | tar -xJ -C "$prefix" ;;
      *.zst) ar p "$f" "$member" | zstd -dc | tar -x -C "$prefix" ;;
      *.gz) ar p "$f" "$member" | tar -xz -C "$prefix" ;;
      *) ar p "$f" "$member" | tar -x -C "$prefix" ;;
    esac
  done
fi
# The FFmpeg subset built by bundle.sh (libavcodec, libavformat, libavutil, libswscale).
cp -a "$bundle/ffmpeg/usr/." "$prefix/usr/"
lib=$prefix/usr/lib/x86_64-linux-gnu

# What the build needs, found where it must be.
missing=()
for f in usr/include/eigen3/Eigen/Core usr/include/zmq.hpp usr/include/zmq.h usr/include/gtest/gtest.h \
  usr/include/benchmark/benchmark.h usr/include/google/protobuf/message.h usr/bin/protoc usr/include/epoxy/gl.h \
  usr/include/EGL/egl.h usr/include/turbojpeg.h usr/include/libfreenect.h \
  usr/include/x86_64-linux-gnu/libavcodec/avcodec.h \
  usr/lib/x86_64-linux-gnu/libavcodec.so usr/lib/x86_64-linux-gnu/libavformat.so \
  usr/lib/x86_64-linux-gnu/libswscale.so usr/lib/x86_64-linux-gnu/libx264.so.164 \
  usr/lib/x86_64-linux-gnu/libzmq.so usr/lib/x86_64-linux-gnu/libEGL.so usr/lib/x86_64-linux-gnu/libepoxy.so; do
  [ -e "$prefix/$f" ] || missing+=("$f")
done
[ ${#missing[@]} -eq 0 ] || die "the prefix lacks ${missing[*]}: the bundle is incomplete"
dangling=$(find "$prefix/usr/lib" -xtype l 2>/dev/null | sed "s|^$prefix/||")
[ -z "$dangling" ] || log "note: links in the prefix that point at nothing (libraries of packages not in the bundle):" "${dangling//$'\n'/ }"

# The CUDA toolkit's runtime (libcudart), for the programs' LD_LIBRARY_PATH.
nvcc=$(command -v nvcc || true)
[ -n "$nvcc" ] || { [ -x /usr/local/cuda/bin/nvcc ] && nvcc=/usr/local/cuda/bin/nvcc; } || true
cuda_lib=""
for d in ${nvcc:+"$(dirname "$nvcc")/../lib64"} /usr/local/cuda/lib64; do
  if [ -e "$d/libcudart.so" ] || ls "$d"/libcudart.so.* >/dev/null 2>&1; then cuda_lib=$(cd "$d" && pwd); break; fi
done

data=""
[ -d "$bundle/recordings" ] && data=$bundle/recordings
{
  echo "# Written by arsim's install.sh from the bundle $bundle."
  echo "# Source it (sh, bash or zsh) to build or run arsim with the bundle's libraries:"
  echo "#   . $prefix/env.sh"
  echo "ARSIM_DEPS_PREFIX='$prefix'"
  echo "export ARSIM_DEPS_PREFIX"
  # Each variable is prepended to once, however often the file is sourced.
  # (the CUDA runtime first, so that the prefix's libraries come before it).
  for v in "CMAKE_PREFIX_PATH $prefix/usr" "CPATH $prefix/usr/include" "LIBRARY_PATH $lib" \
    ${cuda_lib:+"LD_LIBRARY_PATH $cuda_lib"} "LD_LIBRARY_PATH $lib"; do
    # shellcheck disable=SC2086  # two words: the variable and its folder
    set -- $v
    echo "case \":\${$1:-}:\" in *\":$2:\"*) ;; *) $1=\"$2\${$1:+:\$$1}\"; export $1 ;; esac"
  done
  if [ -n "$data" ]; then
    echo "# The bundle's recordings, for the tests and benchmarks that read real data."
    echo ": \"\${ARSIM_DATA_DIR:=$data}\""
    echo "export ARSIM_DATA_DIR"
  fi
} >"$prefix/env.sh"
# shellcheck disable=SC1091
. "$prefix/env.sh"
mkdir -p "$src/build-cuda"
echo "$prefix" >"$src/build-cuda/arsim-deps-prefix"
log "libraries in $prefix ($(du -sh "$prefix" | cut -f1)); environment in $prefix/env.sh"
[ -n "$cuda_lib" ] || log "note: no CUDA runtime (libcudart) found under nvcc's folder or /usr/local/cuda: put its lib64 on LD_LIBRARY_PATH"
if [ "$build" = 0 ]; then
  log "--no-build: done"
  exit 0
fi

# ---------------------------------------------------------------- prebuilt binaries
commit=$(cat "$src/COMMIT" 2>/dev/null || echo unknown)
if [ -d "$bundle/binaries" ]; then
  if [ "$(cat "$bundle/binaries/COMMIT" 2>/dev/null)" != "$commit" ]; then
    log "the bundle's binaries are not for src/'s commit $commit: building instead"
  else
    arch_built=$(cat "$bundle/binaries/CUDA_ARCHITECTURES" 2>/dev/null || echo "?")
    cap=$(nvidia-smi --query-gpu=compute_cap --format=csv,noheader 2>/dev/null | head -1 | tr -d .)
    if [ -n "$cap" ] && [ "${arch_built%%[-;]*}" != "$cap" ]; then
      log "warning: the binaries are for CUDA architectures $arch_built, this GPU is sm_$cap"
    fi
    mkdir -p "$src/build-cuda/bin" "$src/build-cuda/tests"
    copied=()
    for f in "$bundle"/binaries/bin/* "$bundle"/binaries/tests/*; do
      [ -f "$f" ] || continue
      rel=${f#"$bundle/binaries/"}
      cp -a "$f" "$src/build-cuda/$rel"
      copied+=("$src/build-cuda/$rel")
    done
    notfound=$(for f in "${copied[@]}"; do ldd "$f" 2>&1 | grep "not found" || true; done | sort -u)
    if [ -z "$notfound" ]; then
      log "using the ${#copied[@]} binaries built for $commit (ldd finds every library); nothing to build"
      log "done: programs in $src/build-cuda/bin, tests in $src/build-cuda/tests"
      exit 0
    fi
    log "the prebuilt binaries lack libraries here, building instead:"
    printf '    %s\n' "$notfound"
    rm -f "${copied[@]}"
  fi
fi

# ---------------------------------------------------------------- the build
[ -n "$nvcc" ] || die "no nvcc: install the CUDA toolkit or put its bin/ on PATH (or bundle prebuilt binaries: bundle.sh --with-binaries)"
command -v cmake >/dev/null || die "no cmake (3.24 or newer) on PATH"
cmake_version=$(cmake --version | awk 'NR == 1 { print $3 }')
printf '%s\n3.24\n' "$cmake_version" | sort -V -C && [ "$cmake_version" != 3.24 ] &&
  die "cmake $cmake_version is too old: arsim needs 3.24 or newer"
command -v ninja >/dev/null || die "no ninja on PATH"
command -v c++ >/dev/null || command -v g++ >/dev/null || die "no C++ compiler (c++ or g++) on PATH"

logs=$src/build-cuda/install-logs
mkdir -p "$logs"
# A cache from another location of the bundle (moved or copied) cannot be reused.
home=$(sed -n 's/^CMAKE_HOME_DIRECTORY:INTERNAL=//p' "$src/build-cuda/CMakeCache.txt" 2>/dev/null || true)
if [ -n "$home" ] && [ "$home" != "$src" ]; then
  log "src/build-cuda was configured for $home: configuring afresh"
  rm -rf "$src/build-cuda/CMakeCache.txt" "$src/build-cuda/CMakeFiles"
fi
cmake_args=(-S "$src" -B "$src/build-cuda" -G Ninja -DCMAKE_BUILD_TYPE=Release -DARSIM_CUDA=ON
  -DCMAKE_CUDA_COMPILER="$nvcc" -DCMAKE_CUDA_ARCHITECTURES="$cuda_arch")
[ -n "$data" ] && cmake_args+=(-DARSIM_DATA_DIR="$data")
log "configuring $commit (CUDA architectures $cuda_arch; log in $logs/configure.log)"
cmake "${cmake_args[@]}" >"$logs/configure.log" 2>&1 || {
  tail -40 "$logs/configure.log" >&2
  die "configuring failed (see $logs/configure.log)"
}
grep -E "^-- arsim:" "$logs/configure.log" || true
target_args=()
for t in $targets; do target_args+=(--target "$t"); done
log "building with $jobs jobs (log in $logs/build.log)"
start=$SECONDS
cmake --build "$src/build-cuda" -j"$jobs" "${target_args[@]}" >"$logs/build.log" 2>&1 || {
  grep -E "error|Error" "$logs/build.log" | head -40 >&2
  die "the build failed (see $logs/build.log)"
}
log "built in $((SECONDS - start)) s: programs in $src/build-cuda/bin, tests in $src/build-cuda/tests"
