#!/usr/bin/env bash
# Installs every Debian package arsim's build and tests need (Debian 12).
# Usage: deploy/setup.sh            (as root, or with sudo available)
set -euo pipefail

packages=(
  build-essential cmake ninja-build pkg-config
  libgtest-dev libgmock-dev libbenchmark-dev
  libeigen3-dev libcli11-dev libspdlog-dev libfmt-dev nlohmann-json3-dev
  libpng-dev libturbojpeg0-dev
  libfreenect-dev libfreenect-bin
  libprotobuf-dev protobuf-compiler libzmq3-dev cppzmq-dev liblz4-dev libzstd-dev
  python3-venv python3-pip
  libglfw3-dev libepoxy-dev libegl-dev libopengl-dev libegl-mesa0 libgl1-mesa-dri
  libavcodec-dev libavformat-dev libavutil-dev libswscale-dev ffmpeg
  xvfb xauth
  clang libclang-rt-14-dev libomp-dev  # the fuzz targets (deploy/fuzz.sh)
)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "setup: all ${#packages[@]} packages already installed"
  exit 0
fi

sudo=""
[ "$(id -u)" -ne 0 ] && sudo="sudo"
echo "setup: installing ${missing[*]}"
$sudo apt-get update -qq
DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
