#pragma once
// The render and encode stages of the pipeline: every processed frame is
// composited from the camera's point of view (render/scene_renderer.h),
// encoded as H.264, and the packets go to a fragmented MP4 (--video) and/or
// onto the stream's video topic (--stream-video).
#include <atomic>
#include <condition_variable>
#include <deque>
#include <exception>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "core/stage_timer.h"
#include "scene_renderer.h"
#include "stream_session.h"
#include "media/h264_encoder.h"
#include "media/mp4_writer.h"

namespace arsim {

struct VideoSettings {
  std::string file;     // fragmented MP4 to write; "" for none
  bool stream = false;  // packets on the stream's video topic
  video::EncoderSettings encoder;
  SceneRenderSettings render;
  // Each picture encoded while the GPU draws the next one: the frame's
  // drawing leaves the CPU's path (docs/performance.md) and its video comes
  // one frame later.
  bool read_behind = false;
  // Pictures are encoded, written and published on a thread of their own,
  // so the next frame starts while this one's picture is encoded (at most
  // kQueued pictures wait; then the frame waits, and every frame is kept).
  bool encode_thread = true;
};

class VideoOutput {
 public:
  // width x height: the source's images. Throws std::runtime_error when no
  // OpenGL context or no encoder can be had, naming which.
  VideoOutput(VideoSettings settings, int width, int height);
  ~VideoOutput();

  // One processed frame: rendered, encoded, written and published (session may be null).
  void process(const source::RgbdFrame& frame, const fusion::KinectFusion& fusion, const SimRunner* sim,
               StreamSession* session);
  // The next picture is a keyframe (a viewer asked: it can start decoding
  // there). Called on the frame's thread.
  void request_keyframe() { keyframe_requested_ = true; }
  // Encodes the picture still held (reading behind), flushes the encoder and closes the file.
  void finish(StreamSession* session);

  // "render", "render.PASS" (GPU time), "encode" and "video.write", ms per
  // frame (the encoder thread's, as of the last process() or finish()).
  StageTimes times() const;
  // The same in their two parts, kept as they grow (for the stream's stats).
  const StageTimes& render_times() const { return renderer_.times(); }
  const StageTimes& encode_times() const { return times_; }
  int64_t frames_written() const { return mp4_ ? mp4_->frames() : 0; }
  std::string describe() const;

 private:
  static constexpr std::size_t kQueued = 2;
  struct Picture {
    std::vector<uint8_t> rgb;
    double time_s = 0;
    uint64_t capture_ns = 0;
    StreamSession* session = nullptr;
  };
  // To the encoder's thread (or encoded here, without one).
  void submit(const std::vector<uint8_t>& rgb, double time_s, uint64_t capture_ns, StreamSession* session);
  void encode_loop();
  // Waits until every picture handed over is encoded; rethrows the encoder's failure.
  void drain();
  // The encoder thread's timings into times_, and its failure rethrown here.
  void collect();
  void encode(const std::vector<uint8_t>& rgb, double time_s, uint64_t capture_ns, StreamSession* session);
  void emit(const std::vector<video::EncodedPacket>& packets, StreamSession* session);

  VideoSettings settings_;
  SceneRenderer renderer_;
  video::H264Encoder encoder_;  // the encoder thread's while it runs
  std::unique_ptr<video::Mp4Writer> mp4_;
  StageTimes times_;  // the frame thread's
  std::atomic<bool> keyframe_requested_{false};
  // Reading behind: the last frame's picture, drawn and read, not yet encoded.
  const std::vector<uint8_t>* held_ = nullptr;
  double held_time_s_ = 0;
  uint64_t held_capture_ns_ = 0;
  std::deque<std::pair<double, uint64_t>> captures_;  // pictures encoded, their packets not yet out: time, capture

  std::mutex mutex_;  // what the two threads share, below
  std::condition_variable work_, space_;
  std::deque<Picture> queue_;
  std::vector<std::vector<uint8_t>> spare_;  // picture buffers to reuse
  bool encoding_ = false, stop_ = false;
  std::exception_ptr failure_;
  StageTimes encoded_;  // timings not yet collected
  std::thread thread_;
};

}  // namespace arsim
