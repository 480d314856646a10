#!/usr/bin/env bash
# Gathers, on this (Debian 12) machine, the .deb files a CUDA build of arsim
# needs on a bare GPU machine that has nvcc, CMake and ninja but no package
# manager and no network. They land in .deps/debs (git-ignored); carry that
# folder to the GPU machine, where deploy/gpu-run.sh unpacks them into a
# prefix with dpkg -x (never into /).
set -euo pipefail
cd "$(dirname "$0")/.."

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
  # The H.264 encoder under the FFmpeg that deploy/gpu-ffmpeg.sh builds.
  libx264-164
)

mkdir -p .deps/debs
cd .deps/debs
missing=()
for p in "${packages[@]}"; do
  ls "${p}"_*.deb >/dev/null 2>&1 || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  apt-get download "${missing[@]}" || { apt-get update -qq && apt-get download "${missing[@]}"; }
fi
echo "gpu-deps: $(ls *.deb | wc -l) packages, $(du -sh . | cut -f1) in .deps/debs"
