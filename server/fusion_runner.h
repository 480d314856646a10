#pragma once
// Drives KinectFusion over a source: the loop arsim-server, the benchmarks and
// the end-to-end tests share.
#include <atomic>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "core/stage_timer.h"
#include "fusion/kinfu.h"
#include "io/trajectory.h"
#include "source/source.h"

namespace arsim {

struct RunProgress {
  int frames_done = 0;        // frames read from the source, including skipped ones
  std::optional<int> total;   // when the source knows its length
  double fps = 0;
  int tracked = 0, lost = 0, skipped = 0;
};

struct RunOptions {
  int max_frames = 0;  // stop after this many frames from the source; 0 = all
  bool loop = false;   // restart a recorded source when it ends (until max_frames or stop)
  bool initial_pose_from_groundtruth = false;  // start at the first frame's true pose instead of identity
  // Frames read from the source and thrown away unprocessed, [first, first +
  // count) counted from 0: a fast motion, or a stall of the pipeline, as the
  // tracker sees it.
  int drop_first = 0, drop_count = 0;
  std::function<void(const RunProgress&)> progress;
  const std::atomic<bool>* stop = nullptr;  // set from a signal handler to end cleanly
  // Called after every fused frame (the physics and the stream run here).
  std::function<void(const source::RgbdFrame&, const fusion::KinectFusion&, const fusion::FrameReport&)> after_frame;
};

struct FrameRecord {
  int index = 0;
  double timestamp = 0;
  fusion::FrameReport report;
};

// A run of consecutive frames on which tracking was lost, and how it ended.
struct LostEpisode {
  int first_index = 0;     // source index of its first lost frame
  int frames = 0;          // frames lost in a row
  bool recovered = false;  // the frame after it tracked (false: the run ended lost, or the model was reset)
  bool reset = false;      // it ended in a reset of the model
};

struct RunResult {
  std::vector<io::StampedPose> trajectory;  // camera-to-world of every frame with an estimate (not lost ones)
  std::vector<FrameRecord> frames;
  int read = 0, processed = 0, tracked = 0, lost = 0, skipped = 0, resets = 0, dropped = 0;
  std::vector<LostEpisode> lost_episodes;
  std::vector<std::string> skip_reasons;
  StageTimes source_times;  // time spent waiting for/reading frames
  double wall_seconds = 0;
  std::unique_ptr<fusion::KinectFusion> fusion;  // the model, for meshing after the run
  std::string source_description;
};

RunResult run_fusion(source::RgbdSource& src, const fusion::KinfuConfig& config, const RunOptions& options);

}  // namespace arsim
