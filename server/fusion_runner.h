#pragma once
// Drives KinectFusion over a source, frame by frame: the fusion stage of
// arsim-server's pipeline, and the loop the benchmarks and the end-to-end
// tests run.
#include <atomic>
#include <chrono>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/stage_timer.h"
#include "fusion/kinfu.h"
#include "io/trajectory.h"
#include "source/source.h"

namespace arsim {

struct RunProgress {
  int frames_done = 0;       // frames read from the source, including skipped ones
  std::optional<int> total;  // when the source knows its length
  double fps = 0;
  int tracked = 0, lost = 0, skipped = 0;
};

struct RunOptions {
  int max_frames = 0;                          // stop after this many frames from the source; 0 = all
  bool loop = false;                           // restart a recorded source when it ends (until max_frames or stop)
  bool initial_pose_from_groundtruth = false;  // start at the first frame's true pose instead of identity
  // Frames read from the source and thrown away unprocessed, [first, first +
  // count) counted from 0: a fast motion, or a stall of the pipeline, as the
  // tracker sees it.
  int drop_first = 0, drop_count = 0;
  // Per-frame records (RunResult::frames, ::trajectory) grow with the run: a
  // server that runs for days keeps only what its outputs use (the counts,
  // the tracking's bounded samples and the first lost and skipped frames are
  // kept either way).
  bool keep_frame_records = true;
  bool keep_trajectory = true;
  std::function<void(const RunProgress&)> progress;
  const std::atomic<bool>* stop = nullptr;  // set from a signal handler to end cleanly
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

// A lost or reset frame, for the report's list.
struct LostFrame {
  int index = 0;
  double timestamp = 0;
  fusion::TrackState state = fusion::TrackState::Lost;
  std::string reason;
};

struct RunResult {
  // With RunOptions::keep_trajectory: camera-to-world of every frame with an estimate (not lost ones).
  std::vector<io::StampedPose> trajectory;
  std::vector<FrameRecord> frames;  // with RunOptions::keep_frame_records: every processed frame's report
  // Of the tracked frames, however long the run: the inlier ratio, the ICP
  // residual's RMSE, and the highest seen-through ratio (how close they came
  // to the loss test).
  BoundedSample inlier_ratio, rmse_m;
  double max_seen_through_ratio = 0;
  // The first kListed lost frames and skip reasons (their counts are lost and skipped).
  static constexpr std::size_t kListed = 1000;
  std::vector<LostFrame> lost_frames;
  int read = 0, processed = 0, tracked = 0, lost = 0, skipped = 0, resets = 0, dropped = 0;
  // Frames a live source (or a paced replay) had ready while the pipeline was
  // busy and replaced by newer ones: never read, so not in `read`.
  uint64_t capture_dropped = 0;
  std::vector<LostEpisode> lost_episodes;
  std::vector<std::string> skip_reasons;
  StageTimes source_times;  // time spent waiting for/reading frames
  double wall_seconds = 0;
  std::unique_ptr<fusion::KinectFusion> fusion;  // the model, for meshing after the run
  std::string source_description;
};

// Fusion over a source, a frame at a time: read() takes the source's next
// frame (restarting a recorded source at its end when looping, counting the
// frames it skips or drops) and fuse() tracks and integrates it, keeping the
// counts, the lost episodes and the trajectory. The pipeline runs its other
// stages between the two; run_fusion() runs fusion alone.
class FusionRun {
 public:
  enum class Step { Frame, Passed, End };  // Passed: read, not to be processed (skipped or dropped)

  FusionRun(source::RgbdSource& src, fusion::KinfuConfig config, RunOptions options);
  Step read(source::RgbdFrame& frame);
  const fusion::FrameReport& fuse(const source::RgbdFrame& frame);
  // How far the run is; report_progress() hands it to the options' callback.
  RunProgress progress() const;
  void report_progress() const;
  // Null until the first frame is fused (the model takes its intrinsics).
  fusion::KinectFusion* fusion() const { return result_.fusion.get(); }
  const RunResult& result() const { return result_; }
  // The run's result, its wall time set; the run is over.
  RunResult finish();

 private:
  double elapsed_s() const;

  source::RgbdSource& src_;
  fusion::KinfuConfig config_;
  RunOptions options_;
  RunResult result_;
  fusion::FrameReport last_;
  std::optional<int> total_;
  std::chrono::steady_clock::time_point started_;
  bool pool_full_logged_ = false;  // the volume's storage ran out, and the log said so
  bool lost_streak_open_ = false;  // the last processed frame was lost and its episode is still open
};

RunResult run_fusion(source::RgbdSource& src, const fusion::KinfuConfig& config, const RunOptions& options);

}  // namespace arsim
