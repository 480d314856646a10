#include "pipeline.h"

#include <spdlog/spdlog.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <thread>

#include "arsim_version.h"
#include "core/backend.h"
#include "eval/ate.h"
#include "eval/surface_error.h"
#include "io/ply.h"
#include "io/trajectory.h"
#include "report.h"
#include "sim_runner.h"
#include "source/capture.h"
#include "synthetic/room.h"
#ifdef ARSIM_HAVE_VIDEO
#include "video_output.h"
#endif

namespace arsim {

void Pipeline::VideoDeleter::operator()(VideoOutput* video) const {
#ifdef ARSIM_HAVE_VIDEO
  delete video;
#else
  (void)video;  // a build without video never makes one
#endif
}

Pipeline::Pipeline(PipelineConfig config) : config_(std::move(config)) {
  const PipelineConfig& c = config_;
  gravity_from_camera_ = c.scene_file.empty();
  try {
    // A server that streams always simulates: clients spawn into it.
    if (!c.scene_file.empty())
      sim_ = std::make_unique<SimRunner>(load_scene_file(c.scene_file), c.dump_dir);
    else if (c.stream.serve)
      sim_ = std::make_unique<SimRunner>(SceneSpec{}, "");
    if (sim_ && c.solver_stage_times) sim_->set_stage_timers(true);
    if (c.stream.serve || !c.stream.record_file.empty())
      session_ = std::make_unique<StreamSession>(c.stream, c.server.source, sim_.get());
  } catch (const std::exception& e) {
    throw StartError(e.what(), 2);
  }

  spdlog::info("arsim-server {} on {} ({})", ARSIM_VERSION, backend::name(), backend::device_description());
  spdlog::info("effective configuration: {}", to_json(c.server).dump());
  try {
    source_ = source::open_source(c.server.source, c.server.source_options);
  } catch (const std::exception& e) {
    throw StartError(std::string("cannot open source: ") + e.what(), 1);
  }
  // Capture apart from processing, for a live source and a paced replay.
  if (source_->is_live() || c.server.realtime) source_ = std::make_unique<source::CapturedSource>(std::move(source_));
  spdlog::info("source: {}", source_->describe());
  if (session_) session_->set_source(source_.get());
  if (c.video.wanted()) open_video();
}

Pipeline::~Pipeline() = default;

void Pipeline::open_video() {
#ifdef ARSIM_HAVE_VIDEO
  try {
    const VideoRequest& v = config_.video;
    VideoSettings vs;
    vs.file = v.file;
    vs.stream = v.stream;
    vs.encoder.encoder = v.encoder;
    vs.encoder.gop = v.gop;
    vs.read_behind = v.read_behind == "on" || (v.read_behind == "auto" && !v.stream);
    vs.encode_thread = v.encode_thread;
    vs.render.particles_as_spheres = v.spheres;
    const Intrinsics k = source_->intrinsics();
    video_.reset(new VideoOutput(vs, k.width, k.height));
    spdlog::info("video: {}", video_->describe());
    if (session_ && v.stream) session_->set_keyframe_handler([video = video_.get()] { video->request_keyframe(); });
    if (session_) {
      session_->add_stage_times(&video_->render_times());
      session_->add_stage_times(&video_->encode_times());
    }
  } catch (const std::exception& e) {
    throw StartError(std::string("no video: ") + e.what(), 2);
  }
#else
  throw StartError("this build has no video (it needs libepoxy, EGL and FFmpeg's libavcodec at build time)", 2);
#endif
}

int Pipeline::run(const std::atomic<bool>& stop) {
  // A blocked live source is woken from here, not from the signal handler.
  std::atomic<bool> done{false};
  std::thread watcher([&] {
    while (!done.load()) {
      if (stop.load()) {
        source_->request_stop();
        break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
  });
  tty_ = !config_.quiet && ::isatty(STDERR_FILENO);
  RunOptions options;
  options.max_frames = config_.server.frames;
  options.loop = config_.server.loop;
  options.initial_pose_from_groundtruth = config_.server.initial_pose == "groundtruth";
  options.stop = &stop;
  // The report needs no per-frame records; the camera path is kept where a
  // run ends or writes it (an endless one, looping or live with no frame
  // limit, would hold a pose a frame for as long as it serves).
  options.keep_frame_records = false;
  const bool endless = config_.server.frames == 0 && (config_.server.loop || source_->is_live());
  options.keep_trajectory = !endless || !config_.outputs.trajectory.empty();
  FusionRun fusion(*source_, config_.server.fusion, options);
  int status = 0;
  try {
    source::RgbdFrame frame;
    for (FusionRun::Step step; (step = fusion.read(frame)) != FusionRun::Step::End; print_progress(fusion.progress())) {
      if (step != FusionRun::Step::Frame) continue;
      const fusion::FrameReport& report = fusion.fuse(frame);  // the model exists from here on
      process(frame, report, *fusion.fusion());
    }
  } catch (const std::exception& e) {
    std::cerr << "\narsim-server: " << e.what() << "\n";
    status = 1;
  }
  done.store(true);
  watcher.join();
  RunResult result = fusion.finish();
  status = std::max(status, close_outputs(result));
  if (tty_) std::cerr << "\n";
  if (status) return status;
  for (const auto& why : result.skip_reasons) spdlog::warn("skipped: {}", why);
  if (stop.load()) spdlog::info("stopped by signal after {} frames", result.read);
  status = write_outputs(result);
  print_summary(result);
  return status;
}

// One fused frame through the stages after fusion.
void Pipeline::process(const source::RgbdFrame& frame, const fusion::FrameReport& report,
                       const fusion::KinectFusion& fusion) {
  if (sim_ && gravity_from_camera_ && sim_->frames() == 0)
    sim_->set_gravity_along(rotate(fusion.pose(), Vec3{0, 1, 0}));
  // Commands first: spawns in camera coordinates are placed by this frame's pose.
  if (session_) session_->serve_commands(fusion);
  if (sim_) sim_->advance(frame.timestamp, fusion.volume());
  publish_state(frame, report, fusion);
  composite(frame, fusion);
  const uint64_t done = source::unix_now_ns();
  if (frame.received_unix_ns && done > frame.received_unix_ns)
    latency_.add("latency.frame", double(done - frame.received_unix_ns) * 1e-6);
}

StageTimes Pipeline::pipeline_times() const {
  StageTimes all;
  if (sim_) all.merge(sim_->times());
#ifdef ARSIM_HAVE_VIDEO
  if (video_) all.merge(video_->times());
#endif
  if (session_) all.merge(session_->times());
  all.merge(latency_);
  return all;
}

void Pipeline::publish_state(const source::RgbdFrame& frame, const fusion::FrameReport& report,
                             const fusion::KinectFusion& fusion) {
  if (!session_) return;
  try {
    session_->publish_frame(frame, fusion, report, fusion.times());
  } catch (const std::exception& e) {
    // A frame that cannot go out is lost; the pipeline and the stream go on.
    spdlog::error("frame {} not published: {}", frame.index, e.what());
  }
}

void Pipeline::composite(const source::RgbdFrame& frame, const fusion::KinectFusion& fusion) {
#ifdef ARSIM_HAVE_VIDEO
  if (!video_) return;
  try {
    video_->process(frame, fusion, sim_.get(), session_.get());
  } catch (const std::exception& e) {
    spdlog::error("frame {} not rendered: {}", frame.index, e.what());
  }
#else
  (void)frame, (void)fusion;
#endif
}

void Pipeline::print_progress(const RunProgress& p) {
  if (config_.quiet) return;
  const bool last = p.total && p.frames_done == *p.total;
  if (!tty_ && !last && p.frames_done - last_printed_ < 50) return;
  last_printed_ = p.frames_done;
  char buf[200];
  std::snprintf(buf, sizeof buf, "frame %d%s  %.1f fps  tracked %d  lost %d  skipped %d", p.frames_done,
                p.total ? ("/" + std::to_string(*p.total)).c_str() : "", p.fps, p.tracked, p.lost, p.skipped);
  std::cerr << (tty_ ? "\r" : "") << buf << (tty_ ? "   " : "\n") << std::flush;
}

// The video's last pictures and the stream's final stats; the recording is closed.
int Pipeline::close_outputs(const RunResult& result) {
  int status = 0;
#ifdef ARSIM_HAVE_VIDEO
  if (video_) {
    try {
      video_->finish(session_.get());
      if (!config_.video.file.empty())
        spdlog::info("video: {} frames -> {}", video_->frames_written(), config_.video.file);
    } catch (const std::exception& e) {
      std::cerr << "arsim-server: " << e.what() << "\n";
      status = 1;
    }
  }
#endif
  if (session_) {
    try {
      session_->finish(result.fusion ? result.fusion->times() : StageTimes{});
    } catch (const std::exception& e) {
      std::cerr << "arsim-server: " << e.what() << "\n";
      status = 1;
    }
  }
  return status;
}

// The evaluation against the source's ground truth and the files asked for.
int Pipeline::write_outputs(const RunResult& result) {
  const OutputFiles& out = config_.outputs;
  RunEvaluation ev;
  std::vector<io::StampedPose> truth;
  try {
    truth = source_->ground_truth();
  } catch (const std::exception& e) {
    spdlog::warn("ground truth unavailable: {}", e.what());
  }
  if (!truth.empty() && result.trajectory.size() >= 3) {
    try {
      ev.ate = eval::absolute_trajectory_error(result.trajectory, truth);
      spdlog::info("ATE RMSE {:.2f} cm over {} poses (max {:.2f} cm)", ev.ate->rmse_m * 100, ev.ate->pairs,
                   ev.ate->max_m * 100);
    } catch (const std::exception& e) {
      spdlog::warn("ATE not computed: {}", e.what());
    }
  }
  try {
    if (!out.trajectory.empty()) io::write_tum_trajectory(out.trajectory, result.trajectory);
    if (!out.groundtruth.empty()) {
      if (truth.empty())
        spdlog::warn("--groundtruth: source {} has no ground truth", config_.server.source);
      else
        io::write_tum_trajectory(out.groundtruth, truth);
    }
    if (!out.mesh.empty() && result.fusion) {
      const auto t0 = std::chrono::steady_clock::now();
      const Mesh mesh = result.fusion->volume().extract_mesh();
      const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      io::write_ply(out.mesh, mesh);
      spdlog::info("mesh: {} vertices, {} triangles in {:.0f} ms -> {}", mesh.vertex_count(), mesh.triangle_count(), ms,
                   out.mesh);
      const std::string& uri = config_.server.source;
      if (uri.rfind("synthetic", 0) == 0 && ev.ate) {
        const auto colon = uri.find(':');
        const auto* scene = synthetic::find_builtin_scene(colon == std::string::npos ? "room" : uri.substr(colon + 1));
        if (scene) {
          ev.surface =
              eval::mesh_surface_error(mesh, scene->scene, eval::first_pose_alignment(result.trajectory, truth));
          spdlog::info("mesh distance to the true surface: mean {:.2f} mm, p95 {:.2f} mm", ev.surface->mean_m * 1000,
                       ev.surface->p95_m * 1000);
        }
      }
    }
    if (!out.stats.empty()) {
      std::ofstream f(out.stats);
      if (!f) throw std::runtime_error(out.stats + ": cannot write stats");
      f << stats_json(result, ev, to_json(config_.server), pipeline_times()).dump(2) << "\n";
    }
  } catch (const std::exception& e) {
    std::cerr << "arsim-server: " << e.what() << "\n";
    return 1;
  }
  return 0;
}

void Pipeline::print_summary(const RunResult& result) const {
  std::cout << "frames: read " << result.read << ", processed " << result.processed << ", tracked " << result.tracked
            << ", lost " << result.lost << ", skipped " << result.skipped << ", dropped by capture "
            << result.capture_dropped << " in " << result.wall_seconds << " s\n";
  if (!result.lost_episodes.empty()) {
    int recovered = 0, longest = 0;
    for (const auto& e : result.lost_episodes) recovered += e.recovered, longest = std::max(longest, e.frames);
    std::cout << "tracking: lost " << result.lost_episodes.size() << " times, recovered " << recovered << ", longest "
              << longest << " frames\n";
  }
  print_timing_table(std::cout, all_stage_times(result));
  if (sim_) {
    const auto& st = sim_->solver().last_stats();
    std::cout << "solver: " << sim_->frames() << " frames, " << sim_->spawned() << " objects spawned, "
              << sim_->refused() << " refused, " << st.particles << " particles (" << st.awake_particles << " awake, "
              << st.retired_particles << " retired)"
              << (config_.dump_dir.empty() ? "" : ", particles in " + config_.dump_dir) << "\n";
    print_timing_table(std::cout, sim_->times());
  }
#ifdef ARSIM_HAVE_VIDEO
  if (video_) print_timing_table(std::cout, video_->times());
#endif
  // What a user feels: from a frame's capture to its stages done (and, in
  // the stream's table, to its state and video published).
  print_timing_table(std::cout, latency_);
  if (session_) {
    const wire::StreamCounters c = session_->counters();
    uint64_t published = 0, dropped = 0;
    for (const auto& [topic, n] : c.published) published += n;
    for (const auto& [what, n] : c.dropped) dropped += n;
    std::cout << "stream: " << published << " messages published, " << dropped << " dropped, "
              << session_->commands_served() << " commands served, " << session_->commands_refused() + c.malformed
              << " refused\n";
    print_timing_table(std::cout, session_->times());
  }
}

}  // namespace arsim
