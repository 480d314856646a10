#include "eval/ate.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <tuple>

namespace arsim::eval {

std::vector<Association> associate(const std::vector<io::StampedPose>& est, const std::vector<io::StampedPose>& gt,
                                   double max_dt) {
  std::vector<std::tuple<double, std::size_t, std::size_t>> candidates;
  // Both lists are sorted in practice; a window search keeps this near linear.
  std::vector<std::size_t> order(gt.size());
  for (std::size_t i = 0; i < gt.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return gt[a].timestamp < gt[b].timestamp; });
  for (std::size_t i = 0; i < est.size(); ++i) {
    const double t = est[i].timestamp;
    auto lo = std::lower_bound(order.begin(), order.end(), t - max_dt,
                               [&](std::size_t j, double v) { return gt[j].timestamp < v; });
    for (auto it = lo; it != order.end() && gt[*it].timestamp < t + max_dt; ++it) {
      const double dt = std::fabs(gt[*it].timestamp - t);
      if (dt < max_dt) candidates.emplace_back(dt, i, *it);
    }
  }
  std::sort(candidates.begin(), candidates.end());
  std::vector<bool> used_e(est.size(), false), used_g(gt.size(), false);
  std::vector<Association> out;
  for (const auto& [dt, i, j] : candidates) {
    if (used_e[i] || used_g[j]) continue;
    used_e[i] = used_g[j] = true;
    out.push_back({i, j});
  }
  std::sort(out.begin(), out.end(), [](const Association& a, const Association& b) { return a.estimate < b.estimate; });
  return out;
}

AteResult absolute_trajectory_error(const std::vector<io::StampedPose>& est, const std::vector<io::StampedPose>& gt,
                                    double max_dt) {
  const auto pairs = associate(est, gt, max_dt);
  if (pairs.size() < 3)
    throw std::invalid_argument("ATE needs at least 3 associated poses, got " + std::to_string(pairs.size()));
  const std::size_t n = pairs.size();
  Eigen::Matrix3Xd E(3, n), G(3, n);
  for (std::size_t k = 0; k < n; ++k) {
    const Vec3 e = est[pairs[k].estimate].pose.t, g = gt[pairs[k].truth].pose.t;
    E.col(k) << e.x, e.y, e.z;
    G.col(k) << g.x, g.y, g.z;
  }
  // Horn's closed form through the SVD of the cross-covariance.
  const Eigen::Vector3d me = E.rowwise().mean(), mg = G.rowwise().mean();
  const Eigen::Matrix3d W = (G.colwise() - mg) * (E.colwise() - me).transpose();
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(W, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d S = Eigen::Matrix3d::Identity();
  if ((svd.matrixU() * svd.matrixV().transpose()).determinant() < 0) S(2, 2) = -1;
  const Eigen::Matrix3d R = svd.matrixU() * S * svd.matrixV().transpose();
  const Eigen::Vector3d t = mg - R * me;

  AteResult r;
  r.pairs = n;
  std::vector<double> err(n);
  double sq = 0, sum = 0;
  for (std::size_t k = 0; k < n; ++k) {
    err[k] = (R * E.col(k) + t - G.col(k)).norm();
    sq += err[k] * err[k];
    sum += err[k];
    r.max_m = std::max(r.max_m, err[k]);
  }
  r.rmse_m = std::sqrt(sq / double(n));
  r.mean_m = sum / double(n);
  std::sort(err.begin(), err.end());
  r.median_m = n % 2 ? err[n / 2] : 0.5 * (err[n / 2 - 1] + err[n / 2]);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) r.alignment.R(i, j) = float(R(i, j));
  r.alignment.t = Vec3{float(t.x()), float(t.y()), float(t.z())};
  return r;
}

Rigid3 first_pose_alignment(const std::vector<io::StampedPose>& est, const std::vector<io::StampedPose>& gt,
                            double max_dt) {
  const auto pairs = associate(est, gt, max_dt);
  if (pairs.empty()) throw std::invalid_argument("no estimated pose associates with the ground truth");
  return gt[pairs.front().truth].pose * inverse(est[pairs.front().estimate].pose);
}

}  // namespace arsim::eval
