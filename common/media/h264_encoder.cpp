#include "media/av_error.h"
#include "media/h264_encoder.h"

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavutil/imgutils.h>
#include <libavutil/opt.h>
#include <libswscale/swscale.h>
}

#include <cmath>
#include <deque>
#include <stdexcept>

namespace arsim::video {
namespace {

// Calls f(type, begin, end) for every NAL unit of an Annex B buffer (begin
// at its start code).
template <class F>
void for_each_nal(const std::vector<uint8_t>& b, F f) {
  std::vector<std::size_t> starts;
  for (std::size_t i = 0; i + 3 <= b.size(); ++i)
    if (b[i] == 0 && b[i + 1] == 0 && b[i + 2] == 1) {
      starts.push_back(i > 0 && b[i - 1] == 0 ? i - 1 : i);
      i += 2;
    }
  for (std::size_t k = 0; k < starts.size(); ++k) {
    const std::size_t begin = starts[k], end = k + 1 < starts.size() ? starts[k + 1] : b.size();
    const std::size_t header = begin + (b[begin + 2] == 1 ? 3 : 4);
    if (header < end) f(b[header] & 0x1f, begin, end);
  }
}

}  // namespace

bool has_nal_unit(const std::vector<uint8_t>& annexb, int type) {
  bool found = false;
  for_each_nal(annexb, [&](int t, std::size_t, std::size_t) { found = found || t == type; });
  return found;
}

std::vector<uint8_t> parameter_sets(const std::vector<uint8_t>& annexb) {
  std::vector<uint8_t> out;
  for_each_nal(annexb, [&](int t, std::size_t begin, std::size_t end) {
    if (t == 7 || t == 8) out.insert(out.end(), annexb.begin() + std::ptrdiff_t(begin), annexb.begin() + std::ptrdiff_t(end));
  });
  return out;
}

struct H264Encoder::Impl {
  AVCodecContext* ctx = nullptr;
  AVFrame* frame = nullptr;
  AVPacket* packet = nullptr;
  SwsContext* sws = nullptr;
  double first_time = 0;
  int64_t last_pts = -1;
  std::vector<uint8_t> parameter_sets;  // the encoder's SPS/PPS, put in front of keyframes that lack them
  std::deque<double> pending_times;     // source times of pictures in the encoder, oldest first
  ~Impl() {
    sws_freeContext(sws);
    av_packet_free(&packet);
    av_frame_free(&frame);
    avcodec_free_context(&ctx);
  }
};

namespace {

// Opens one encoder; returns null with the reason in `why` when it will not.
AVCodecContext* open_encoder(const std::string& name, int w, int h, const EncoderSettings& s, std::string& why) {
  const AVCodec* codec = avcodec_find_encoder_by_name(name.c_str());
  if (!codec) {
    why = name + " is not in this FFmpeg";
    return nullptr;
  }
  AVCodecContext* c = avcodec_alloc_context3(codec);
  c->width = w;
  c->height = h;
  c->pix_fmt = AV_PIX_FMT_YUV420P;
  c->time_base = AVRational{1, H264Encoder::kTimeBase};
  c->framerate = av_d2q(s.fps, 1000);
  c->gop_size = s.gop;
  c->max_b_frames = 0;
  c->thread_count = 0;  // as many as the encoder likes
  AVDictionary* opts = nullptr;
  if (name == "libx264") {
    av_dict_set(&opts, "preset", "ultrafast", 0);
    av_dict_set(&opts, "tune", "zerolatency", 0);
    av_dict_set_int(&opts, "crf", s.crf, 0);
    av_dict_set(&opts, "forced-idr", "1", 0);  // a requested keyframe is an IDR a viewer can start at
  } else {
    av_dict_set(&opts, "preset", "p1", 0);
    av_dict_set(&opts, "tune", "ull", 0);
    av_dict_set(&opts, "zerolatency", "1", 0);
    av_dict_set(&opts, "forced-idr", "1", 0);
    av_dict_set_int(&opts, "cq", s.crf, 0);
  }
  const int rc = avcodec_open2(c, codec, &opts);
  av_dict_free(&opts);
  if (rc < 0) {
    why = name + ": " + av_error(rc);
    avcodec_free_context(&c);
    return nullptr;
  }
  return c;
}

}  // namespace

H264Encoder::H264Encoder(int width, int height, EncoderSettings settings)
    : impl_(std::make_unique<Impl>()), width_(width), height_(height) {
  if (width <= 0 || height <= 0 || width % 2 || height % 2)
    throw std::runtime_error("H.264 encoder: " + std::to_string(width) + " x " + std::to_string(height) +
                             " is not a size it encodes (needs even, positive sizes)");
  if (settings.gop < 1) throw std::runtime_error("H.264 encoder: gop must be >= 1");
  std::vector<std::string> candidates;
  if (settings.encoder == "auto") candidates = {"h264_nvenc", "libx264"};
  else if (settings.encoder == "libx264" || settings.encoder == "h264_nvenc") candidates = {settings.encoder};
  else throw std::runtime_error("H.264 encoder: '" + settings.encoder + "' is not one of auto, libx264, h264_nvenc");
  // libx264 reports its statistics at FFmpeg's default (info) level; warnings and errors are what a server log wants.
  if (av_log_get_level() == AV_LOG_INFO) av_log_set_level(AV_LOG_WARNING);
  std::string reasons;
  for (const auto& name : candidates) {
    std::string why;
    // FFmpeg logs a failed nvenc open at error level; the fallback is the normal case here.
    const int level = av_log_get_level();
    if (candidates.size() > 1 && name == "h264_nvenc") av_log_set_level(AV_LOG_QUIET);
    impl_->ctx = open_encoder(name, width, height, settings, why);
    av_log_set_level(level);
    if (impl_->ctx) {
      name_ = name;
      break;
    }
    reasons += (reasons.empty() ? "" : "; ") + why;
  }
  if (!impl_->ctx) throw std::runtime_error("H.264 encoder: none opened (" + reasons + ")");
  impl_->frame = av_frame_alloc();
  impl_->frame->format = AV_PIX_FMT_YUV420P;
  impl_->frame->width = width;
  impl_->frame->height = height;
  if (av_frame_get_buffer(impl_->frame, 0) < 0) throw std::runtime_error("H.264 encoder: out of memory for a picture");
  impl_->packet = av_packet_alloc();
  impl_->sws = sws_getContext(width, height, AV_PIX_FMT_RGB24, width, height, AV_PIX_FMT_YUV420P, SWS_BILINEAR,
                              nullptr, nullptr, nullptr);
  if (!impl_->sws) throw std::runtime_error("H.264 encoder: no RGB to YUV 4:2:0 conversion");
}

H264Encoder::~H264Encoder() = default;

std::vector<EncodedPacket> H264Encoder::encode(const uint8_t* rgb, double time_s, bool force_keyframe) {
  Impl& s = *impl_;
  if (av_frame_make_writable(s.frame) < 0) throw std::runtime_error("H.264 encoder: picture buffer busy");
  const uint8_t* src[1] = {rgb};
  const int stride[1] = {3 * width_};
  sws_scale(s.sws, src, stride, 0, height_, s.frame->data, s.frame->linesize);
  if (pictures_ == 0) s.first_time = time_s;
  // Time stamps follow the source's clock and never go back (a loop restarts it).
  int64_t pts = std::llround((time_s - s.first_time) * kTimeBase);
  if (pts <= s.last_pts) pts = s.last_pts + 1;
  s.last_pts = pts;
  s.frame->pts = pts;
  s.frame->pict_type = force_keyframe ? AV_PICTURE_TYPE_I : AV_PICTURE_TYPE_NONE;
  s.pending_times.push_back(time_s);
  const int rc = avcodec_send_frame(s.ctx, s.frame);
  if (rc < 0) throw std::runtime_error("H.264 encoder (" + name_ + "): " + av_error(rc));
  ++pictures_;
  return drain();
}

std::vector<EncodedPacket> H264Encoder::flush() {
  avcodec_send_frame(impl_->ctx, nullptr);
  return drain();
}

std::vector<EncodedPacket> H264Encoder::drain() {
  Impl& s = *impl_;
  std::vector<EncodedPacket> out;
  for (;;) {
    const int rc = avcodec_receive_packet(s.ctx, s.packet);
    if (rc == AVERROR(EAGAIN) || rc == AVERROR_EOF) break;
    if (rc < 0) throw std::runtime_error("H.264 encoder (" + name_ + "): " + av_error(rc));
    EncodedPacket p;
    p.data.assign(s.packet->data, s.packet->data + s.packet->size);
    p.keyframe = (s.packet->flags & AV_PKT_FLAG_KEY) != 0;
    p.pts = s.packet->pts;
    p.time_s = s.pending_times.empty() ? 0.0 : s.pending_times.front();
    if (!s.pending_times.empty()) s.pending_times.pop_front();
    if (p.keyframe) {
      // Every keyframe carries its parameter sets: remember them, or put them back.
      if (has_nal_unit(p.data, 7)) s.parameter_sets = parameter_sets(p.data);
      else if (!s.parameter_sets.empty()) p.data.insert(p.data.begin(), s.parameter_sets.begin(), s.parameter_sets.end());
    }
    av_packet_unref(s.packet);
    out.push_back(std::move(p));
  }
  return out;
}

}  // namespace arsim::video
