#!/usr/bin/env bash
# Builds, on this (Debian 12) machine, the part of FFmpeg arsim's video uses
# (libx264 and h264_nvenc encoders, H.264 decoder and parser, MP4 muxer and
# MOV demuxer, swscale) from Debian's own FFmpeg source, into .deps/ffmpeg, for the GPU
# machine. Debian's binary FFmpeg packages need a closure of 61 MB of .deb
# files (every codec Debian enables), which does not fit the device tool's
# 64 MiB carry beside the rest; this build is about 5 MB. libx264 itself
# travels as Debian's .deb (deploy/gpu-deps.sh), and deploy/gpu-run.sh copies
# .deps/ffmpeg into its prefix. The build takes under 2 minutes on 2 cores and
# is skipped when .deps/ffmpeg already holds this version.
# It is for the GPU machine only: arsim-server and test_video run on it
# here too (checked), but Debian's own ffmpeg/ffprobe do not (they need the
# codecs it leaves out), so never put it on this machine's library path.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD

version=$(dpkg-query -W -f='${Version}' libavcodec-dev 2>/dev/null || true)
if [ -z "$version" ]; then
  echo "gpu-ffmpeg: libavcodec-dev is not installed: run deploy/setup.sh first (the GPU build matches its version)" >&2
  exit 2
fi
upstream=${version#*:}
upstream=${upstream%%-*}
if [ -f .deps/ffmpeg/VERSION ] && [ "$(cat .deps/ffmpeg/VERSION)" = "$upstream" ]; then
  echo "gpu-ffmpeg: .deps/ffmpeg already holds FFmpeg $upstream"
  exit 0
fi
missing=()
command -v nasm >/dev/null || missing+=(nasm)
dpkg-query -W libx264-dev >/dev/null 2>&1 || missing+=(libx264-dev)
# NVENC's headers (the driver's encoder is loaded at run time where it exists).
dpkg-query -W libffmpeg-nvenc-dev >/dev/null 2>&1 || missing+=(libffmpeg-nvenc-dev)
if [ ${#missing[@]} -gt 0 ]; then
  apt-get install -y "${missing[@]}" >/dev/null || { apt-get update -qq && apt-get install -y "${missing[@]}" >/dev/null; }
fi

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
tarball="ffmpeg_${upstream}.orig.tar.xz"
url="http://deb.debian.org/debian/pool/main/f/ffmpeg/$tarball"
echo "gpu-ffmpeg: fetching $url"
wget -q -O "$work/$tarball" "$url" || { echo "gpu-ffmpeg: could not download $url" >&2; exit 1; }
tar -xf "$work/$tarball" -C "$work"
cd "$work/ffmpeg-$upstream"
# Same install layout as Debian's packages, so the prefix looks like theirs.
./configure --prefix=/usr --libdir=/usr/lib/x86_64-linux-gnu --shlibdir=/usr/lib/x86_64-linux-gnu \
  --incdir=/usr/include/x86_64-linux-gnu --enable-shared --disable-static --disable-programs --disable-doc \
  --disable-autodetect --enable-pthreads --enable-gpl --disable-everything --enable-libx264 \
  --enable-ffnvcodec --enable-nvenc --enable-encoder=libx264,h264_nvenc --enable-decoder=h264 \
  --enable-parser=h264 --enable-muxer=mp4 --enable-demuxer=mov \
  --enable-protocol=file --enable-bsf=h264_mp4toannexb,extract_extradata \
  --disable-avdevice --disable-avfilter --disable-postproc >"$work/configure.log" 2>&1 || {
  tail -20 "$work/configure.log"
  exit 1
}
make -j"$(nproc)" >"$work/make.log" 2>&1 || { tail -30 "$work/make.log"; exit 1; }
rm -rf "$root/.deps/ffmpeg"
make install DESTDIR="$root/.deps/ffmpeg" >/dev/null
rm -rf "$root/.deps/ffmpeg/usr/share"
echo "$upstream" >"$root/.deps/ffmpeg/VERSION"
echo "gpu-ffmpeg: FFmpeg $upstream in .deps/ffmpeg ($(du -sh "$root/.deps/ffmpeg" | cut -f1))"
