#include "source/seven_scenes_source.h"

#include <dirent.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>

#include "source/file_source_util.h"

namespace arsim::source {

Rigid3 read_seven_scenes_pose(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw SourceError(path + ": cannot open pose");
  double m[16];
  for (double& v : m)
    if (!(f >> v) || !std::isfinite(v)) throw SourceError(path + ": expected 16 finite numbers (4x4 pose)");
  Rigid3 T;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) T.R(r, c) = float(m[4 * r + c]);
  }
  T.t = Vec3{float(m[3]), float(m[7]), float(m[11])};
  if (std::fabs(m[12]) > 1e-6 || std::fabs(m[13]) > 1e-6 || std::fabs(m[14]) > 1e-6 || std::fabs(m[15] - 1) > 1e-6)
    throw SourceError(path + ": last row of the pose must be 0 0 0 1");
  return T;
}

SevenScenesSource::SevenScenesSource(const std::string& dir, const SourceOptions& options)
    : DatasetSource(dir, options.depth_units_per_metre.value_or(1000.0)) {
  if (!is_directory(dir)) throw SourceError("7scenes:" + dir + ": not a directory");
  if (!(units_per_metre_ > 0)) throw SourceError("7scenes:" + dir + ": depth units per metre must be positive");
  intrinsics_ = Intrinsics{585.0f, 585.0f, 320.0f, 240.0f, 640, 480};
  const std::string kfile = join_path(dir, "camera-intrinsics.txt");
  if (is_file(kfile)) {
    std::ifstream f(kfile);
    double K[9];
    for (double& v : K)
      if (!(f >> v)) throw SourceError(kfile + ": expected a 3x3 matrix");
    intrinsics_.fx = float(K[0]), intrinsics_.cx = float(K[2]), intrinsics_.fy = float(K[4]), intrinsics_.cy = float(K[5]);
  }
  if (options.intrinsics) intrinsics_ = *options.intrinsics;

  DIR* d = ::opendir(dir.c_str());
  if (!d) throw SourceError("7scenes:" + dir + ": cannot list directory");
  while (dirent* e = ::readdir(d)) {
    int n = 0;
    char tail[32] = {};
    if (std::sscanf(e->d_name, "frame-%d.%31s", &n, tail) == 2 && std::string(tail) == "depth.png") frames_.push_back(n);
  }
  ::closedir(d);
  std::sort(frames_.begin(), frames_.end());
  if (frames_.empty()) throw SourceError("7scenes:" + dir + ": no frame-NNNNNN.depth.png files");
}

std::string SevenScenesSource::stem(int n) const {
  char buf[32];
  std::snprintf(buf, sizeof buf, "frame-%06d", n);
  return join_path(dir_, buf);
}

std::string SevenScenesSource::describe() const {
  return "7-Scenes " + dir_ + " (" + std::to_string(frames_.size()) + " frames, fx " +
         std::to_string(intrinsics_.fx).substr(0, 5) + ")";
}

std::vector<io::StampedPose> SevenScenesSource::ground_truth() const {
  std::vector<io::StampedPose> out;
  for (int n : frames_) {
    const std::string p = stem(n) + ".pose.txt";
    if (!is_file(p)) continue;
    out.push_back({n / kFps, read_seven_scenes_pose(p)});
  }
  return out;
}

SourceStep SevenScenesSource::read_frame(std::size_t position) const {
  const int n = frames_[position];
  RgbdFrame f;
  f.index = int(position);
  f.timestamp = n / kFps;
  f.intrinsics = intrinsics_;
  const std::string base = stem(n);
  std::string err = read_depth(base + ".depth.png", {65535}, f);
  if (!err.empty()) return SourceStep::skipped(err);
  err = read_color(base + ".color.jpg", f);
  f.color_registered = false;
  if (!err.empty()) return SourceStep::skipped(err);
  if (is_file(base + ".pose.txt")) {
    try {
      f.ground_truth = read_seven_scenes_pose(base + ".pose.txt");
    } catch (const SourceError& e) {
      return SourceStep::skipped(e.what());
    }
  }
  return SourceStep::of(std::move(f));
}

}  // namespace arsim::source
