#pragma once
// Absolute trajectory error by the TUM RGB-D benchmark's convention
// (evaluate_ate.py): associate poses by timestamp (|dt| < 0.02 s, greedy
// one-to-one, closest first), align the estimate to the ground truth with
// Horn's closed-form method (rotation and translation, no scale), and report
// the RMSE of the translational differences.
#include <vector>

#include "core/math.h"
#include "io/trajectory.h"

namespace arsim::eval {

struct Association {
  std::size_t estimate, truth;  // indices
};

std::vector<Association> associate(const std::vector<io::StampedPose>& estimate,
                                   const std::vector<io::StampedPose>& truth, double max_dt = 0.02);

struct AteResult {
  std::size_t pairs = 0;
  double rmse_m = 0, mean_m = 0, median_m = 0, max_m = 0;
  Rigid3 alignment = rigid_identity();  // maps the estimate's frame onto the truth's
};

// Throws std::invalid_argument if fewer than 3 poses associate.
AteResult absolute_trajectory_error(const std::vector<io::StampedPose>& estimate,
                                    const std::vector<io::StampedPose>& truth, double max_dt = 0.02);

// The transform from the estimate's world frame to the truth's, taken from
// the first associated pose pair (truth * estimate^-1). It places a model
// built in the tracker's frame into the truth's frame: unlike the Horn
// alignment of positions, it is determined even when the path is nearly
// straight (the rotation about the path's axis is then free). Throws if no
// pose associates.
Rigid3 first_pose_alignment(const std::vector<io::StampedPose>& estimate, const std::vector<io::StampedPose>& truth,
                            double max_dt = 0.02);

}  // namespace arsim::eval
