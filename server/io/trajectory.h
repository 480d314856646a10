#pragma once
// Camera trajectories in the TUM RGB-D format: one pose per line,
// "timestamp tx ty tz qx qy qz qw", camera-to-world; '#' starts a comment.
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/math.h"

namespace arsim::io {

struct StampedPose {
  double timestamp = 0;
  Rigid3 pose = rigid_identity();
};

struct TrajectoryError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// The rows of a TUM RGB-D text file (rgb.txt, depth.txt, groundtruth.txt)
// with their line numbers, comments and blank lines left out; nullopt when
// the file cannot be opened.
struct TextRow {
  int line;
  std::string text;
};
std::optional<std::vector<TextRow>> read_tum_rows(const std::string& path);

void write_tum_trajectory(const std::string& path, const std::vector<StampedPose>& poses);
std::vector<StampedPose> read_tum_trajectory(const std::string& path);

// Conversions between the rotation matrix and a unit quaternion (x, y, z, w).
Vec4 quaternion_from_rotation(const Mat3& R);
Mat3 rotation_from_quaternion(const Vec4& q);

}  // namespace arsim::io
