#include "video_output.h"

#include <spdlog/spdlog.h>

#include <chrono>

namespace arsim {

VideoOutput::VideoOutput(VideoSettings settings, int width, int height)
    : settings_(std::move(settings)), renderer_(width, height, settings_.render), encoder_(width, height, settings_.encoder) {
  if (!settings_.file.empty()) mp4_ = std::make_unique<video::Mp4Writer>(settings_.file, width, height);
}

VideoOutput::~VideoOutput() = default;

std::string VideoOutput::describe() const {
  return std::to_string(renderer_.width()) + " x " + std::to_string(renderer_.height()) + " H.264 (" + encoder_.name() +
         "), drawn by " + renderer_.gl_renderer() + (mp4_ ? " -> " + mp4_->path() : "") +
         (settings_.stream ? " and the stream" : "");
}

void VideoOutput::process(const source::RgbdFrame& frame, const fusion::KinectFusion& fusion, const SimRunner* sim,
                          StreamSession* session) {
  const std::vector<uint8_t>& rgb = renderer_.render(frame, fusion, sim);
  const auto t0 = std::chrono::steady_clock::now();
  const auto packets = encoder_.encode(rgb.data(), frame.timestamp, keyframe_requested_);
  keyframe_requested_ = false;
  times_.add("encode", ms_since(t0));
  emit(packets, session);
}

void VideoOutput::emit(const std::vector<video::EncodedPacket>& packets, StreamSession* session) {
  const auto t0 = std::chrono::steady_clock::now();
  for (const auto& p : packets) {
    if (mp4_) {
      try {
        mp4_->write(p);
      } catch (const std::exception& e) {
        // A full disk ends the file, not the run (nor the stream).
        spdlog::error("video file stopped: {}", e.what());
        mp4_.reset();
      }
    }
    if (settings_.stream && session) session->publish_video(p.data, p.keyframe, p.time_s, encoder_.width(), encoder_.height());
  }
  times_.add("video.write", ms_since(t0));
}

void VideoOutput::finish(StreamSession* session) {
  emit(encoder_.flush(), session);
  if (mp4_) mp4_->close();
}

StageTimes VideoOutput::times() const {
  StageTimes all = renderer_.times();
  for (const auto& stage : times_.stages())
    for (double ms : times_.samples(stage)) all.add(stage, ms);
  return all;
}

}  // namespace arsim
