#pragma once
// Capture apart from processing: a source read on its own thread into a
// slot of one frame. A live sensor does not wait for the pipeline, so while
// the pipeline is busy with a frame the next one replaces the one waiting
// and is counted as dropped: the frame the pipeline takes is never older
// than one of the source's periods, however slow the pipeline. A recording
// replayed at its recorded pace (--realtime) behaves the same way, which is
// how a live session is rehearsed on a dump. Recordings read as fast as the
// pipeline goes are not wrapped: they drop nothing.
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <exception>
#include <memory>
#include <mutex>
#include <thread>

#include "source/source.h"

namespace arsim::source {

class CapturedSource : public RgbdSource {
 public:
  // A live source keeps its own pace; a recorded one's frames are released
  // at their timestamps' pace, from the first.
  explicit CapturedSource(std::unique_ptr<RgbdSource> source);
  ~CapturedSource() override;

  std::string describe() const override;
  Intrinsics intrinsics() const override { return source_->intrinsics(); }
  bool is_live() const override { return source_->is_live(); }
  std::optional<int> frame_count() const override { return source_->frame_count(); }
  // The frame waiting in the slot (blocks until there is one), then the
  // source's skipped frames and its end in the order they came.
  SourceStep next() override;
  void rewind() override;
  void request_stop() override;
  std::vector<io::StampedPose> ground_truth() const override { return source_->ground_truth(); }
  // The frames replaced in the slot, and what the source itself dropped.
  uint64_t dropped_frames() const override { return dropped_.load() + source_->dropped_frames(); }

 private:
  void start();
  void stop();
  void run();

  std::unique_ptr<RgbdSource> source_;
  bool paced_;  // a recording, released at its timestamps' pace
  std::thread thread_;
  std::mutex mutex_;
  std::condition_variable ready_;
  // Skipped frames and the end are kept in order; of the frames at most one
  // waits.
  std::deque<SourceStep> waiting_;
  bool stopping_ = false;
  std::exception_ptr error_;  // what ended the capture thread, rethrown by next()
  std::atomic<uint64_t> dropped_{0};
};

// Current time on the clock frames are stamped with (RgbdFrame::received_unix_ns).
uint64_t unix_now_ns();

}  // namespace arsim::source
