#include "command_line.h"

#include <spdlog/spdlog.h>

#include <CLI/CLI.hpp>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "wire/serve_flags.h"

namespace arsim {
namespace {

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

std::optional<int> parse_command_line(int argc, char** argv, PipelineConfig& config) {
  CLI::App app{"arsim-server: fuses an RGB-D stream into a 3D model of the room (KinectFusion)"};
  std::string config_file, source;
  int frames = -1;
  bool loop = false, realtime = false, no_stream = false, print_config = false;
  std::string voxel_size, dims, center, icp_iterations, intrinsics, tum_camera, initial_pose, recovery, truncation;
  std::string depth_units, max_depth, freenect_lib;
  StreamSettings& stream = config.stream;
  VideoRequest& video = config.video;
  OutputFiles& outputs = config.outputs;
  std::string encoding = "fixed16";
  app.add_option("--config", config_file, "JSON configuration file (docs/configuration.md)");
  app.add_option("--source", source,
                 "kinect[:INDEX] | fakenect:DIR | tum:DIR | 7scenes:DIR | synthetic:NAME (default synthetic:room)");
  app.add_option("--frames", frames, "stop after N frames (0 = until the source ends)");
  app.add_flag("--loop", loop, "restart a recorded source when it ends");
  app.add_flag("--realtime", realtime,
               "replay a recorded source at its recorded pace, dropping the frames the pipeline is too busy for, as "
               "a live one");
  app.add_flag("--no-stream", no_stream, "run the pipeline without network");
  wire::ServeFlags serve;
  serve.add_to(app);
  app.add_option("--encoding", encoding,
                 "particle positions on the stream: fixed16 (6 bytes a particle), fixed16-zstd (the same values, "
                 "compressed) or float32")
      ->check(CLI::IsMember({"fixed16", "fixed16-zstd", "float32"}));
  app.add_option("--mesh-interval", stream.mesh_interval_s,
                 "seconds between updates of the fused mesh on the stream (0 = none)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--record", stream.record_file,
                 "write every published message to this MCAP file (also with --no-stream)");
  app.add_option(
      "--video", video.file,
      "write the composited camera view as H.264 in a fragmented MP4 (playable even if the server is killed)");
  app.add_flag("--stream-video", video.stream, "put the composited camera view on the stream's video topic (H.264)");
  app.add_option("--video-encoder", video.encoder,
                 "auto (h264_nvenc where the driver has it, else libx264), libx264 or h264_nvenc")
      ->check(CLI::IsMember({"auto", "libx264", "h264_nvenc"}));
  app.add_option("--video-gop", video.gop, "pictures between keyframes (default 30)")->check(CLI::Range(1, 600));
  app.add_option("--video-read-behind", video.read_behind,
                 "on: encode each picture while the GPU draws the next (its video a frame later, the drawing off the "
                 "CPU's path); off: in the frame it is drawn; auto: on unless the video is streamed")
      ->check(CLI::IsMember({"auto", "on", "off"}));
  app.add_option("--video-encode-thread", video.encode_thread,
                 "on (default): encode, write and publish each picture on a thread of its own while the next frame "
                 "is processed; off: in the frame it is drawn");
  app.add_flag("--render-spheres", video.spheres,
               "draw every particle as a sphere (debug view) instead of meshes and fluid");
  app.add_option("--trajectory", outputs.trajectory, "write the camera trajectory (TUM format, camera-to-world)");
  app.add_option("--groundtruth", outputs.groundtruth,
                 "write the source's true trajectory (TUM format), if it has one");
  app.add_option("--mesh", outputs.mesh, "write the marching-cubes mesh with colours (PLY)");
  app.add_option("--stats", outputs.stats, "write per-stage timings and frame counts (JSON)");
  app.add_option("--voxel-size", voxel_size, "voxel edge in metres");
  app.add_option("--volume-dims", dims, "voxels per axis: N or X,Y,Z");
  app.add_option("--volume-center", center, "volume centre in the first camera's frame, metres: X,Y,Z");
  app.add_option("--truncation", truncation, "TSDF truncation distance in metres");
  app.add_option("--icp-iterations", icp_iterations, "ICP iterations per level, fine to coarse: A,B,C");
  app.add_option("--intrinsics", intrinsics, "fx,fy,cx,cy[,width,height] overriding the source's");
  app.add_option("--depth-units", depth_units,
                 "depth units per metre overriding the source's (TUM 5000, 7-Scenes 1000)");
  app.add_option("--max-depth", max_depth, "ignore depth beyond this many metres");
  app.add_option("--tum-camera", tum_camera, "TUM intrinsics: fr1, fr2, fr3 or default (guessed from the folder name)");
  app.add_option("--initial-pose", initial_pose, "identity or groundtruth (start at the source's true first pose)");
  app.add_option("--recovery", recovery, "when tracking is lost: keep-last-good or reset");
  app.add_option("--freenect-lib", freenect_lib, "path of the libfreenect (or fakenect) library to load");
  app.add_flag("--print-config", print_config, "print the effective configuration as JSON and exit");
  app.add_flag("--quiet", config.quiet, "no progress line");
  app.add_option("--scene", config.scene_file,
                 "simulate the virtual objects of this scene file (docs/scenes.md) in the fused scene");
  app.add_flag("--solver-stage-times", config.solver_stage_times,
               "time each of the particle solver's stages on the device (slower: a timed frame is not replayed)");
  app.add_option("--dump-particles", config.dump_dir,
                 "write every frame's particles as PLY files into this folder (needs --scene)");
  CLI11_PARSE(app, argc, argv);

  spdlog::set_pattern("[%H:%M:%S.%e] [%^%l%$] %v");
  ServerConfig& cfg = config.server;
  try {
    if (!config_file.empty()) cfg = load_config_file(config_file, cfg);
    if (!source.empty()) cfg.source = source;
    if (frames >= 0) cfg.frames = frames;
    if (loop) cfg.loop = true;
    if (realtime) cfg.realtime = true;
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
    if (!depth_units.empty())
      cfg.source_options.depth_units_per_metre = parse_list<double>(depth_units, "--depth-units", 1, 1)[0];
    if (!tum_camera.empty()) cfg.source_options.tum_camera = tum_camera;
    if (!freenect_lib.empty()) cfg.source_options.freenect_library = freenect_lib;
    if (!initial_pose.empty()) cfg.initial_pose = initial_pose;
    if (!recovery.empty()) apply_json(cfg, {{"tracking", {{"recovery", recovery}}}});
    validate(cfg);
  } catch (const ConfigError& e) {
    std::cerr << "arsim-server: " << e.what() << "\n";
    return 2;
  }
  if (print_config) {
    std::cout << to_json(cfg).dump(2) << "\n";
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

  if (video.stream && no_stream) {
    std::cerr << "arsim-server: --stream-video needs the stream (drop --no-stream)\n";
    return 2;
  }
  if (!config.dump_dir.empty() && config.scene_file.empty()) {
    std::cerr << "arsim-server: --dump-particles needs --scene\n";
    return 2;
  }
  return std::nullopt;
}

}  // namespace arsim
