// arsim-server: runs the pipeline on an RGB-D source.
#include <algorithm>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <sstream>
#include <thread>

#include "arsim_version.h"
#include "config.h"
#include "core/backend.h"
#include "eval/ate.h"
#include "eval/surface_error.h"
#include "fusion_runner.h"
#include "io/ply.h"
#include "io/trajectory.h"
#include "report.h"
#include "sim_runner.h"
#include "stream_session.h"
#include "synthetic/room.h"
#include "wire/serve_flags.h"
#ifdef ARSIM_HAVE_VIDEO
#include "video_output.h"
#endif

namespace {

std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop.store(true); }

template <class T>
std::vector<T> parse_list(const std::string& s, const std::string& what, std::size_t n_min, std::size_t n_max) {
  std::vector<T> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) {
    std::istringstream in(item);
    T v;
    if (!(in >> v) || !in.eof()) throw arsim::ConfigError(what + ": '" + item + "' is not a number");
    out.push_back(v);
  }
  if (out.size() < n_min || out.size() > n_max)
    throw arsim::ConfigError(what + ": expected " + std::to_string(n_min) +
                             (n_max != n_min ? "-" + std::to_string(n_max) : "") + " comma-separated values");
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace arsim;
  CLI::App app{"arsim-server: fuses an RGB-D stream into a 3D model of the room (KinectFusion)"};
  std::string config_file, source, trajectory_file, groundtruth_file, mesh_file, stats_file, scene_file, dump_dir;
  int frames = -1;
  bool loop = false, no_stream = false, print_config = false, quiet = false, solver_stage_times = false;
  std::string voxel_size, dims, center, icp_iterations, intrinsics, tum_camera, initial_pose, recovery, truncation;
  std::string depth_units, max_depth, freenect_lib;
  StreamSettings stream;
  std::string encoding = "fixed16";
  std::string video_file, video_encoder = "auto", video_read_behind = "auto";
  bool stream_video = false, render_spheres = false;
  int video_gop = 30;
  app.add_option("--config", config_file, "JSON configuration file (docs/configuration.md)");
  app.add_option("--source", source,
                 "kinect[:INDEX] | fakenect:DIR | tum:DIR | 7scenes:DIR | synthetic:NAME (default synthetic:room)");
  app.add_option("--frames", frames, "stop after N frames (0 = until the source ends)");
  app.add_flag("--loop", loop, "restart a recorded source when it ends");
  app.add_flag("--no-stream", no_stream, "run the pipeline without network");
  wire::ServeFlags serve;
  serve.add_to(app);
  app.add_option("--encoding", encoding,
                 "particle positions on the stream: fixed16 (6 bytes a particle), fixed16-zstd (the same values, "
                 "compressed) or float32")
      ->check(CLI::IsMember({"fixed16", "fixed16-zstd", "float32"}));
  app.add_option("--mesh-interval", stream.mesh_interval_s, "seconds between updates of the fused mesh on the stream (0 = none)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--record", stream.record_file, "write every published message to this MCAP file (also with --no-stream)");
  app.add_option("--video", video_file, "write the composited camera view as H.264 in a fragmented MP4 (playable even if the server is killed)");
  app.add_flag("--stream-video", stream_video, "put the composited camera view on the stream's video topic (H.264)");
  app.add_option("--video-encoder", video_encoder, "auto (h264_nvenc where the driver has it, else libx264), libx264 or h264_nvenc")
      ->check(CLI::IsMember({"auto", "libx264", "h264_nvenc"}));
  app.add_option("--video-gop", video_gop, "pictures between keyframes (default 30)")->check(CLI::Range(1, 600));
  app.add_option("--video-read-behind", video_read_behind,
                 "on: encode each picture while the GPU draws the next (its video a frame later, the drawing off the "
                 "CPU's path); off: in the frame it is drawn; auto: on unless the video is streamed")
      ->check(CLI::IsMember({"auto", "on", "off"}));
  app.add_flag("--render-spheres", render_spheres, "draw every particle as a sphere (debug view) instead of meshes and fluid");
  app.add_option("--trajectory", trajectory_file, "write the camera trajectory (TUM format, camera-to-world)");
  app.add_option("--groundtruth", groundtruth_file, "write the source's true trajectory (TUM format), if it has one");
  app.add_option("--mesh", mesh_file, "write the marching-cubes mesh with colours (PLY)");
  app.add_option("--stats", stats_file, "write per-stage timings and frame counts (JSON)");
  app.add_option("--voxel-size", voxel_size, "voxel edge in metres");
  app.add_option("--volume-dims", dims, "voxels per axis: N or X,Y,Z");
  app.add_option("--volume-center", center, "volume centre in the first camera's frame, metres: X,Y,Z");
  app.add_option("--truncation", truncation, "TSDF truncation distance in metres");
  app.add_option("--icp-iterations", icp_iterations, "ICP iterations per level, fine to coarse: A,B,C");
  app.add_option("--intrinsics", intrinsics, "fx,fy,cx,cy[,width,height] overriding the source's");
  app.add_option("--depth-units", depth_units, "depth units per metre overriding the source's (TUM 5000, 7-Scenes 1000)");
  app.add_option("--max-depth", max_depth, "ignore depth beyond this many metres");
  app.add_option("--tum-camera", tum_camera, "TUM intrinsics: fr1, fr2, fr3 or default (guessed from the folder name)");
  app.add_option("--initial-pose", initial_pose, "identity or groundtruth (start at the source's true first pose)");
  app.add_option("--recovery", recovery, "when tracking is lost: keep-last-good or reset");
  app.add_option("--freenect-lib", freenect_lib, "path of the libfreenect (or fakenect) library to load");
  app.add_flag("--print-config", print_config, "print the effective configuration as JSON and exit");
  app.add_flag("--quiet", quiet, "no progress line");
  app.add_option("--scene", scene_file, "simulate the virtual objects of this scene file (docs/scenes.md) in the fused scene");
  app.add_flag("--solver-stage-times", solver_stage_times,
               "time each of the particle solver's stages on the device (slower: a timed frame is not replayed)");
  app.add_option("--dump-particles", dump_dir, "write every frame's particles as PLY files into this folder (needs --scene)");
  CLI11_PARSE(app, argc, argv);

  spdlog::set_pattern("[%H:%M:%S.%e] [%^%l%$] %v");
  ServerConfig cfg;
  try {
    if (!config_file.empty()) cfg = load_config_file(config_file, cfg);
    if (!source.empty()) cfg.source = source;
    if (frames >= 0) cfg.frames = frames;
    if (loop) cfg.loop = true;
    auto& v = cfg.fusion.volume;
    if (!voxel_size.empty()) v.voxel_size_m = parse_list<float>(voxel_size, "--voxel-size", 1, 1)[0];
    if (!dims.empty()) {
      const auto d = parse_list<int>(dims, "--volume-dims", 1, 3);
      v.dims = d.size() == 1 ? Int3{d[0], d[0], d[0]} : Int3{d[0], d.at(1), d.at(2)};
      if (d.size() == 2) throw ConfigError("--volume-dims: expected N or X,Y,Z");
    }
    if (!center.empty()) {
      const auto c = parse_list<float>(center, "--volume-center", 3, 3);
      cfg.fusion.volume_center_in_first_camera = Vec3{c[0], c[1], c[2]};
    }
    if (!truncation.empty()) v.integration.truncation_m = parse_list<float>(truncation, "--truncation", 1, 1)[0];
    if (!max_depth.empty()) v.integration.max_depth_m = parse_list<float>(max_depth, "--max-depth", 1, 1)[0];
    if (!icp_iterations.empty()) {
      const auto it = parse_list<int>(icp_iterations, "--icp-iterations", 3, 3);
      cfg.fusion.tracking.iterations = {it[0], it[1], it[2]};
    }
    if (!intrinsics.empty()) {
      const auto k = parse_list<float>(intrinsics, "--intrinsics", 4, 6);
      if (k.size() == 5) throw ConfigError("--intrinsics: expected fx,fy,cx,cy or fx,fy,cx,cy,width,height");
      cfg.source_options.intrinsics =
          Intrinsics{k[0], k[1], k[2], k[3], k.size() == 6 ? int(k[4]) : 640, k.size() == 6 ? int(k[5]) : 480};
    }
    if (!depth_units.empty()) cfg.source_options.depth_units_per_metre = parse_list<double>(depth_units, "--depth-units", 1, 1)[0];
    if (!tum_camera.empty()) cfg.source_options.tum_camera = tum_camera;
    if (!freenect_lib.empty()) cfg.source_options.freenect_library = freenect_lib;
    if (!initial_pose.empty()) cfg.initial_pose = initial_pose;
    if (!recovery.empty()) apply_json(cfg, {{"tracking", {{"recovery", recovery}}}});
    validate(cfg);
  } catch (const ConfigError& e) {
    std::cerr << "arsim-server: " << e.what() << "\n";
    return 2;
  }
  const nlohmann::json effective = to_json(cfg);
  if (print_config) {
    std::cout << effective.dump(2) << "\n";
    return 0;
  }
  stream.encoding = encoding == "float32"        ? v1::PARTICLE_ENCODING_FLOAT32
                    : encoding == "fixed16-zstd" ? v1::PARTICLE_ENCODING_FIXED16_ZSTD
                                                 : v1::PARTICLE_ENCODING_FIXED16;
  stream.serve = !no_stream;
  try {
    serve.check();
  } catch (const std::invalid_argument& e) {
    std::cerr << "arsim-server: " << e.what() << "\n";
    return 2;
  }
  stream.bind_address = serve.bind;
  stream.stream_port = serve.stream_port;
  stream.command_port = serve.command_port;
  stream.curve_key_file = serve.curve_key_file;
  stream.allow_dir = serve.allow_dir;

  if (stream_video && no_stream) {
    std::cerr << "arsim-server: --stream-video needs the stream (drop --no-stream)\n";
    return 2;
  }
#ifndef ARSIM_HAVE_VIDEO
  if (!video_file.empty() || stream_video) {
    std::cerr << "arsim-server: this build has no video (it needs libepoxy, EGL and FFmpeg's libavcodec at build time)\n";
    return 2;
  }
#endif
  if (!dump_dir.empty() && scene_file.empty()) {
    std::cerr << "arsim-server: --dump-particles needs --scene\n";
    return 2;
  }
  std::unique_ptr<SimRunner> sim;
  std::unique_ptr<StreamSession> session;
  // Without a scene file nothing says which way is down: the first camera's
  // y axis (down in its image) is, for a camera held level.
  const bool gravity_from_camera = scene_file.empty();
  try {
    // A server that streams always simulates: clients spawn into it.
    if (!scene_file.empty()) sim = std::make_unique<SimRunner>(load_scene_file(scene_file), dump_dir);
    else if (stream.serve) sim = std::make_unique<SimRunner>(SceneSpec{}, "");
    if (sim && solver_stage_times) sim->set_stage_timers(true);

    if (stream.serve || !stream.record_file.empty()) session = std::make_unique<StreamSession>(stream, cfg.source, sim.get());
  } catch (const std::exception& e) {
    std::cerr << "arsim-server: " << e.what() << "\n";
    return 2;
  }

  spdlog::info("arsim-server {} on {} ({})", ARSIM_VERSION, backend::name(), backend::device_description());
  spdlog::info("effective configuration: {}", effective.dump());

  std::unique_ptr<source::RgbdSource> src;
  try {
    src = source::open_source(cfg.source, cfg.source_options);
  } catch (const std::exception& e) {
    std::cerr << "arsim-server: cannot open source: " << e.what() << "\n";
    return 1;
  }
  spdlog::info("source: {}", src->describe());
  if (session) session->set_source(src.get());
#ifdef ARSIM_HAVE_VIDEO
  std::unique_ptr<VideoOutput> video;
  if (!video_file.empty() || stream_video) {
    try {
      VideoSettings vs;
      vs.file = video_file;
      vs.stream = stream_video;
      vs.encoder.encoder = video_encoder;
      vs.encoder.gop = video_gop;
      vs.read_behind = video_read_behind == "on" || (video_read_behind == "auto" && !stream_video);
      vs.render.particles_as_spheres = render_spheres;
      const Intrinsics k = src->intrinsics();
      video = std::make_unique<VideoOutput>(vs, k.width, k.height);
      spdlog::info("video: {}", video->describe());
      if (session && stream_video) session->set_keyframe_handler([&video] { video->request_keyframe(); });
      if (session) {
        session->add_stage_times(&video->render_times());
        session->add_stage_times(&video->encode_times());
      }
    } catch (const std::exception& e) {
      std::cerr << "arsim-server: no video: " << e.what() << "\n";
      return 2;
    }
  }
#endif

  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  // A blocked live source is woken from here, not from the signal handler.
  std::atomic<bool> done{false};
  std::thread watcher([&] {
    while (!done.load()) {
      if (g_stop.load()) {
        src->request_stop();
        break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
  });

  const bool tty = !quiet && ::isatty(STDERR_FILENO);
  RunOptions opt;
  opt.max_frames = cfg.frames;
  opt.loop = cfg.loop;
  opt.initial_pose_from_groundtruth = cfg.initial_pose == "groundtruth";
  opt.stop = &g_stop;
  opt.after_frame = [&](const source::RgbdFrame& f, const fusion::KinectFusion& kf, const fusion::FrameReport& rep) {
    if (sim && gravity_from_camera && sim->frames() == 0) sim->set_gravity_along(rotate(kf.pose(), Vec3{0, 1, 0}));
    if (session) session->serve_commands(kf);
    if (sim) sim->advance(f.timestamp, kf.volume());
    if (session) {
      try {
        session->publish_frame(f, kf, rep, kf.times());
      } catch (const std::exception& e) {
        // A frame that cannot go out is lost; the pipeline and the stream go on.
        spdlog::error("frame {} not published: {}", f.index, e.what());
      }
    }
#ifdef ARSIM_HAVE_VIDEO
    if (video) {
      try {
        video->process(f, kf, sim.get(), session.get());
      } catch (const std::exception& e) {
        spdlog::error("frame {} not rendered: {}", f.index, e.what());
      }
    }
#endif
  };
  int last_printed = 0;
  opt.progress = [&](const RunProgress& p) {
    if (quiet) return;
    const bool last = p.total && p.frames_done == *p.total;
    if (!tty && !last && p.frames_done - last_printed < 50) return;
    last_printed = p.frames_done;
    char buf[200];
    std::snprintf(buf, sizeof buf, "frame %d%s  %.1f fps  tracked %d  lost %d  skipped %d", p.frames_done,
                  p.total ? ("/" + std::to_string(*p.total)).c_str() : "", p.fps, p.tracked, p.lost, p.skipped);
    std::cerr << (tty ? "\r" : "") << buf << (tty ? "   " : "\n") << std::flush;
  };

  RunResult result;
  int rc = 0;
  try {
    result = run_fusion(*src, cfg.fusion, opt);
  } catch (const std::exception& e) {
    std::cerr << "\narsim-server: " << e.what() << "\n";
    rc = 1;
  }
  done.store(true);
  watcher.join();
#ifdef ARSIM_HAVE_VIDEO
  if (video) {
    try {
      video->finish(session.get());
      if (!video_file.empty()) spdlog::info("video: {} frames -> {}", video->frames_written(), video_file);
    } catch (const std::exception& e) {
      std::cerr << "arsim-server: " << e.what() << "\n";
      rc = 1;
    }
  }
#endif
  if (session) {
    try {
      session->finish(result.fusion ? result.fusion->times() : StageTimes{});
    } catch (const std::exception& e) {
      std::cerr << "arsim-server: " << e.what() << "\n";
      rc = 1;
    }
  }
  if (tty) std::cerr << "\n";
  if (rc) return rc;
  for (const auto& why : result.skip_reasons) spdlog::warn("skipped: {}", why);
  if (g_stop.load()) spdlog::info("stopped by signal after {} frames", result.read);

  RunEvaluation ev;
  std::vector<io::StampedPose> truth;
  try {
    truth = src->ground_truth();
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
    if (!trajectory_file.empty()) io::write_tum_trajectory(trajectory_file, result.trajectory);
    if (!groundtruth_file.empty()) {
      if (truth.empty()) spdlog::warn("--groundtruth: source {} has no ground truth", cfg.source);
      else io::write_tum_trajectory(groundtruth_file, truth);
    }
    if (!mesh_file.empty() && result.fusion) {
      const auto t0 = std::chrono::steady_clock::now();
      const Mesh mesh = result.fusion->volume().extract_mesh();
      const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      io::write_ply(mesh_file, mesh);
      spdlog::info("mesh: {} vertices, {} triangles in {:.0f} ms -> {}", mesh.vertex_count(), mesh.triangle_count(), ms,
                   mesh_file);
      if (cfg.source.rfind("synthetic", 0) == 0 && ev.ate) {
        const auto colon = cfg.source.find(':');
        const auto* scene = synthetic::find_builtin_scene(colon == std::string::npos ? "room" : cfg.source.substr(colon + 1));
        if (scene) {
          ev.surface = eval::mesh_surface_error(mesh, scene->scene, eval::first_pose_alignment(result.trajectory, truth));
          spdlog::info("mesh distance to the true surface: mean {:.2f} mm, p95 {:.2f} mm", ev.surface->mean_m * 1000,
                       ev.surface->p95_m * 1000);
        }
      }
    }
    if (!stats_file.empty()) {
      std::ofstream f(stats_file);
      if (!f) throw std::runtime_error(stats_file + ": cannot write stats");
      f << stats_json(result, ev, effective).dump(2) << "\n";
    }
  } catch (const std::exception& e) {
    std::cerr << "arsim-server: " << e.what() << "\n";
    rc = 1;
  }
  std::cout << "frames: read " << result.read << ", processed " << result.processed << ", tracked " << result.tracked
            << ", lost " << result.lost << ", skipped " << result.skipped << " in " << result.wall_seconds << " s\n";
  if (!result.lost_episodes.empty()) {
    int recovered = 0, longest = 0;
    for (const auto& e : result.lost_episodes) recovered += e.recovered, longest = std::max(longest, e.frames);
    std::cout << "tracking: lost " << result.lost_episodes.size() << " times, recovered " << recovered
              << ", longest " << longest << " frames\n";
  }
  print_timing_table(std::cout, all_stage_times(result));
  if (sim) {
    const auto& st = sim->solver().last_stats();
    std::cout << "solver: " << sim->frames() << " frames, " << sim->spawned() << " objects spawned, " << sim->refused()
              << " refused, " << st.particles << " particles (" << st.awake_particles << " awake, "
              << st.retired_particles << " retired)" << (dump_dir.empty() ? "" : ", particles in " + dump_dir) << "\n";
    print_timing_table(std::cout, sim->times());
  }
#ifdef ARSIM_HAVE_VIDEO
  if (video) print_timing_table(std::cout, video->times());
#endif
  if (session) {
    const wire::StreamCounters c = session->counters();
    uint64_t published = 0, dropped = 0;
    for (const auto& [topic, n] : c.published) published += n;
    for (const auto& [what, n] : c.dropped) dropped += n;
    std::cout << "stream: " << published << " messages published, " << dropped << " dropped, "
              << session->commands_served() << " commands served, " << session->commands_refused() + c.malformed
              << " refused\n";
    print_timing_table(std::cout, session->times());
  }
  return rc;
}
