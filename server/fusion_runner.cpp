#include "fusion_runner.h"

#include <chrono>

namespace arsim {

RunResult run_fusion(source::RgbdSource& src, const fusion::KinfuConfig& config, const RunOptions& opt) {
  RunResult r;
  r.source_description = src.describe();
  const auto t0 = std::chrono::steady_clock::now();
  auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };
  std::optional<int> total = src.frame_count();
  if (opt.max_frames > 0) total = total && !opt.loop ? std::min(*total, opt.max_frames) : opt.max_frames;

  bool lost_streak_open = false;  // the last processed frame was lost and its episode is still open
  while (opt.max_frames <= 0 || r.read < opt.max_frames) {
    if (opt.stop && opt.stop->load()) break;
    source::SourceStep step;
    {
      const auto s0 = std::chrono::steady_clock::now();
      step = src.next();
      if (step.kind == source::SourceStep::Kind::Frame)
        step.frame.received_unix_ns = uint64_t(std::chrono::duration_cast<std::chrono::nanoseconds>(
                                                   std::chrono::system_clock::now().time_since_epoch())
                                                   .count());
      r.source_times.add("source", std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - s0).count());
    }
    if (step.kind == source::SourceStep::Kind::End) {
      if (opt.loop && !src.is_live() && r.read > 0 && !(opt.stop && opt.stop->load())) {
        src.rewind();
        continue;
      }
      break;
    }
    ++r.read;
    if (r.read - 1 >= opt.drop_first && r.read - 1 < opt.drop_first + opt.drop_count) {
      ++r.dropped;
    } else if (step.kind == source::SourceStep::Kind::Skipped) {
      ++r.skipped;
      r.skip_reasons.push_back(step.reason);
    } else {
      source::RgbdFrame& f = step.frame;
      if (!r.fusion) {
        const Rigid3 start = opt.initial_pose_from_groundtruth && f.ground_truth ? *f.ground_truth : rigid_identity();
        r.fusion = std::make_unique<fusion::KinectFusion>(config, f.intrinsics, start);
      }
      const fusion::FrameReport rep = r.fusion->process(f.depth.data(), f.color.empty() ? nullptr : f.color.data(),
                                                      f.color_registered, f.timestamp);
      ++r.processed;
      if (rep.state == fusion::TrackState::First || rep.state == fusion::TrackState::Tracked) ++r.tracked;
      if (rep.state == fusion::TrackState::Lost) ++r.lost;
      if (rep.state == fusion::TrackState::Reset) ++r.lost, ++r.resets;
      const bool lost_now = rep.state == fusion::TrackState::Lost || rep.state == fusion::TrackState::Reset;
      if (lost_now) {
        if (!lost_streak_open) r.lost_episodes.push_back({f.index, 0, false, false});
        ++r.lost_episodes.back().frames;
        r.lost_episodes.back().reset = rep.state == fusion::TrackState::Reset;
        lost_streak_open = rep.state == fusion::TrackState::Lost;  // a reset ends the episode: the map starts over
      } else if (lost_streak_open) {
        r.lost_episodes.back().recovered = true;
        lost_streak_open = false;
      }
      if (rep.state == fusion::TrackState::First || rep.state == fusion::TrackState::Tracked)
        r.trajectory.push_back({f.timestamp, rep.pose});
      r.frames.push_back({f.index, f.timestamp, rep});
      if (opt.after_frame) opt.after_frame(f, *r.fusion, rep);
    }
    if (opt.progress) {
      RunProgress p;
      p.frames_done = r.read;
      p.total = total;
      p.fps = r.read / std::max(1e-9, elapsed());
      p.tracked = r.tracked;
      p.lost = r.lost;
      p.skipped = r.skipped;
      opt.progress(p);
    }
  }
  r.wall_seconds = elapsed();
  return r;
}

}  // namespace arsim
