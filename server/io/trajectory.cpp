#include "io/trajectory.h"

#include <Eigen/Geometry>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <sstream>

namespace arsim::io {

Vec4 quaternion_from_rotation(const Mat3& R) {
  Eigen::Matrix3d m;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) m(i, j) = R(i, j);
  Eigen::Quaterniond q(m);
  q.normalize();
  if (q.w() < 0) q.coeffs() *= -1.0;  // one canonical sign
  return Vec4{float(q.x()), float(q.y()), float(q.z()), float(q.w())};
}

Mat3 rotation_from_quaternion(const Vec4& v) {
  Eigen::Quaterniond q(v.w, v.x, v.y, v.z);
  q.normalize();
  const Eigen::Matrix3d m = q.toRotationMatrix();
  Mat3 R;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) R(i, j) = float(m(i, j));
  return R;
}

void write_tum_trajectory(const std::string& path, const std::vector<StampedPose>& poses) {
  std::ofstream f(path);
  if (!f) throw TrajectoryError(path + ": cannot write trajectory");
  f << "# timestamp tx ty tz qx qy qz qw (camera-to-world, TUM RGB-D format)\n";
  f << std::fixed;
  for (const auto& p : poses) {
    const Vec4 q = quaternion_from_rotation(p.pose.R);
    f << std::setprecision(6) << p.timestamp << ' ' << std::setprecision(7) << p.pose.t.x << ' ' << p.pose.t.y << ' '
      << p.pose.t.z << ' ' << q.x << ' ' << q.y << ' ' << q.z << ' ' << q.w << '\n';
  }
  if (!f) throw TrajectoryError(path + ": write failed");
}

std::optional<std::vector<TextRow>> read_tum_rows(const std::string& path) {
  std::ifstream f(path);
  if (!f) return std::nullopt;
  std::vector<TextRow> rows;
  std::string line;
  int lineno = 0;
  while (std::getline(f, line)) {
    ++lineno;
    const auto hash = line.find('#');
    if (hash != std::string::npos) line.erase(hash);
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    rows.push_back({lineno, line});
  }
  return rows;
}

std::vector<StampedPose> read_tum_trajectory(const std::string& path) {
  const auto rows = read_tum_rows(path);
  if (!rows) throw TrajectoryError(path + ": cannot open trajectory");
  std::vector<StampedPose> out;
  for (const TextRow& row : *rows) {
    const int lineno = row.line;
    std::istringstream in(row.text);
    double v[8];
    int n = 0;
    while (n < 8 && in >> v[n]) ++n;
    std::string extra;
    if (n != 8 || (in >> extra))
      throw TrajectoryError(path + ":" + std::to_string(lineno) + ": expected 8 numbers 'timestamp tx ty tz qx qy qz qw'");
    for (double x : v)
      if (!std::isfinite(x)) throw TrajectoryError(path + ":" + std::to_string(lineno) + ": non-finite value");
    const double qn = std::sqrt(v[4] * v[4] + v[5] * v[5] + v[6] * v[6] + v[7] * v[7]);
    if (qn < 1e-6) throw TrajectoryError(path + ":" + std::to_string(lineno) + ": zero quaternion");
    StampedPose p;
    p.timestamp = v[0];
    p.pose.t = Vec3{float(v[1]), float(v[2]), float(v[3])};
    p.pose.R = rotation_from_quaternion(Vec4{float(v[4]), float(v[5]), float(v[6]), float(v[7])});
    out.push_back(p);
  }
  return out;
}

}  // namespace arsim::io
