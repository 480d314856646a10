#include "media/av_error.h"
#include "media/mp4_writer.h"

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
}

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <stdexcept>

namespace arsim::video {
struct Mp4Writer::Impl {
  AVFormatContext* fmt = nullptr;
  AVStream* stream = nullptr;
  AVPacket* packet = nullptr;
  bool header = false;
};

Mp4Writer::Mp4Writer(std::string path, int width, int height)
    : impl_(std::make_unique<Impl>()), path_(std::move(path)), width_(width), height_(height) {
  // A path that cannot be written is said at once, not at the first keyframe.
  FILE* f = std::fopen(path_.c_str(), "wb");
  if (!f) throw std::runtime_error(path_ + ": cannot write: " + std::strerror(errno));
  std::fclose(f);
}

Mp4Writer::~Mp4Writer() {
  try {
    close();
  } catch (...) {
    // A destructor cannot report; close() did what it could.
  }
}

void Mp4Writer::open(const EncodedPacket& first) {
  Impl& s = *impl_;
  int rc = avformat_alloc_output_context2(&s.fmt, nullptr, "mp4", path_.c_str());
  if (rc < 0 || !s.fmt) throw std::runtime_error(path_ + ": no MP4 muxer: " + av_error(rc));
  s.stream = avformat_new_stream(s.fmt, nullptr);
  AVCodecParameters* par = s.stream->codecpar;
  par->codec_type = AVMEDIA_TYPE_VIDEO;
  par->codec_id = AV_CODEC_ID_H264;
  par->width = width_;
  par->height = height_;
  par->format = AV_PIX_FMT_YUV420P;
  // The first keyframe's SPS and PPS (Annex B) describe the stream; the muxer
  // turns them and every packet into MP4's length-prefixed form.
  const std::vector<uint8_t> ps = parameter_sets(first.data);
  if (ps.empty()) throw std::runtime_error(path_ + ": the first keyframe has no SPS/PPS to describe the stream");
  par->extradata = static_cast<uint8_t*>(av_mallocz(ps.size() + AV_INPUT_BUFFER_PADDING_SIZE));
  std::memcpy(par->extradata, ps.data(), ps.size());
  par->extradata_size = int(ps.size());
  s.stream->time_base = AVRational{1, H264Encoder::kTimeBase};
  if ((rc = avio_open(&s.fmt->pb, path_.c_str(), AVIO_FLAG_WRITE)) < 0)
    throw std::runtime_error(path_ + ": cannot write: " + av_error(rc));
  AVDictionary* opts = nullptr;
  av_dict_set(&opts, "movflags", "frag_keyframe+empty_moov+default_base_moof", 0);
  s.fmt->flags |= AVFMT_FLAG_FLUSH_PACKETS;  // each fragment reaches the file when it closes
  rc = avformat_write_header(s.fmt, &opts);
  av_dict_free(&opts);
  if (rc < 0) throw std::runtime_error(path_ + ": MP4 header: " + av_error(rc));
  s.packet = av_packet_alloc();
  s.header = true;
}

void Mp4Writer::write(const EncodedPacket& p) {
  Impl& s = *impl_;
  if (!s.header) {
    if (!p.keyframe) return;  // nothing decodes before the first keyframe
    open(p);
  }
  if (p.pts <= last_pts_) throw std::runtime_error(path_ + ": packet time " + std::to_string(p.pts) + " after " +
                                                   std::to_string(last_pts_));
  if (last_pts_ >= 0) last_duration_ = p.pts - last_pts_;
  last_pts_ = p.pts;
  if (av_new_packet(s.packet, int(p.data.size())) < 0) throw std::runtime_error(path_ + ": out of memory");
  std::memcpy(s.packet->data, p.data.data(), p.data.size());
  s.packet->pts = s.packet->dts = p.pts;
  s.packet->flags = p.keyframe ? AV_PKT_FLAG_KEY : 0;
  // Its length is not known until the next picture: the previous one's, or a nominal 1/30 s.
  s.packet->duration = last_duration_ > 0 ? last_duration_ : H264Encoder::kTimeBase / 30;
  s.packet->stream_index = s.stream->index;
  av_packet_rescale_ts(s.packet, AVRational{1, H264Encoder::kTimeBase}, s.stream->time_base);
  const int rc = av_write_frame(s.fmt, s.packet);  // no B-frames: already in order
  av_packet_unref(s.packet);
  if (rc < 0) throw std::runtime_error(path_ + ": write failed: " + av_error(rc));
  ++frames_;
}

void Mp4Writer::close() {
  Impl& s = *impl_;
  if (!s.fmt) return;
  int rc = 0;
  if (s.header) rc = av_write_trailer(s.fmt);
  if (s.fmt->pb) avio_closep(&s.fmt->pb);
  av_packet_free(&s.packet);
  avformat_free_context(s.fmt);
  s.fmt = nullptr;
  if (rc < 0) throw std::runtime_error(path_ + ": closing the MP4: " + av_error(rc));
}

}  // namespace arsim::video
