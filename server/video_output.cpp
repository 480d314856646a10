#include "video_output.h"

#include <spdlog/spdlog.h>

#include <chrono>
#include <exception>
#include <utility>

namespace arsim {

VideoOutput::VideoOutput(VideoSettings settings, int width, int height)
    : settings_(std::move(settings)), renderer_(width, height, settings_.render), encoder_(width, height, settings_.encoder) {
  if (!settings_.file.empty()) mp4_ = std::make_unique<video::Mp4Writer>(settings_.file, width, height);
  if (settings_.encode_thread) thread_ = std::thread([this] { encode_loop(); });
}

VideoOutput::~VideoOutput() {
  if (!thread_.joinable()) return;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    queue_.clear();  // finish() was not reached: what waits is not encoded
    stop_ = true;
  }
  work_.notify_all();
  thread_.join();
}

std::string VideoOutput::describe() const {
  return std::to_string(renderer_.width()) + " x " + std::to_string(renderer_.height()) + " H.264 (" + encoder_.name() +
         "), drawn by " + renderer_.gl_renderer() + (settings_.read_behind ? ", encoded a frame behind" : "") +
         (thread_.joinable() ? " on its own thread" : "") +
         (mp4_ ? " -> " + mp4_->path() : "") +
         (settings_.stream ? " and the stream" : "");
}

void VideoOutput::process(const source::RgbdFrame& frame, const fusion::KinectFusion& fusion, const SimRunner* sim,
                          StreamSession* session) {
  collect();
  if (!settings_.read_behind) {
    submit(renderer_.render(frame, fusion, sim), frame.timestamp, frame.received_unix_ns, session);
    return;
  }
  renderer_.draw(frame, fusion, sim);
  // The picture before is the renderer's until picture() replaces it; this
  // frame's is read even if encoding that one fails, or the next draw could not start.
  std::exception_ptr failed;
  if (held_) {
    try {
      submit(*held_, held_time_s_, held_capture_ns_, session);
    } catch (...) {
      failed = std::current_exception();
    }
  }
  held_ = &renderer_.picture();
  held_time_s_ = frame.timestamp;
  held_capture_ns_ = frame.received_unix_ns;
  if (failed) std::rethrow_exception(failed);
}

void VideoOutput::submit(const std::vector<uint8_t>& rgb, double time_s, uint64_t capture_ns,
                         StreamSession* session) {
  if (!thread_.joinable()) {
    encode(rgb, time_s, capture_ns, session);
    return;
  }
  std::unique_lock<std::mutex> lock(mutex_);
  space_.wait(lock, [&] { return queue_.size() < kQueued || failure_; });
  if (failure_) std::rethrow_exception(std::exchange(failure_, nullptr));
  Picture picture;
  if (!spare_.empty()) {
    picture.rgb = std::move(spare_.back());
    spare_.pop_back();
  }
  picture.rgb.assign(rgb.begin(), rgb.end());
  picture.time_s = time_s;
  picture.capture_ns = capture_ns;
  picture.session = session;
  queue_.push_back(std::move(picture));
  lock.unlock();
  work_.notify_one();
}

void VideoOutput::encode_loop() {
  std::unique_lock<std::mutex> lock(mutex_);
  for (;;) {
    work_.wait(lock, [&] { return stop_ || !queue_.empty(); });
    if (queue_.empty()) return;
    Picture picture = std::move(queue_.front());
    queue_.pop_front();
    encoding_ = true;
    lock.unlock();
    std::exception_ptr failed;
    try {
      encode(picture.rgb, picture.time_s, picture.capture_ns, picture.session);
    } catch (...) {
      failed = std::current_exception();
    }
    lock.lock();
    encoding_ = false;
    if (failed && !failure_) failure_ = failed;
    spare_.push_back(std::move(picture.rgb));
    space_.notify_all();
  }
}

void VideoOutput::drain() {
  std::unique_lock<std::mutex> lock(mutex_);
  space_.wait(lock, [&] { return queue_.empty() && !encoding_; });
  if (failure_) std::rethrow_exception(std::exchange(failure_, nullptr));
}

void VideoOutput::collect() {
  std::exception_ptr failed;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    times_.merge(encoded_);
    encoded_.clear();
    failed = std::exchange(failure_, nullptr);
  }
  if (failed) std::rethrow_exception(failed);
}

void VideoOutput::encode(const std::vector<uint8_t>& rgb, double time_s, uint64_t capture_ns, StreamSession* session) {
  const auto t0 = std::chrono::steady_clock::now();
  // Packets come out in the order their pictures went in, some later (an
  // encoder that holds pictures back): each finds its capture time here.
  captures_.push_back({time_s, capture_ns});
  if (captures_.size() > 64) captures_.pop_front();
  const auto packets = encoder_.encode(rgb.data(), time_s, keyframe_requested_.exchange(false));
  const double ms = ms_since(t0);
  {
    std::lock_guard<std::mutex> lock(mutex_);
    encoded_.add("encode", ms);
  }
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
    uint64_t capture_ns = 0;
    while (!captures_.empty() && captures_.front().first != p.time_s) captures_.pop_front();
    if (!captures_.empty()) capture_ns = captures_.front().second, captures_.pop_front();
    if (settings_.stream && session)
      session->publish_video(p.data, p.keyframe, p.time_s, capture_ns, encoder_.width(), encoder_.height());
  }
  const double ms = ms_since(t0);
  std::lock_guard<std::mutex> lock(mutex_);
  encoded_.add("video.write", ms);
}

void VideoOutput::finish(StreamSession* session) {
  if (held_) submit(*std::exchange(held_, nullptr), held_time_s_, held_capture_ns_, session);
  drain();  // the encoder thread idle from here: its encoder and file are this thread's
  emit(encoder_.flush(), session);
  if (mp4_) mp4_->close();
  collect();
}

StageTimes VideoOutput::times() const {
  StageTimes all = renderer_.times();
  all.merge(times_);
  return all;
}

}  // namespace arsim
