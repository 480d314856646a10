#include "fusion_runner.h"

#include <algorithm>

#include <spdlog/spdlog.h>

#include "source/capture.h"

namespace arsim {

FusionRun::FusionRun(source::RgbdSource& src, fusion::KinfuConfig config, RunOptions options)
    : src_(src), config_(std::move(config)), options_(std::move(options)), started_(std::chrono::steady_clock::now()) {
  result_.source_description = src.describe();
  total_ = src.frame_count();
  if (options_.max_frames > 0)
    total_ = total_ && !options_.loop ? std::min(*total_, options_.max_frames) : options_.max_frames;
}

double FusionRun::elapsed_s() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - started_).count();
}

FusionRun::Step FusionRun::read(source::RgbdFrame& frame) {
  RunResult& r = result_;
  const auto stopped = [&] { return options_.stop && options_.stop->load(); };
  for (;;) {
    if ((options_.max_frames > 0 && r.read >= options_.max_frames) || stopped()) return Step::End;
    source::SourceStep step;
    {
      const auto s0 = std::chrono::steady_clock::now();
      step = src_.next();
      // Stamped on arrival where a capture thread has not stamped it.
      if (step.kind == source::SourceStep::Kind::Frame && step.frame.received_unix_ns == 0)
        step.frame.received_unix_ns = source::unix_now_ns();
      r.source_times.add("source",
                         std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - s0).count());
    }
    if (step.kind == source::SourceStep::Kind::End) {
      if (options_.loop && !src_.is_live() && r.read > 0 && !stopped()) {
        src_.rewind();
        continue;
      }
      return Step::End;
    }
    ++r.read;
    if (r.read - 1 >= options_.drop_first && r.read - 1 < options_.drop_first + options_.drop_count) {
      ++r.dropped;
      return Step::Passed;
    }
    if (step.kind == source::SourceStep::Kind::Skipped) {
      ++r.skipped;
      if (r.skip_reasons.size() < RunResult::kListed) r.skip_reasons.push_back(step.reason);
      return Step::Passed;
    }
    frame = std::move(step.frame);
    return Step::Frame;
  }
}

const fusion::FrameReport& FusionRun::fuse(const source::RgbdFrame& f) {
  RunResult& r = result_;
  if (!r.fusion) {
    const Rigid3 start = options_.initial_pose_from_groundtruth && f.ground_truth ? *f.ground_truth : rigid_identity();
    r.fusion = std::make_unique<fusion::KinectFusion>(config_, f.intrinsics, start);
  }
  last_ =
      r.fusion->process(f.depth.data(), f.color.empty() ? nullptr : f.color.data(), f.color_registered, f.timestamp);
  const fusion::FrameReport& rep = last_;
  ++r.processed;
  if (!pool_full_logged_) {
    const fusion::VolumeUse use = r.fusion->volume().use();
    if (use.blocks_refused > 0) {
      // Once: the model stops growing, tracking goes on against what it holds.
      spdlog::warn("volume: frame {} needed blocks beyond volume.block_capacity ({} blocks) or volume.hash_overflow "
                   "({} entries); the model keeps what it holds and does not grow (the stats count what was refused)",
                   f.index, use.block_capacity, use.overflow_capacity);
      pool_full_logged_ = true;
    }
  }
  if (rep.state == fusion::TrackState::First || rep.state == fusion::TrackState::Tracked) ++r.tracked;
  if (rep.state == fusion::TrackState::Lost) ++r.lost;
  if (rep.state == fusion::TrackState::Reset) ++r.lost, ++r.resets;
  const bool lost_now = rep.state == fusion::TrackState::Lost || rep.state == fusion::TrackState::Reset;
  if (lost_now) {
    if (!lost_streak_open_) r.lost_episodes.push_back({f.index, 0, false, false});
    ++r.lost_episodes.back().frames;
    r.lost_episodes.back().reset = rep.state == fusion::TrackState::Reset;
    lost_streak_open_ = rep.state == fusion::TrackState::Lost;  // a reset ends the episode: the map starts over
  } else if (lost_streak_open_) {
    r.lost_episodes.back().recovered = true;
    lost_streak_open_ = false;
  }
  if (rep.state == fusion::TrackState::Tracked) {
    r.inlier_ratio.add(rep.inlier_ratio);
    r.rmse_m.add(rep.rmse_m);
    r.max_seen_through_ratio = std::max(r.max_seen_through_ratio, double(rep.seen_through_ratio));
  }
  if (lost_now && r.lost_frames.size() < RunResult::kListed)
    r.lost_frames.push_back({f.index, f.timestamp, rep.state, rep.loss_reason});
  if (options_.keep_trajectory &&
      (rep.state == fusion::TrackState::First || rep.state == fusion::TrackState::Tracked))
    r.trajectory.push_back({f.timestamp, rep.pose});
  if (options_.keep_frame_records) r.frames.push_back({f.index, f.timestamp, rep});
  return rep;
}

RunProgress FusionRun::progress() const {
  RunProgress p;
  p.frames_done = result_.read;
  p.total = total_;
  p.fps = result_.read / std::max(1e-9, elapsed_s());
  p.tracked = result_.tracked;
  p.lost = result_.lost;
  p.skipped = result_.skipped;
  return p;
}

void FusionRun::report_progress() const {
  if (options_.progress) options_.progress(progress());
}

RunResult FusionRun::finish() {
  result_.wall_seconds = elapsed_s();
  result_.capture_dropped = src_.dropped_frames();
  return std::move(result_);
}

RunResult run_fusion(source::RgbdSource& src, const fusion::KinfuConfig& config, const RunOptions& options) {
  FusionRun run(src, config, options);
  source::RgbdFrame frame;
  for (FusionRun::Step step; (step = run.read(frame)) != FusionRun::Step::End; run.report_progress())
    if (step == FusionRun::Step::Frame) run.fuse(frame);
  return run.finish();
}

}  // namespace arsim
