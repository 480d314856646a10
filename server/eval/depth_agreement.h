#pragma once
// Whether a pair of camera poses agrees with the depth the two frames saw:
// frame b's depth is moved by pose_a^-1 * pose_b into frame a and compared
// with a's own depth where it lands. A relative pose that is a few
// centimetres off leaves most points several noise widths away, where the
// right one leaves them within the sensor's noise. Run on the tracker's poses
// and on a dataset's, it tells a fault of the dataset's poses from a pair of
// frames that is merely hard.
#include <cstddef>
#include <vector>

#include "core/math.h"
#include "core/intrinsics.h"

namespace arsim::eval {

struct DepthAgreement {
  std::size_t points = 0;        // points of b that land on a valid depth of a
  double median_residual_m = 0;  // median |depth of a - depth of the moved point|
  double inlier_fraction = 0;    // share of those within inlier_m
};

// depth_a, depth_b: metres (0 = none), k.width x k.height; poses camera-to-world.
// Throws std::invalid_argument if an image does not match the intrinsics.
DepthAgreement depth_agreement(const std::vector<float>& depth_a, const std::vector<float>& depth_b,
                               const Intrinsics& k, const Rigid3& pose_a, const Rigid3& pose_b,
                               double inlier_m = 0.01);

}  // namespace arsim::eval
