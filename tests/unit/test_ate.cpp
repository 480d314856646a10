#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "eval/ate.h"
#include "eval/depth_agreement.h"
#include "synthetic/room.h"
#include "test_util.h"

using namespace arsim;

namespace {
std::vector<io::StampedPose> circle(int n, double t0, double dt) {
  std::vector<io::StampedPose> v;
  for (int i = 0; i < n; ++i) {
    const float a = 0.05f * i;
    v.push_back({t0 + i * dt, Rigid3{mat3_identity(), Vec3{std::cos(a), 0.3f * a, std::sin(a)}}});
  }
  return v;
}
}  // namespace

TEST(Ate, RigidlyMovedCopyHasZeroError) {
  const auto gt = circle(50, 100.0, 0.033);
  const Rigid3 M{test::rotation(Vec3{1, 2, 3}, 0.7f), Vec3{5, -2, 1}};
  auto est = gt;
  for (auto& p : est) p.pose = M * p.pose, p.timestamp += 0.004;  // within the 20 ms window
  const auto r = eval::absolute_trajectory_error(est, gt);
  EXPECT_EQ(r.pairs, 50u);
  EXPECT_LT(r.rmse_m, 1e-5);
  // The alignment undoes M.
  const Vec3 back = r.alignment * (M * Vec3{0.3f, 0.2f, 0.1f});
  EXPECT_NEAR(norm(back - Vec3{0.3f, 0.2f, 0.1f}), 0.0f, 1e-4f);
}

TEST(Ate, RmseOfKnownOffsets) {
  const auto gt = circle(40, 0.0, 0.1);
  auto est = gt;
  // Alternating +-1 cm along y cannot be aligned away: RMSE is 1 cm.
  for (std::size_t i = 0; i < est.size(); ++i) est[i].pose.t.y += (i % 2 ? 0.01f : -0.01f);
  const auto r = eval::absolute_trajectory_error(est, gt);
  EXPECT_NEAR(r.rmse_m, 0.01, 2e-4);
  EXPECT_NEAR(r.max_m, 0.01, 1e-3);
}

TEST(Ate, AssociationIsGreedyOneToOneWithin20ms) {
  std::vector<io::StampedPose> est = {{1.000, {}}, {1.010, {}}, {1.100, {}}};
  std::vector<io::StampedPose> gt = {{1.005, {}}, {1.130, {}}};
  const auto a = eval::associate(est, gt);
  ASSERT_EQ(a.size(), 1u);  // 1.000 and 1.010 both want 1.005: one wins; 1.100 is 30 ms from 1.130
  EXPECT_EQ(a[0].truth, 0u);
  EXPECT_THROW(eval::absolute_trajectory_error(est, gt), std::invalid_argument);
}

TEST(Ate, FirstPoseAlignmentMapsTheEstimatesFrameExactly) {
  // A straight path: Horn's alignment cannot fix the rotation about it, the
  // first pose pair can.
  std::vector<io::StampedPose> gt, est;
  const Rigid3 M{test::rotation(Vec3{1, 0, 0}, 0.9f), Vec3{0.5f, 0, 0}};
  for (int i = 0; i < 10; ++i) {
    const Rigid3 p{test::rotation(Vec3{0, 1, 0}, 0.1f), Vec3{0.1f * i, 0, 0}};
    gt.push_back({i * 0.1, p});
    est.push_back({i * 0.1, inverse(M) * p});
  }
  const Rigid3 A = eval::first_pose_alignment(est, gt);
  const Vec3 q{0.2f, 0.7f, -0.4f};
  EXPECT_NEAR(norm(A * q - M * q), 0.0f, 1e-5f);
  EXPECT_THROW(eval::first_pose_alignment(est, {}), std::invalid_argument);
}

// The room seen from two true poses 2 cm apart: the true relative pose brings
// one frame's depth onto the other's; the same pair with the second pose 3 cm
// off along its view (the size of a fault found in a dataset's poses) does not.
TEST(DepthAgreement, TruePosesAgreeAndAPoseCentimetresOffDoesNot) {
  const auto& room = synthetic::room_scene();
  const Rigid3 a = room.camera_pose(2.0);
  const Rigid3 b = Rigid3{a.R, a.t + a.R * Vec3{0.02f, 0, 0}};
  const Intrinsics k = test::kinect_intrinsics();
  const auto da = test::render(a).depth, db = test::render(b).depth;
  const auto good = eval::depth_agreement(da, db, k, a, b);
  EXPECT_GT(good.points, std::size_t(k.width * k.height / 2));
  EXPECT_LT(good.median_residual_m, 1e-3);
  EXPECT_GT(good.inlier_fraction, 0.97);
  const Rigid3 off = Rigid3{b.R, b.t + b.R * Vec3{0.0f, 0.0f, 0.03f}};
  const auto bad = eval::depth_agreement(da, db, k, a, off);
  std::printf("true poses: median %.2f mm, inliers %.3f; 3 cm off: median %.1f mm, inliers %.3f\n", good.median_residual_m * 1e3,
              good.inlier_fraction, bad.median_residual_m * 1e3, bad.inlier_fraction);
  EXPECT_GT(bad.median_residual_m, 0.015);
  EXPECT_LT(bad.inlier_fraction, 0.2);
  EXPECT_THROW(eval::depth_agreement(da, std::vector<float>(10), k, a, b), std::invalid_argument);
}
