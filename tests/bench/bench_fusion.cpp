// arsim-bench-fusion: what accuracy costs in time. Sweeps voxel size over one
// fixed volume and ICP iterations, runs the pipeline for each setting, and
// reports trajectory error (ATE), surface error (synthetic scenes) and the
// median milliseconds of every stage, as JSON and as a Markdown table.
#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <sstream>

#include "config.h"
#include "core/backend.h"
#include "eval/ate.h"
#include "eval/surface_error.h"
#include "fusion_runner.h"
#include "report.h"
#include "synthetic/room.h"

namespace {

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, sep))
    if (!item.empty()) out.push_back(item);
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace arsim;
  CLI::App app{"arsim-bench-fusion: accuracy against time for KinectFusion settings"};
  std::string config_file, source = "synthetic:room", voxels = "0.016,0.008,0.004", icp = "10,5,4;4,3,2;2,1,1";
  std::string json_out, md_out, variants_file, split_at, drop;
  float volume_size = 2.048f;
  int frames = 60;
  app.add_option("--config", config_file, "base configuration (JSON); the sweep overrides volume and ICP");
  app.add_option("--source", source, "source URI (default synthetic:room)");
  app.add_option("--frames", frames, "frames per run (0 = all)");
  app.add_option("--volume-size", volume_size, "edge of the cubic volume in metres, the same for every voxel size");
  app.add_option("--voxel-sizes", voxels, "comma-separated voxel edges in metres");
  app.add_option("--icp-iterations", icp, "semicolon-separated fine,middle,coarse iteration triples");
  app.add_option("--variants", variants_file,
                 "JSON array of {\"name\": ..., \"config\": {...}} applied over the base configuration, one run each "
                 "(instead of the voxel/ICP sweep)");
  app.add_option("--split-at", split_at,
                 "comma-separated frame indices where the trajectory is cut; the ATE of each part is reported too "
                 "(each part aligned on its own)");
  app.add_option("--drop", drop, "FIRST:COUNT: throw away COUNT frames from frame FIRST on, a fast motion as the "
                                 "tracker sees it; the table reports how tracking recovered");
  app.add_option("--json", json_out, "write all results as JSON");
  app.add_option("--markdown", md_out, "write the results table as Markdown");
  CLI11_PARSE(app, argc, argv);

  ServerConfig base;
  try {
    if (!config_file.empty()) base = load_config_file(config_file);
    base.source = source;
    base.frames = frames;
  } catch (const std::exception& e) {
    std::cerr << "arsim-bench-fusion: " << e.what() << "\n";
    return 2;
  }
  std::vector<int> splits;
  int drop_first = 0, drop_count = 0;
  try {
    for (const std::string& v : split(split_at, ',')) {
      std::size_t used = 0;
      const int at = std::stoi(v, &used);
      if (used != v.size() || at < 0) throw std::invalid_argument("--split-at: '" + v + "' is not a frame index");
      splits.push_back(at);
    }
    if (!drop.empty()) {
      const auto parts = split(drop, ':');
      std::size_t used0 = 0, used1 = 0;
      if (parts.size() == 2) {
        drop_first = std::stoi(parts[0], &used0);
        drop_count = std::stoi(parts[1], &used1);
      }
      if (parts.size() != 2 || used0 != parts[0].size() || used1 != parts[1].size() || drop_first < 0 ||
          drop_count < 0)
        throw std::invalid_argument("--drop: expected FIRST:COUNT, two frame counts >= 0, got '" + drop + "'");
    }
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    std::cerr << "arsim-bench-fusion: "
              << (what.rfind("--", 0) == 0 ? what : "--split-at/--drop: '" + split_at + "' / '" + drop + "' is not a number")
              << "\n";
    return 2;
  } catch (const std::out_of_range&) {
    std::cerr << "arsim-bench-fusion: --split-at/--drop: a number is out of range\n";
    return 2;
  }
  const std::string scene_name = source.rfind("synthetic:", 0) == 0 ? source.substr(10) : "";
  const synthetic::BuiltinScene* scene = scene_name.empty() ? nullptr : synthetic::find_builtin_scene(scene_name);

  nlohmann::json results = nlohmann::json::array();
  std::ostringstream md;
  md << "| run | voxel mm | dims | ICP iters | ATE cm | " << (splits.empty() ? "" : "parts ATE cm | ")
     << "surface err mm | lost (longest run, recovered) | preprocess ms | track ms | integrate ms | "
        "raycast ms | track+integrate+raycast ms | volumes MiB (blocks stored) |\n|---|---|---|---|---|"
     << (splits.empty() ? "" : "---|") << "---|---|---|---|---|---|---|---|\n";
  std::cerr << "backend " << backend::name() << ": " << backend::device_description() << "\n";
  // Each run: a label for the table and the configuration it uses.
  std::vector<std::pair<std::string, ServerConfig>> runs;
  try {
    if (!variants_file.empty()) {
      std::ifstream f(variants_file);
      if (!f) throw ConfigError(variants_file + ": cannot open");
      const nlohmann::json v = nlohmann::json::parse(f);
      if (!v.is_array()) throw ConfigError(variants_file + ": expected an array of {name, config}");
      for (const auto& item : v) {
        ServerConfig c = base;
        apply_json(c, item.at("config"));
        runs.emplace_back(item.at("name").get<std::string>(), c);
      }
    } else {
      for (const std::string& vs : split(voxels, ',')) {
        for (const std::string& it : split(icp, ';')) {
          ServerConfig c = base;
          const float voxel = std::stof(vs);
          const int n = int(std::lround(volume_size / voxel));
          c.fusion.volume.dims = Int3{n, n, n};
          c.fusion.volume.voxel_size_m = voxel;
          // The band must span a few voxels for the raycast's normals.
          c.fusion.volume.integration.truncation_m = std::max(c.fusion.volume.integration.truncation_m, 3.0f * voxel);
          const auto iters = split(it, ',');
          if (iters.size() != 3) throw ConfigError("--icp-iterations: '" + it + "' is not a fine,middle,coarse triple");
          for (int i = 0; i < 3; ++i) c.fusion.tracking.iterations[i] = std::stoi(iters[i]);
          runs.emplace_back("voxel " + vs + " m, ICP " + it, c);
        }
      }
    }
  } catch (const std::exception& e) {
    std::cerr << "arsim-bench-fusion: " << e.what() << "\n";
    return 2;
  }

  for (const auto& [label, c] : runs) {
    try {
      validate(c);
      auto src = source::open_source(c.source, c.source_options);
      RunOptions o;
      o.max_frames = c.frames;
      o.initial_pose_from_groundtruth = c.initial_pose == "groundtruth";
      o.drop_first = drop_first;
      o.drop_count = drop_count;
      RunResult r = run_fusion(*src, c.fusion, o);
      RunEvaluation ev;
      const auto truth = src->ground_truth();
      if (!truth.empty() && r.trajectory.size() >= 3) ev.ate = eval::absolute_trajectory_error(r.trajectory, truth);
      if (scene && ev.ate)
        ev.surface = eval::mesh_surface_error(r.fusion->volume().extract_mesh(), scene->scene, eval::first_pose_alignment(r.trajectory, truth));
      const StageTimes t = all_stage_times(r);
      auto ms = [&](const char* s) { return t.summary(s).median_ms; };
      const double core = ms("track") + ms("integrate") + ms("raycast");
      const auto& vol = c.fusion.volume;
      const auto& its = c.fusion.tracking.iterations;
      nlohmann::json j = stats_json(r, ev, to_json(c));
      j["label"] = label;
      std::string parts_cell;
      if (!splits.empty() && ev.ate) {
        // Cut by source frame index: each part holds the poses of its frames.
        std::vector<int> cuts = splits;
        cuts.push_back(1 << 30);
        std::size_t k = 0;
        int begin = 0;
        nlohmann::json parts = nlohmann::json::array();
        for (int end : cuts) {
          std::vector<io::StampedPose> est;
          for (; k < r.frames.size() && r.frames[k].index < end; ++k)
            if (r.frames[k].report.state == fusion::TrackState::First ||
                r.frames[k].report.state == fusion::TrackState::Tracked)
              est.push_back({r.frames[k].timestamp, r.frames[k].report.pose});
          if (est.size() >= 3) {
            const auto a = eval::absolute_trajectory_error(est, truth);
            parts.push_back({{"first_index", begin}, {"pairs", a.pairs}, {"rmse_m", a.rmse_m}});
            char cell[32];
            std::snprintf(cell, sizeof cell, "%s%.3f", parts_cell.empty() ? "" : " / ", a.rmse_m * 100);
            parts_cell += cell;
          }
          begin = end;
        }
        j["ate_parts"] = parts;
      }
      const auto& tr = j["tracking"];
      char lost_cell[96];
      std::snprintf(lost_cell, sizeof lost_cell, "%d (%d, %d of %zu)", r.lost, tr["longest_lost_frames"].get<int>(),
                    tr["recoveries"].get<int>(), r.lost_episodes.size());
      j["track_integrate_raycast_ms"] = core;
      results.push_back(j);
      // What the volume and the tracking model hold: a dense grid all its
      // voxels, a hashed one its pool and table (and the blocks in use).
      const fusion::TsdfVolume& volume = r.fusion->volume();
      const fusion::TsdfVolume& model = r.fusion->tracking_model();
      std::size_t bytes = volume.memory_bytes(), blocks = volume.use().blocks;
      if (&model != &volume) bytes += model.memory_bytes(), blocks += model.use().blocks;
      char memory_cell[64];
      if (vol.kind == fusion::VolumeKind::Hashed)
        std::snprintf(memory_cell, sizeof memory_cell, "%.0f (%zu)", double(bytes) / (1 << 20), blocks);
      else
        std::snprintf(memory_cell, sizeof memory_cell, "%.0f", double(bytes) / (1 << 20));
      char dims_cell[48];
      if (vol.kind == fusion::VolumeKind::Hashed) std::snprintf(dims_cell, sizeof dims_cell, "hashed");
      else std::snprintf(dims_cell, sizeof dims_cell, "%dx%dx%d", vol.dims.x, vol.dims.y, vol.dims.z);
      char row[900];
      std::snprintf(row, sizeof row, "| %s | %.1f | %s | %d,%d,%d | %s | %s%s%s | %s | %.2f | %.2f | %.2f | %.2f | %.2f | %s |\n",
                    label.c_str(), vol.voxel_size_m * 1000, dims_cell, its[0], its[1], its[2],
                    ev.ate ? std::to_string(ev.ate->rmse_m * 100).substr(0, 5).c_str() : "n/a",
                    parts_cell.c_str(), splits.empty() ? "" : " | ",
                    ev.surface ? std::to_string(ev.surface->mean_m * 1000).substr(0, 5).c_str() : "n/a", lost_cell,
                    ms("preprocess"), ms("track"), ms("integrate"), ms("raycast"), core, memory_cell);
      md << row;
      std::cerr << row;
    } catch (const std::exception& e) {
      std::cerr << "arsim-bench-fusion: " << label << ": " << e.what() << "\n";
      return 1;
    }
  }
  std::cout << "source: " << source << ", " << frames << " frames, volume " << volume_size << " m, backend "
            << backend::name() << " (" << backend::device_description() << ")\n\n"
            << md.str();
  if (!json_out.empty()) {
    std::ofstream f(json_out);
    f << nlohmann::json{{"source", source}, {"frames", frames}, {"volume_size_m", volume_size},
                        {"backend", backend::name()}, {"device", backend::device_description()}, {"runs", results}}
             .dump(2)
      << "\n";
  }
  if (!md_out.empty()) std::ofstream(md_out) << md.str();
  return 0;
}
