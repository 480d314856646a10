#include "eval/depth_agreement.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace arsim::eval {

DepthAgreement depth_agreement(const std::vector<float>& depth_a, const std::vector<float>& depth_b,
                               const Intrinsics& k, const Rigid3& pose_a, const Rigid3& pose_b, double inlier_m) {
  const std::size_t pixels = std::size_t(k.width) * std::size_t(k.height);
  if (k.width <= 0 || k.height <= 0 || depth_a.size() != pixels || depth_b.size() != pixels)
    throw std::invalid_argument("depth_agreement: images of " + std::to_string(depth_a.size()) + " and " +
                                std::to_string(depth_b.size()) + " pixels for intrinsics of " +
                                std::to_string(k.width) + "x" + std::to_string(k.height));
  const Rigid3 b_to_a = inverse(pose_a) * pose_b;
  std::vector<double> residual;
  residual.reserve(pixels / 2);
  for (int v = 0; v < k.height; ++v)
    for (int u = 0; u < k.width; ++u) {
      const float zb = depth_b[std::size_t(v) * std::size_t(k.width) + std::size_t(u)];
      if (!(zb > 0.0f)) continue;
      const Vec3 p = b_to_a * k.unproject(float(u), float(v), zb);
      if (!(p.z > 0.0f)) continue;
      const int ua = int(std::lround(k.u(p))), va = int(std::lround(k.v(p)));
      if (ua < 0 || va < 0 || ua >= k.width || va >= k.height) continue;
      const float za = depth_a[std::size_t(va) * std::size_t(k.width) + std::size_t(ua)];
      if (!(za > 0.0f)) continue;
      residual.push_back(std::fabs(double(za) - double(p.z)));
    }
  DepthAgreement r;
  r.points = residual.size();
  if (residual.empty()) return r;
  r.inlier_fraction =
      double(std::count_if(residual.begin(), residual.end(), [&](double e) { return e < inlier_m; })) /
      double(residual.size());
  std::nth_element(residual.begin(), residual.begin() + std::ptrdiff_t(residual.size() / 2), residual.end());
  r.median_residual_m = residual[residual.size() / 2];
  return r;
}

}  // namespace arsim::eval
