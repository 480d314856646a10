#include "media/h264_decoder.h"

extern "C" {
#include <libavcodec/avcodec.h>
#include <libswscale/swscale.h>
}

#include <cstring>
#include <stdexcept>

namespace arsim::video {

struct H264Decoder::Impl {
  AVCodecContext* ctx = nullptr;
  AVFrame* frame = nullptr;
  AVPacket* packet = nullptr;
  SwsContext* sws = nullptr;
  int sws_w = 0, sws_h = 0, sws_fmt = -1;
  ~Impl() {
    sws_freeContext(sws);
    av_packet_free(&packet);
    av_frame_free(&frame);
    avcodec_free_context(&ctx);
  }
};

H264Decoder::H264Decoder() : impl_(std::make_unique<Impl>()) {
  const AVCodec* codec = avcodec_find_decoder(AV_CODEC_ID_H264);
  if (!codec) throw std::runtime_error("H.264 decoder: this FFmpeg has none");
  Impl& s = *impl_;
  s.ctx = avcodec_alloc_context3(codec);
  s.ctx->flags |= AV_CODEC_FLAG_LOW_DELAY;
  s.ctx->flags2 |= AV_CODEC_FLAG2_FAST;
  s.ctx->thread_count = 1;  // frame threads would hold pictures back
  if (avcodec_open2(s.ctx, codec, nullptr) < 0) throw std::runtime_error("H.264 decoder: does not open");
  s.frame = av_frame_alloc();
  s.packet = av_packet_alloc();
}

H264Decoder::~H264Decoder() = default;

bool H264Decoder::decode(const std::string& annexb, bool keyframe, DecodedPicture& out) {
  Impl& s = *impl_;
  if (!keyframe && !have_keyframe_) {
    return false;
  }
  have_keyframe_ = true;
  if (av_new_packet(s.packet, int(annexb.size())) < 0) {
    return false;
  }
  std::memcpy(s.packet->data, annexb.data(), annexb.size());
  const int rc = avcodec_send_packet(s.ctx, s.packet);
  av_packet_unref(s.packet);
  if (rc < 0) {
    return false;
  }
  bool got = false;
  while (avcodec_receive_frame(s.ctx, s.frame) == 0) {
    const int w = s.frame->width, h = s.frame->height;
    if (!s.sws || s.sws_w != w || s.sws_h != h || s.sws_fmt != s.frame->format) {
      sws_freeContext(s.sws);
      s.sws = sws_getContext(w, h, AVPixelFormat(s.frame->format), w, h, AV_PIX_FMT_RGB24, SWS_BILINEAR, nullptr,
                             nullptr, nullptr);
      s.sws_w = w, s.sws_h = h, s.sws_fmt = s.frame->format;
    }
    out.width = w;
    out.height = h;
    out.rgb.resize(std::size_t(w) * std::size_t(h) * 3);
    uint8_t* dst[1] = {out.rgb.data()};
    const int stride[1] = {3 * w};
    sws_scale(s.sws, s.frame->data, s.frame->linesize, 0, h, dst, stride);
    ++decoded_;
    got = true;
  }
  return got;
}

}  // namespace arsim::video
