// The video's H.264 encoder and fragmented MP4 writer, checked by decoding
// what they produce with libavcodec/libavformat: every picture comes back
// close to what went in, keyframes arrive on schedule and on request and
// carry their parameter sets, and an MP4 whose writer was killed still plays.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
#include <libavutil/imgutils.h>
#include <libswscale/swscale.h>
}

#include <cmath>
#include <filesystem>

#include "media/h264_encoder.h"
#include "media/mp4_writer.h"

using namespace arsim;

namespace {

constexpr int W = 320, H = 240;

// A picture that moves: a gradient with a square sliding across it.
std::vector<uint8_t> picture(int n) {
  std::vector<uint8_t> rgb(std::size_t(W) * H * 3);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      uint8_t* p = &rgb[(std::size_t(y) * W + std::size_t(x)) * 3];
      const bool square = std::abs(x - (40 + 4 * n) % W) < 30 && std::abs(y - 120) < 30;
      p[0] = square ? 230 : uint8_t(x * 255 / W);
      p[1] = square ? 40 : uint8_t(y * 255 / H);
      p[2] = square ? 40 : 128;
    }
  return rgb;
}

// Decodes Annex B packets in order; returns RGB pictures.
class Decoder {
 public:
  Decoder() {
    ctx_ = avcodec_alloc_context3(avcodec_find_decoder(AV_CODEC_ID_H264));
    ctx_->flags |= AV_CODEC_FLAG_LOW_DELAY;
    EXPECT_EQ(avcodec_open2(ctx_, avcodec_find_decoder(AV_CODEC_ID_H264), nullptr), 0);
    frame_ = av_frame_alloc();
    packet_ = av_packet_alloc();
  }
  ~Decoder() {
    sws_freeContext(sws_);
    av_packet_free(&packet_);
    av_frame_free(&frame_);
    avcodec_free_context(&ctx_);
  }
  std::vector<std::vector<uint8_t>> decode(const std::vector<uint8_t>& data) {
    av_new_packet(packet_, int(data.size()));
    std::copy(data.begin(), data.end(), packet_->data);
    EXPECT_EQ(avcodec_send_packet(ctx_, packet_), 0);
    av_packet_unref(packet_);
    std::vector<std::vector<uint8_t>> out;
    while (avcodec_receive_frame(ctx_, frame_) == 0) {
      if (!sws_)
        sws_ = sws_getContext(frame_->width, frame_->height, AVPixelFormat(frame_->format), frame_->width,
                              frame_->height, AV_PIX_FMT_RGB24, SWS_BILINEAR, nullptr, nullptr, nullptr);
      std::vector<uint8_t> rgb(std::size_t(frame_->width) * frame_->height * 3);
      uint8_t* dst[1] = {rgb.data()};
      const int stride[1] = {3 * frame_->width};
      sws_scale(sws_, frame_->data, frame_->linesize, 0, frame_->height, dst, stride);
      out.push_back(std::move(rgb));
    }
    return out;
  }

 private:
  AVCodecContext* ctx_ = nullptr;
  AVFrame* frame_ = nullptr;
  AVPacket* packet_ = nullptr;
  SwsContext* sws_ = nullptr;
};

double psnr(const std::vector<uint8_t>& a, const std::vector<uint8_t>& b) {
  double se = 0;
  for (std::size_t i = 0; i < a.size(); ++i) se += std::pow(double(a[i]) - double(b[i]), 2);
  return 10 * std::log10(255.0 * 255.0 / (se / double(a.size()) + 1e-12));
}

video::EncoderSettings x264(int gop) {
  video::EncoderSettings s;
  s.encoder = "libx264";
  s.gop = gop;
  return s;
}

// Frames, size and codec of an MP4 as libavformat reads it.
struct Probe {
  int packets = 0, decoded = 0, width = 0, height = 0;
  std::string codec;
};
Probe probe(const std::string& path) {
  Probe p;
  AVFormatContext* fmt = nullptr;
  if (avformat_open_input(&fmt, path.c_str(), nullptr, nullptr) < 0) return p;
  avformat_find_stream_info(fmt, nullptr);
  const AVCodecParameters* par = fmt->streams[0]->codecpar;
  p.width = par->width;
  p.height = par->height;
  p.codec = avcodec_get_name(par->codec_id);
  AVCodecContext* dec = avcodec_alloc_context3(avcodec_find_decoder(par->codec_id));
  avcodec_parameters_to_context(dec, par);
  avcodec_open2(dec, avcodec_find_decoder(par->codec_id), nullptr);
  AVPacket* pkt = av_packet_alloc();
  AVFrame* frame = av_frame_alloc();
  auto drain = [&] {
    while (avcodec_receive_frame(dec, frame) == 0) ++p.decoded;
  };
  while (av_read_frame(fmt, pkt) >= 0) {
    ++p.packets;
    avcodec_send_packet(dec, pkt);
    av_packet_unref(pkt);
    drain();
  }
  avcodec_send_packet(dec, nullptr);
  drain();
  av_frame_free(&frame);
  av_packet_free(&pkt);
  avcodec_free_context(&dec);
  avformat_close_input(&fmt);
  return p;
}

std::string temp_file(const std::string& name) {
  const std::string dir = ::testing::TempDir() + "/arsim_video";
  std::filesystem::create_directories(dir);
  return dir + "/" + name;
}

}  // namespace

TEST(Video, EveryPictureLeavesAtOnceAndDecodesCloseToWhatWentIn) {
  video::H264Encoder enc(W, H, x264(30));
  EXPECT_EQ(enc.name(), "libx264");
  Decoder dec;
  int decoded = 0;
  double worst = 1e9;
  for (int n = 0; n < 45; ++n) {
    const auto in = picture(n);
    const auto packets = enc.encode(in.data(), n / 30.0);
    // Zero latency: one packet per picture, straight away.
    ASSERT_EQ(packets.size(), 1u) << "picture " << n;
    EXPECT_EQ(packets[0].keyframe, n % 30 == 0) << "picture " << n;
    EXPECT_EQ(packets[0].pts, std::llround(n / 30.0 * video::H264Encoder::kTimeBase));
    for (const auto& out : dec.decode(packets[0].data)) {
      worst = std::min(worst, psnr(in, out));
      ++decoded;
    }
  }
  EXPECT_TRUE(enc.flush().empty());
  EXPECT_EQ(decoded, 45);
  EXPECT_GT(worst, 30.0) << "dB";
}

TEST(Video, AKeyframeComesOnRequestWithItsParameterSetsAndDecodingCanStartThere) {
  video::H264Encoder enc(W, H, x264(300));
  std::vector<video::EncodedPacket> packets;
  for (int n = 0; n < 20; ++n) {
    auto p = enc.encode(picture(n).data(), n / 30.0, n == 12);
    ASSERT_EQ(p.size(), 1u);
    packets.push_back(p[0]);
  }
  for (int n = 0; n < 20; ++n) EXPECT_EQ(packets[std::size_t(n)].keyframe, n == 0 || n == 12) << "picture " << n;
  for (int n : {0, 12}) {
    const auto& k = packets[std::size_t(n)].data;
    EXPECT_TRUE(video::has_nal_unit(k, 7) && video::has_nal_unit(k, 8)) << "no SPS/PPS in keyframe " << n;
    EXPECT_TRUE(video::has_nal_unit(k, 5)) << "keyframe " << n << " is not an IDR picture";
  }
  EXPECT_FALSE(video::has_nal_unit(packets[5].data, 7));
  // A viewer that joins at the requested keyframe decodes everything after it.
  Decoder late;
  int decoded = 0;
  for (int n = 12; n < 20; ++n) decoded += int(late.decode(packets[std::size_t(n)].data).size());
  EXPECT_EQ(decoded, 8);
}

TEST(Video, AnMp4HoldsEveryFrameAndReadsBackAsH264) {
  const std::string path = temp_file("clip.mp4");
  {
    video::H264Encoder enc(W, H, x264(10));
    video::Mp4Writer mp4(path, W, H);
    for (int n = 0; n < 45; ++n)
      for (const auto& p : enc.encode(picture(n).data(), 100.0 + n / 30.0)) mp4.write(p);
    for (const auto& p : enc.flush()) mp4.write(p);
    EXPECT_EQ(mp4.frames(), 45);
  }
  const Probe p = probe(path);
  EXPECT_EQ(p.codec, "h264");
  EXPECT_EQ(p.width, W);
  EXPECT_EQ(p.height, H);
  EXPECT_EQ(p.packets, 45);
  EXPECT_EQ(p.decoded, 45);
}

TEST(Video, AnMp4WhoseWriterWasKilledPlaysUpToItsLastFragment) {
  const std::string path = temp_file("killed.mp4");
  std::filesystem::remove(path);
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    video::H264Encoder enc(W, H, x264(10));
    video::Mp4Writer mp4(path, W, H);
    for (int n = 0; n < 100; ++n)
      for (const auto& p : enc.encode(picture(n).data(), n / 30.0)) mp4.write(p);
    raise(SIGKILL);  // no close, no trailer
  }
  int status = 0;
  waitpid(child, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status));
  const Probe p = probe(path);
  // Fragments close at keyframes: all of them but the one still open.
  EXPECT_GE(p.packets, 90);
  EXPECT_LE(p.packets, 100);
  EXPECT_EQ(p.decoded, p.packets);
}

TEST(Video, BadSettingsAreRefusedWithWhatIsWrong) {
  auto message = [](auto f) {
    try {
      f();
    } catch (const std::runtime_error& e) {
      return std::string(e.what());
    }
    return std::string("(no error)");
  };
  EXPECT_NE(message([] { video::H264Encoder(321, 240); }).find("321 x 240"), std::string::npos);
  video::EncoderSettings s;
  s.encoder = "mpeg1";
  EXPECT_NE(message([&] { video::H264Encoder(W, H, s); }).find("'mpeg1'"), std::string::npos);
  EXPECT_NE(message([] { video::Mp4Writer("/nonexistent-dir/out.mp4", W, H); }).find("/nonexistent-dir/out.mp4: cannot write"),
            std::string::npos);
}
