#pragma once
// H.264 for the composited frames through FFmpeg's libavcodec: libx264 with
// preset ultrafast and tune zerolatency, no B-frames (every packet leaves as
// soon as its picture is in) and a short GOP, or h264_nvenc where the driver
// offers one (the H100 has no hardware encoder). Packets come out as an
// Annex B byte stream, every keyframe carrying its SPS and PPS, so that a
// viewer can start decoding at any keyframe.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace arsim::video {

struct EncoderSettings {
  std::string encoder = "auto";  // auto (h264_nvenc if it opens, else libx264), libx264 or h264_nvenc
  int gop = 30;                  // pictures between keyframes
  int crf = 23;                  // libx264's constant rate factor (nvenc: its cq)
  double fps = 30.0;             // nominal rate, for the rate control
};

struct EncodedPacket {
  std::vector<uint8_t> data;  // Annex B
  bool keyframe = false;
  int64_t pts = 0;            // in 1/90000 s from the first picture
  double time_s = 0;          // the picture's own time (the source's)
};

class H264Encoder {
 public:
  static constexpr int kTimeBase = 90000;  // ticks per second of pts
  // Throws std::runtime_error naming the encoder and FFmpeg's reason when
  // none opens (odd sizes are refused: 4:2:0 needs even ones).
  H264Encoder(int width, int height, EncoderSettings settings = {});
  ~H264Encoder();
  H264Encoder(const H264Encoder&) = delete;
  H264Encoder& operator=(const H264Encoder&) = delete;

  // One picture, RGB with the top row first, at time_s seconds (the
  // source's clock); force_keyframe starts a new GOP with it. Returns the
  // packets ready (one per picture: no B-frames, no lookahead).
  std::vector<EncodedPacket> encode(const uint8_t* rgb, double time_s, bool force_keyframe = false);
  // The packets still inside the encoder, at the end.
  std::vector<EncodedPacket> flush();

  const std::string& name() const { return name_; }  // the encoder that opened
  int width() const { return width_; }
  int height() const { return height_; }
  int64_t pictures() const { return pictures_; }

 private:
  std::vector<EncodedPacket> drain();
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::string name_;
  int width_, height_;
  int64_t pictures_ = 0;
};

// True when an Annex B packet holds a NAL unit of this type (7 SPS, 8 PPS, 5 IDR slice).
bool has_nal_unit(const std::vector<uint8_t>& annexb, int type);
// The SPS and PPS NAL units of a packet (with their start codes), or empty.
std::vector<uint8_t> parameter_sets(const std::vector<uint8_t>& annexb);

}  // namespace arsim::video
