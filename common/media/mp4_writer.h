#pragma once
// Writes H.264 packets into a fragmented MP4 (FFmpeg's libavformat with
// frag_keyframe+empty_moov+default_base_moof): the header goes first and
// every GOP is a self-contained fragment flushed to the file as it closes,
// so a server killed mid-run leaves a file that plays up to its last
// complete fragment.
#include <memory>
#include <string>

#include "media/h264_encoder.h"

namespace arsim::video {

class Mp4Writer {
 public:
  // Throws std::runtime_error naming the path when it cannot be created; the
  // header waits for the first keyframe (its parameter sets describe the
  // stream).
  Mp4Writer(std::string path, int width, int height);
  ~Mp4Writer();  // closes (writes the last fragment)
  Mp4Writer(const Mp4Writer&) = delete;
  Mp4Writer& operator=(const Mp4Writer&) = delete;

  // Throws std::runtime_error naming the file when it cannot be written.
  void write(const EncodedPacket& packet);
  void close();
  int64_t frames() const { return frames_; }
  const std::string& path() const { return path_; }

 private:
  void open(const EncodedPacket& first);
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::string path_;
  int width_, height_;
  int64_t frames_ = 0;
  int64_t last_pts_ = -1, last_duration_ = 0;
};

}  // namespace arsim::video
