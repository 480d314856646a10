#include "source/tum_source.h"

#include <cmath>
#include <sstream>

#include "source/file_source_util.h"

namespace arsim::source {

namespace {

struct Stamped {
  double t;
  std::string file;
};

std::vector<Stamped> read_list(const std::string& path) {
  const auto rows = io::read_tum_rows(path);
  if (!rows) throw SourceError(path + ": cannot open (a TUM RGB-D folder needs rgb.txt and depth.txt)");
  std::vector<Stamped> out;
  for (const io::TextRow& row : *rows) {
    std::istringstream in(row.text);
    Stamped s;
    if (!(in >> s.t >> s.file))
      throw SourceError(path + ":" + std::to_string(row.line) + ": expected 'timestamp filename'");
    out.push_back(s);
  }
  if (out.empty()) throw SourceError(path + ": lists no frames");
  return out;
}

std::string guess_camera(const std::string& dir) {
  for (const char* c : {"1", "2", "3"}) {
    if (dir.find(std::string("freiburg") + c) != std::string::npos) return std::string("fr") + c;
    if (dir.find(std::string("fr") + c + "_") != std::string::npos) return std::string("fr") + c;
  }
  return "default";
}

}  // namespace

Intrinsics tum_camera_intrinsics(const std::string& camera) {
  Intrinsics k;
  k.width = 640;
  k.height = 480;
  if (camera == "fr1") k.fx = 517.3f, k.fy = 516.5f, k.cx = 318.6f, k.cy = 255.3f;
  else if (camera == "fr2") k.fx = 520.9f, k.fy = 521.0f, k.cx = 325.1f, k.cy = 249.7f;
  else if (camera == "fr3") k.fx = 535.4f, k.fy = 539.2f, k.cx = 320.1f, k.cy = 247.6f;
  else if (camera == "default") k.fx = 525.0f, k.fy = 525.0f, k.cx = 319.5f, k.cy = 239.5f;
  else throw SourceError("unknown TUM camera '" + camera + "' (expected fr1, fr2, fr3 or default)");
  return k;
}

TumSource::TumSource(const std::string& dir, const SourceOptions& options)
    : DatasetSource(dir, options.depth_units_per_metre.value_or(5000.0)) {
  if (!is_directory(dir)) throw SourceError("tum:" + dir + ": not a directory");
  camera_ = options.tum_camera.empty() ? guess_camera(dir) : options.tum_camera;
  intrinsics_ = options.intrinsics ? *options.intrinsics : tum_camera_intrinsics(camera_);
  if (!(units_per_metre_ > 0)) throw SourceError("tum:" + dir + ": depth units per metre must be positive");

  const auto depth = read_list(join_path(dir, "depth.txt"));
  const auto rgb = read_list(join_path(dir, "rgb.txt"));
  // Associate each depth image with the nearest colour image within 20 ms
  // (the benchmark's associate.py), each colour image used at most once.
  std::vector<bool> used(rgb.size(), false);
  std::size_t j = 0;
  for (const auto& d : depth) {
    while (j + 1 < rgb.size() && std::fabs(rgb[j + 1].t - d.t) <= std::fabs(rgb[j].t - d.t)) ++j;
    Entry e{d.t, join_path(dir, d.file), ""};
    if (std::fabs(rgb[j].t - d.t) < 0.02 && !used[j]) {
      e.color_file = join_path(dir, rgb[j].file);
      used[j] = true;
    }
    frames_.push_back(e);
  }
  const std::string gt = join_path(dir, "groundtruth.txt");
  if (is_file(gt)) {
    try {
      ground_truth_ = io::read_tum_trajectory(gt);
    } catch (const io::TrajectoryError& e) {
      throw SourceError(std::string("tum:") + dir + ": " + e.what());
    }
  }
}

std::string TumSource::describe() const {
  return "TUM RGB-D " + dir_ + " (" + std::to_string(frames_.size()) + " frames, camera " + camera_ + ", " +
         std::to_string(int(units_per_metre_)) + " units/m" + (ground_truth_.empty() ? "" : ", ground truth") + ")";
}

SourceStep TumSource::read_frame(std::size_t position) const {
  const Entry& e = frames_[position];
  RgbdFrame f;
  f.index = int(position);
  f.timestamp = e.depth_time;
  f.intrinsics = intrinsics_;
  std::string err = read_depth(e.depth_file, {}, f);
  if (!err.empty()) return SourceStep::skipped(err);
  if (e.color_file.empty()) return SourceStep::skipped(e.depth_file + ": no colour image within 20 ms");
  err = read_color(e.color_file, f);
  if (!err.empty()) return SourceStep::skipped(err);
  // Ground truth of this frame: the nearest sample within 20 ms.
  double best = 0.02;
  for (const auto& p : ground_truth_) {
    const double dt = std::fabs(p.timestamp - e.depth_time);
    if (dt < best) best = dt, f.ground_truth = p.pose;
  }
  return SourceStep::of(std::move(f));
}

}  // namespace arsim::source
