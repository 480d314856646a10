#!/usr/bin/env bash
# Makes, on a connected Debian 12 machine, one bundle from which an offline
# (air-gapped) GPU host that has nvcc, CMake and ninja but no package manager
# and no network builds and runs arsim's CUDA backend (install.sh there, then
# bench.sh). The bundle is a directory (default offline-bundle/ at the
# repository root, git-ignored), and with --tar also BUNDLE.tar.gz beside it:
#
#   debs/        the Debian 12 .deb files of the build's libraries and headers
#                (apt-get download; install.sh unpacks them with dpkg -x into a
#                prefix, never into /)
#   ffmpeg/      the part of FFmpeg arsim's video uses (libx264 and h264_nvenc
#                encoders, H.264 decoder and parser, MP4 muxer, MOV demuxer,
#                swscale), built here from Debian's own FFmpeg source
#   src/         git archive of HEAD (or --rev REV), and src/COMMIT
#   recordings/  with --recordings NAME...: folders of $ARSIM_DATA_DIR
#   binaries/    with --with-binaries: CUDA programs and tests built here (nvcc
#                compiles without a GPU), for a host without a compiler
#   install.sh, bench.sh, bandwidth.sh, README.md   this folder's scripts
#   MANIFEST     what is in it, with versions and sizes; SHA256SUMS of every file
#
# Why an FFmpeg subset and not Debian's binary FFmpeg: Debian's libavcodec and
# libavformat pull about 60 MB of codec dependencies (VA-API, VDPAU, OpenCL,
# X11, dozens of codec libraries ...) that would then sit on the offline host's
# library path beside its GPU driver's own libraries. The subset links only
# libx264 (its .deb is in debs/) and loads NVENC from the driver at run time;
# it is about 5 MB. It is for the GPU host only: never put ffmpeg/ on this
# machine's library path (Debian's own ffmpeg/ffprobe need the codecs it leaves
# out).
#
# The FFmpeg source comes through the package manager, from this machine's own
# apt sources (no host name is written here): deb-src entries are derived from
# /etc/apt/sources.list, /etc/apt/sources.list.d/*.list and *.sources into a
# private, temporary apt configuration, so the system's apt state is not
# changed. What is checked:
#   - apt-get update verifies the Release file's signature against the keyring
#     each entry names (Signed-By, or apt's trusted keys), and apt-get source
#     verifies each downloaded file (.dsc, .orig.tar.*, .debian.tar.*) against
#     the SHA256 listed in that signed Sources index; a mismatch is an error.
#   - dpkg-source -x then checks every file against the checksums the .dsc lists
#     (--require-strong-checksums: a SHA256 must be there), and refuses to unpack
#     on a mismatch.
#   - FFmpeg's release signature of the upstream tarball (.orig.tar.xz.asc) is
#     checked with gpgv against the key in Debian's debian/upstream/signing-key.asc
#     (where gpg and gpgv are installed; a bad signature is fatal).
#   - The .dsc's own OpenPGP signature (the uploader's) is checked by dpkg-source
#     only where a keyring of Debian developers is installed (debian-keyring);
#     then it is required (--require-valid-signature). Without it dpkg-source
#     warns that it cannot verify the signature, and the chain of trust is the
#     archive's signed Sources index above.
# The .deb files are verified by apt-get download against the signed Packages
# index, and those already in debs/ again against the same SHA256 before reuse.
#
# Usage: deploy/offline/bundle.sh [--out DIR] [--tar] [--rev REV]
#          [--recordings NAME...] [--with-binaries] [--targets "T1 T2 ..."]
#          [--cuda-arch ARCH] [--build-dir DIR]
#   --out DIR          the bundle directory (default: offline-bundle at the repository root)
#   --tar              also write DIR.tar.gz and DIR.tar.gz.sha256
#   --rev REV          the commit src/ holds (default HEAD; the working tree's
#                      uncommitted changes are never in it)
#   --recordings N...  copy these folders of $ARSIM_DATA_DIR (default: the
#                      folder build/'s CMake cache names) into recordings/
#   --with-binaries    build the CUDA backend of src/ here and put its programs
#                      (BUILD/bin) and tests (BUILD/tests) into binaries/
#   --targets "..."    only these CMake targets for --with-binaries (default: all)
#   --cuda-arch ARCH   CMAKE_CUDA_ARCHITECTURES for --with-binaries (default 90-real)
#   --build-dir DIR    the build directory for --with-binaries (default build-cuda at
#                      the repository root, configured from the bundle's src/)
# Reruns are cheap: a .deb already there with the right checksum is kept, the
# FFmpeg build is skipped when ffmpeg/ holds the same version and configure
# flags, src/ is kept when it holds the same commit.
# Needs: apt-get, dpkg-dev, git; for the FFmpeg build nasm, libx264-dev,
# libffmpeg-nvenc-dev, pkg-config and a C compiler, installed with apt-get when
# missing (as root or with sudo).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
repo=$(cd "$here/../.." && pwd)

die() { echo "bundle: $*" >&2; exit 2; }
log() { echo "bundle: $*"; }

bundle=$repo/offline-bundle
tar_too=0
rev=HEAD
recordings=()
with_binaries=0
targets=""
cuda_arch=90-real
build_dir=$repo/build-cuda
while [ $# -gt 0 ]; do
  case $1 in
    --out) bundle=$2; shift 2 ;;
    --tar) tar_too=1; shift ;;
    --rev) rev=$2; shift 2 ;;
    --recordings)
      shift
      while [ $# -gt 0 ] && [ "${1#--}" = "$1" ]; do recordings+=("$1"); shift; done
      [ ${#recordings[@]} -gt 0 ] || die "--recordings needs at least one folder name"
      ;;
    --with-binaries) with_binaries=1; shift ;;
    --targets) targets=$2; shift 2 ;;
    --cuda-arch) cuda_arch=$2; shift 2 ;;
    --build-dir) build_dir=$2; shift 2 ;;
    -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
    *) die "unknown argument '$1' (see --help)" ;;
  esac
done
mkdir -p "$bundle"
bundle=$(cd "$bundle" && pwd)
[ "$bundle" != / ] || die "the bundle cannot be /"

# The recordings' folder: the environment's, else the one the build's CMake
# cache holds (its default is set in the top CMakeLists.txt).
data_dir=${ARSIM_DATA_DIR:-$(sed -n 's/^ARSIM_DATA_DIR:[A-Z]*=//p' "$repo/build/CMakeCache.txt" 2>/dev/null || true)}

# The .deb files are Debian 12's: they must come from the same release.
# shellcheck disable=SC1091
os_id=$(. /etc/os-release && echo "${ID:-}:${VERSION_ID:-}")
[ "$os_id" = debian:12 ] || die "this is $os_id, not Debian 12: the bundle's packages must be Debian 12's"
command -v apt-get >/dev/null || die "no apt-get"
command -v git >/dev/null || die "no git"

sudo=""
if [ "$(id -u)" -ne 0 ]; then
  command -v sudo >/dev/null || die "not root and no sudo: cannot install build tools"
  sudo=sudo
fi
apt_install() {
  log "installing $*"
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "$@" >/dev/null || {
    $sudo apt-get update -qq && DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "$@" >/dev/null
  }
}

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
chmod 755 "$work"  # apt's downloads run as the _apt user, which must reach its folders

# ---------------------------------------------------------------- debs/
# What a CUDA build of arsim needs that a bare GPU host lacks (not the whole
# dependency closure: the host has glibc, libstdc++, libgomp and the CUDA toolkit).
packages=(
  libeigen3-dev libcli11-dev nlohmann-json3-dev
  libspdlog-dev libspdlog1.10 libfmt-dev libfmt9
  libpng-dev libpng16-16 zlib1g-dev
  libturbojpeg0-dev libturbojpeg0
  libfreenect-dev libfreenect0.5 libusb-1.0-0
  libgtest-dev libgmock-dev libbenchmark-dev libbenchmark1debian
  libprotobuf-dev libprotobuf32 protobuf-compiler libprotoc32
  libzmq3-dev libzmq5 cppzmq-dev libsodium23 libpgm-5.3-0 libnorm1
  liblz4-dev liblz4-1 libzstd-dev libzstd1
  # The compositing renderer: libepoxy over libglvnd's EGL and OpenGL, which
  # dispatch to the NVIDIA driver's EGL there (headless, no X server).
  libepoxy0 libepoxy-dev libegl1 libegl-dev libglvnd0 libopengl0 libgl1 libglx0 libgl-dev
  libx11-6 libxcb1 libxau6 libxdmcp6 libbsd0 libmd0
  # The H.264 encoder under the FFmpeg subset of ffmpeg/.
  libx264-164
)
mkdir -p "$bundle/debs"
# The candidate of each package: file name, size and SHA256 from the signed index.
if ! apt-get download --print-uris "${packages[@]}" >"$work/debs.txt" 2>"$work/debs.err"; then
  $sudo apt-get update -qq
  apt-get download --print-uris "${packages[@]}" >"$work/debs.txt" 2>"$work/debs.err" || {
    cat "$work/debs.err" >&2
    die "apt-get cannot find every package"
  }
fi
[ "$(wc -l <"$work/debs.txt")" -eq ${#packages[@]} ] || die "apt-get listed $(wc -l <"$work/debs.txt") files for ${#packages[@]} packages"
missing=()
declare -A wanted=()
while read -r _uri file _size hash; do
  wanted[$file]=${hash#SHA256:}
done <"$work/debs.txt"
for p in "${packages[@]}"; do
  file=$(awk -v p="$p" '{ split($2, a, "_"); if (a[1] == p) print $2 }' "$work/debs.txt")
  [ -n "$file" ] || die "no candidate for $p"
  if [ -f "$bundle/debs/$file" ] && echo "${wanted[$file]}  $bundle/debs/$file" | sha256sum -c --quiet - >/dev/null 2>&1; then
    continue
  fi
  rm -f "$bundle/debs/$file"
  missing+=("$p")
done
# Other versions of the same packages, or packages no longer listed.
for f in "$bundle"/debs/*.deb; do
  [ -e "$f" ] || continue
  [ -n "${wanted[$(basename "$f")]:-}" ] || { log "removing stale $(basename "$f")"; rm -f "$f"; }
done
if [ ${#missing[@]} -gt 0 ]; then
  log "downloading ${#missing[@]} .deb files"
  mkdir -p "$work/debs"
  [ "$(id -u)" -eq 0 ] && id _apt >/dev/null 2>&1 && chown _apt "$work/debs"
  (cd "$work/debs" && apt-get download -qq "${missing[@]}")
  mv "$work"/debs/*.deb "$bundle/debs/"
fi
for file in "${!wanted[@]}"; do
  echo "${wanted[$file]}  $bundle/debs/$file"
done | sha256sum -c --quiet - || die "a .deb in debs/ does not match its index's SHA256"
log "debs: ${#packages[@]} packages, $(du -sh "$bundle/debs" | cut -f1)"

# ---------------------------------------------------------------- ffmpeg/
# shellcheck disable=SC2054  # the commas are configure's own lists
ffmpeg_flags=(
  --prefix=/usr --libdir=/usr/lib/x86_64-linux-gnu --shlibdir=/usr/lib/x86_64-linux-gnu
  --incdir=/usr/include/x86_64-linux-gnu --enable-shared --disable-static --disable-programs --disable-doc
  --disable-autodetect --enable-pthreads --enable-gpl --disable-everything --enable-libx264
  --enable-ffnvcodec --enable-nvenc --enable-encoder=libx264,h264_nvenc --enable-decoder=h264
  --enable-parser=h264 --enable-muxer=mp4 --enable-demuxer=mov
  --enable-protocol=file --enable-bsf=h264_mp4toannexb,extract_extradata
  --disable-avdevice --disable-avfilter --disable-postproc
)
# The version the project builds against here: the installed libavcodec-dev's
# source version, else the candidate's.
src_pkg=$(dpkg-query -W -f='${source:Package}' libavcodec-dev 2>/dev/null || true)
src_ver=$(dpkg-query -W -f='${source:Version}' libavcodec-dev 2>/dev/null || true)
if [ -z "$src_ver" ]; then
  src_pkg=ffmpeg
  src_ver=$(apt-cache policy libavcodec-dev | awk '/Candidate:/ { print $2 }')
  if [ -z "$src_ver" ] || [ "$src_ver" = "(none)" ]; then die "no libavcodec-dev version known to apt"; fi
  log "libavcodec-dev is not installed: using the candidate's version $src_ver"
fi
if [ -f "$bundle/ffmpeg/VERSION" ] && [ "$(cat "$bundle/ffmpeg/VERSION")" = "$src_ver" ] &&
  [ "$(cat "$bundle/ffmpeg/CONFIGURE" 2>/dev/null)" = "${ffmpeg_flags[*]}" ]; then
  log "ffmpeg: already holds FFmpeg $src_ver (Debian source), same configure flags"
else
  need=()
  command -v nasm >/dev/null || need+=(nasm)
  command -v pkg-config >/dev/null || need+=(pkg-config)
  command -v dpkg-source >/dev/null || need+=(dpkg-dev)
  { command -v cc >/dev/null && command -v make >/dev/null; } || need+=(build-essential)
  dpkg-query -W -f='${Status}' libx264-dev 2>/dev/null | grep -q "ok installed" || need+=(libx264-dev)
  # NVENC's headers (the driver's encoder is loaded at run time where it exists).
  dpkg-query -W -f='${Status}' libffmpeg-nvenc-dev 2>/dev/null | grep -q "ok installed" || need+=(libffmpeg-nvenc-dev)
  [ ${#need[@]} -eq 0 ] || apt_install "${need[@]}"

  # A private apt configuration with a deb-src entry for each of this machine's
  # own deb entries; only its folders under $work are written.
  apt_dir=$work/apt
  mkdir -p "$apt_dir/sources.list.d" "$apt_dir/lists/partial" "$apt_dir/cache/archives/partial"
  : >"$apt_dir/sources.list"
  for f in /etc/apt/sources.list.d/*.sources; do
    [ -f "$f" ] || continue
    # deb822 stanzas: keep those enabled with Types deb or deb-src, as deb-src,
    # with every other field (URIs, Suites, Components, Signed-By, inline keys).
    awk '
      function flush() {
        if (n && keep && !off) { print "Types: deb-src"; for (i = 1; i <= n; i++) print line[i]; print "" }
        n = 0; keep = 0; off = 0; skip = 0
      }
      /^#/ { next }
      /^[ \t]*$/ { flush(); next }
      /^[^ \t]/ {
        key = tolower($0); sub(/:.*/, "", key); value = $0; sub(/^[^:]*:[ \t]*/, "", value)
        skip = 0
        if (key == "types") { if (value ~ /(^|[ \t])deb(-src)?([ \t]|$)/) keep = 1; skip = 1; next }
        if (key == "enabled" && tolower(value) ~ /^no/) off = 1
      }
      /^[ \t]/ && skip { next }
      { line[++n] = $0 }
      END { flush() }
    ' "$f" >"$apt_dir/sources.list.d/$(basename "$f")"
  done
  for f in /etc/apt/sources.list /etc/apt/sources.list.d/*.list; do
    [ -f "$f" ] || continue
    sed -nE 's/^[[:space:]]*deb(-src)?([[:space:]]+)/deb-src\2/p' "$f"
  done | sort -u >"$apt_dir/sources.list.d/one-line.list"
  grep -qs . "$apt_dir"/sources.list.d/* || die "no deb entries in this machine's apt sources"
  cat >"$apt_dir/apt.conf" <<EOF
Dir::Etc::SourceList "$apt_dir/sources.list";
Dir::Etc::SourceParts "$apt_dir/sources.list.d";
Dir::State::Lists "$apt_dir/lists";
Dir::Cache "$apt_dir/cache";
Dir::Cache::pkgcache "";
Dir::Cache::srcpkgcache "";
#clear APT::Update::Post-Invoke-Success;
#clear APT::Update::Post-Invoke;
EOF
  [ "$(id -u)" -eq 0 ] && id _apt >/dev/null 2>&1 && chown -R _apt "$apt_dir/lists/partial" "$apt_dir/cache"
  log "apt-get update (deb-src of this machine's sources, private lists)"
  # A source without deb-src indexes only warns; the package must be found below.
  apt-get -c "$apt_dir/apt.conf" update -qq >"$work/update.log" 2>&1 || { grep -E "^(E|W):" "$work/update.log" >&2 || true; }
  mkdir -p "$work/source"
  [ "$(id -u)" -eq 0 ] && id _apt >/dev/null 2>&1 && chown _apt "$work/source"
  log "apt-get source $src_pkg=$src_ver"
  (cd "$work/source" && apt-get -c "$apt_dir/apt.conf" source -qq --download-only "$src_pkg=$src_ver") || {
    grep -E "^(E|W):" "$work/update.log" >&2 || true
    die "apt-get source $src_pkg=$src_ver failed (no deb-src for it in this machine's sources?)"
  }
  dsc=$(ls "$work/source"/*.dsc)
  verify=(--require-strong-checksums)
  [ -f /usr/share/keyrings/debian-keyring.gpg ] && verify+=(--require-valid-signature)
  # Checks each file against the .dsc's checksums and applies Debian's patches.
  dpkg-source "${verify[@]}" -x "$dsc" "$work/ffmpeg-src" >"$work/dpkg-source.log" 2>&1 || {
    cat "$work/dpkg-source.log" >&2
    die "dpkg-source refused $(basename "$dsc")"
  }
  grep -i "warning" "$work/dpkg-source.log" | sed 's/^/bundle: /' || true
  # FFmpeg's own release signature of the upstream tarball, against the key
  # Debian ships in debian/upstream/signing-key.asc (itself covered by the
  # checksums above); dpkg-source checks it only when building, so here.
  key=$work/ffmpeg-src/debian/upstream/signing-key.asc
  for asc in "$work"/source/*.orig.tar.*.asc; do
    [ -f "$asc" ] || continue
    if [ -f "$key" ] && command -v gpg >/dev/null && command -v gpgv >/dev/null; then
      mkdir -m 700 "$work/gnupg" 2>/dev/null || true
      GNUPGHOME=$work/gnupg gpg --dearmor <"$key" >"$work/upstream-key.gpg"
      GNUPGHOME=$work/gnupg gpgv --keyring "$work/upstream-key.gpg" "$asc" "${asc%.asc}" >"$work/gpgv.log" 2>&1 || {
        cat "$work/gpgv.log" >&2
        die "the upstream signature $(basename "$asc") does not verify"
      }
      log "upstream signature $(basename "$asc"): $(grep -o 'Good signature from.*' "$work/gpgv.log")"
    else
      log "note: upstream signature $(basename "$asc") not checked (needs gpg, gpgv and debian/upstream/signing-key.asc)"
    fi
  done
  log "building the FFmpeg subset of $src_pkg $src_ver (about 2 minutes on 2 cores)"
  (
    cd "$work/ffmpeg-src"
    ./configure "${ffmpeg_flags[@]}" >"$work/configure.log" 2>&1 || { tail -20 "$work/configure.log" >&2; exit 1; }
    make -j"$(nproc)" >"$work/make.log" 2>&1 || { tail -30 "$work/make.log" >&2; exit 1; }
    rm -rf "$bundle/ffmpeg"
    make install DESTDIR="$bundle/ffmpeg" >/dev/null
  ) || die "the FFmpeg build failed"
  rm -rf "$bundle/ffmpeg/usr/share"
  echo "$src_ver" >"$bundle/ffmpeg/VERSION"
  echo "${ffmpeg_flags[*]}" >"$bundle/ffmpeg/CONFIGURE"
  (cd "$work/source" && sha256sum ./*) >"$bundle/ffmpeg/SOURCE.sha256"
  log "ffmpeg: FFmpeg $src_ver subset, $(du -sh "$bundle/ffmpeg" | cut -f1)"
fi

# ---------------------------------------------------------------- src/
commit=$(git -C "$repo" rev-parse --verify "$rev^{commit}") || die "no commit '$rev'"
if [ "$(cat "$bundle/src/COMMIT" 2>/dev/null)" = "$commit" ]; then
  # (without the build tree an install.sh run in this bundle may have left)
  rm -rf "$bundle/src/build-cuda"
  log "src: already holds $commit"
else
  rm -rf "$bundle/src"
  mkdir -p "$bundle/src"
  git -C "$repo" archive "$commit" | tar -x -C "$bundle/src"
  echo "$commit" >"$bundle/src/COMMIT"
  log "src: $commit ($(du -sh "$bundle/src" | cut -f1))"
fi

# ---------------------------------------------------------------- recordings/
rm -rf "$bundle/recordings"
if [ ${#recordings[@]} -gt 0 ]; then
  mkdir -p "$bundle/recordings"
  for name in "${recordings[@]}"; do
    [ -n "$data_dir" ] || die "--recordings: set ARSIM_DATA_DIR to the folder of the recordings (or configure build/ first)"
    [ -d "$data_dir/$name" ] || die "recording $data_dir/$name not found (set ARSIM_DATA_DIR)"
    cp -a "$data_dir/$name" "$bundle/recordings/"
  done
  log "recordings: ${recordings[*]} ($(du -sh "$bundle/recordings" | cut -f1))"
fi

# ---------------------------------------------------------------- binaries/
rm -rf "$bundle/binaries"
if [ "$with_binaries" = 1 ]; then
  nvcc=$(command -v nvcc || echo /usr/local/cuda/bin/nvcc)
  [ -x "$nvcc" ] || die "--with-binaries needs nvcc (the CUDA toolkit; no GPU needed)"
  command -v cmake >/dev/null || die "--with-binaries needs cmake"
  command -v ninja >/dev/null || die "--with-binaries needs ninja"
  home=$(sed -n 's/^CMAKE_HOME_DIRECTORY:INTERNAL=//p' "$build_dir/CMakeCache.txt" 2>/dev/null || true)
  if [ -n "$home" ] && [ "$home" != "$bundle/src" ]; then
    die "$build_dir is configured for $home, not the bundle's src/: pass --build-dir DIR"
  fi
  log "building the CUDA backend of $commit in $build_dir (targets: ${targets:-all})"
  cmake -S "$bundle/src" -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE=Release -DARSIM_CUDA=ON \
    -DCMAKE_CUDA_COMPILER="$nvcc" -DCMAKE_CUDA_ARCHITECTURES="$cuda_arch" >"$work/cmake.log" 2>&1 || {
    tail -30 "$work/cmake.log" >&2
    die "configuring failed"
  }
  target_args=()
  for t in $targets; do target_args+=(--target "$t"); done
  cmake --build "$build_dir" -j"$(nproc)" "${target_args[@]}" || die "the build failed"
  mkdir -p "$bundle/binaries/bin" "$bundle/binaries/tests"
  for sub in bin tests; do
    [ -d "$build_dir/$sub" ] || continue
    find "$build_dir/$sub" -maxdepth 1 -type f -perm -u+x -exec cp -a {} "$bundle/binaries/$sub/" \;
  done
  [ -n "$(ls "$bundle/binaries/bin" "$bundle/binaries/tests")" ] || die "no programs in $build_dir/bin or $build_dir/tests"
  echo "$commit" >"$bundle/binaries/COMMIT"
  echo "$cuda_arch" >"$bundle/binaries/CUDA_ARCHITECTURES"
  "$nvcc" --version | tail -1 >"$bundle/binaries/NVCC"
  log "binaries: $(find "$bundle/binaries" -type f -perm -u+x | wc -l) programs ($(du -sh "$bundle/binaries" | cut -f1))"
fi

# ---------------------------------------------------------------- scripts, MANIFEST, SHA256SUMS
for f in install.sh bench.sh bandwidth.sh README.md; do
  cp "$here/$f" "$bundle/$f"
done
size() { du -sb "$1" | cut -f1; }
human() { du -sh "$1" | cut -f1; }
{
  echo "arsim offline bundle"
  echo "made      $(date -u +%Y-%m-%dT%H:%M:%SZ) on Debian $(cat /etc/debian_version), $(dpkg --print-architecture)"
  echo "src/      commit $commit ($(git -C "$repo" log -1 --format=%cs "$commit")), $(human "$bundle/src")"
  echo "ffmpeg/   FFmpeg subset from Debian source $src_pkg $(cat "$bundle/ffmpeg/VERSION"), $(human "$bundle/ffmpeg")"
  echo "          configure $(cat "$bundle/ffmpeg/CONFIGURE")"
  echo "debs/     $(find "$bundle/debs" -name "*.deb" | wc -l) packages, $(human "$bundle/debs")"
  for f in "$bundle"/debs/*.deb; do
    dpkg-deb -f "$f" Package Version | paste -sd' ' | awk -v s="$(size "$f")" '{ printf "            %-28s %-40s %9d bytes\n", $2, $4, s }'
  done
  if [ -d "$bundle/recordings" ]; then
    echo "recordings/ $(human "$bundle/recordings")"
    for d in "$bundle"/recordings/*/; do echo "            $(basename "$d") $(human "$d")"; done
  else
    echo "recordings/ none"
  fi
  if [ -d "$bundle/binaries" ]; then
    echo "binaries/ commit $(cat "$bundle/binaries/COMMIT"), CUDA architectures $cuda_arch, $(cat "$bundle/binaries/NVCC"), $(human "$bundle/binaries")"
    (cd "$bundle/binaries" && find bin tests -type f | sort | sed 's/^/            /')
  else
    echo "binaries/ none (install.sh builds on the GPU host)"
  fi
  echo "scripts   install.sh bench.sh bandwidth.sh README.md (from deploy/offline/ of the checkout that made the bundle)"
  echo "total     $(human "$bundle") ($(size "$bundle") bytes)"
} >"$bundle/MANIFEST"
(cd "$bundle" && find . -type f ! -name SHA256SUMS -print0 | sort -z | xargs -0 sha256sum) >"$work/SHA256SUMS"
mv "$work/SHA256SUMS" "$bundle/SHA256SUMS"
grep -v "^            " "$bundle/MANIFEST"
if [ "$tar_too" = 1 ]; then
  tar -C "$(dirname "$bundle")" -czf "$bundle.tar.gz" "$(basename "$bundle")"
  (cd "$(dirname "$bundle")" && sha256sum "$(basename "$bundle").tar.gz") >"$bundle.tar.gz.sha256"
  log "tarball: $bundle.tar.gz ($(human "$bundle.tar.gz")), sha256 in $bundle.tar.gz.sha256"
fi
log "done: $bundle"
