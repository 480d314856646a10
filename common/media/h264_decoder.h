#pragma once
// Decodes the stream's H.264 (Annex B packets, as H264Encoder makes them)
// into RGB pictures with libavcodec's low-delay flags: a picture comes out of
// the packet that carries it, not frames later.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace arsim::video {

struct DecodedPicture {
  int width = 0, height = 0;
  std::vector<uint8_t> rgb;  // top row first
};

class H264Decoder {
 public:
  H264Decoder();  // throws std::runtime_error when libavcodec has no H.264 decoder
  ~H264Decoder();
  H264Decoder(const H264Decoder&) = delete;
  H264Decoder& operator=(const H264Decoder&) = delete;

  // True with a picture; false while it waits for a keyframe (joined
  // mid-GOP), when the packet does not decode, or when the decoder holds its
  // first pictures back.
  bool decode(const std::string& annexb, bool keyframe, DecodedPicture& out);
  int64_t decoded() const { return decoded_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  bool have_keyframe_ = false;
  int64_t decoded_ = 0;
};

}  // namespace arsim::video
