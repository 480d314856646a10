// Point-to-plane ICP: the device linearisation against a double-precision
// host reference, and recovery of a known camera motion.
#include <gtest/gtest.h>

#include <cmath>

#include "core/backend.h"
#include "fusion/icp.h"
#include "fusion/kinfu.h"
#include "fusion/preprocess.h"
#include "synthetic/room.h"
#include "test_util.h"

using namespace arsim;
using namespace arsim::fusion;

namespace {

struct Maps {
  std::vector<Vec3> vertices, normals;  // camera frame
};

Maps camera_maps(const std::vector<float>& depth, const Intrinsics& k) {
  DeviceImage<float> d(k.width, k.height);
  d.buffer().upload(depth);
  DeviceImage<Vec3> v(k.width, k.height), n(k.width, k.height);
  vertex_map(d.view(), k, v.view());
  normal_map(v.view(), n.view(), 0.05f);
  return {v.buffer().download(), n.buffer().download()};
}

Rigid3 perturbed(const Rigid3& T, Vec3 axis, float angle, Vec3 shift) {
  Rigid3 d{test::rotation(axis, angle), shift};
  return d * T;
}

}  // namespace

TEST(IcpLinearise, MatchesDoublePrecisionReference) {
  const Intrinsics k = test::kinect_intrinsics();
  const Rigid3 model_pose = synthetic::room_scene().camera_pose(1.0);
  const Rigid3 cur_pose = synthetic::room_scene().camera_pose(1.1);
  const Maps model_cam = camera_maps(test::render(model_pose).depth, k);
  const Maps cur = camera_maps(test::render(cur_pose).depth, k);
  std::vector<Vec3> mv(model_cam.vertices.size()), mn(model_cam.normals.size());
  for (std::size_t i = 0; i < mv.size(); ++i) {
    mv[i] = is_valid(model_cam.vertices[i]) ? model_pose * model_cam.vertices[i] : invalid_vec3();
    mn[i] = is_valid(model_cam.normals[i]) ? rotate(model_pose, model_cam.normals[i]) : invalid_vec3();
  }
  const Rigid3 estimate = perturbed(cur_pose, Vec3{0.3f, 1.0f, 0.2f}, 0.01f, Vec3{0.01f, -0.005f, 0.008f});
  IcpParams params;

  DeviceImage<Vec3> dcv(k.width, k.height), dcn(k.width, k.height), dmv(k.width, k.height), dmn(k.width, k.height);
  dcv.buffer().upload(cur.vertices);
  dcn.buffer().upload(cur.normals);
  dmv.buffer().upload(mv);
  dmn.buffer().upload(mn);
  const IcpSystem got = icp_linearise(dcv.view(), dcn.view(), dmv.view(), dmn.view(), k, estimate, model_pose, params);

  // Reference: the same association and error in double.
  double A[21] = {}, b[6] = {}, r2 = 0;
  int inliers = 0, valid = 0, associated = 0;
  const Rigid3 w2m = inverse(model_pose);
  const double min_cos = std::cos(params.max_angle_deg * M_PI / 180.0);
  for (int i = 0; i < k.width * k.height; ++i) {
    if (!is_valid(cur.vertices[i]) || !is_valid(cur.normals[i])) continue;
    ++valid;
    const Vec3 p = estimate * cur.vertices[i];
    const Vec3 pm = w2m * p;
    if (pm.z <= 0) continue;
    const int u = int(std::floor(k.u(pm) + 0.5f)), v = int(std::floor(k.v(pm) + 0.5f));
    if (u < 0 || v < 0 || u >= k.width || v >= k.height) continue;
    const Vec3 q = mv[v * k.width + u], n = mn[v * k.width + u];
    if (!is_valid(q) || !is_valid(n)) continue;
    ++associated;
    const double dx = double(p.x) - q.x, dy = double(p.y) - q.y, dz = double(p.z) - q.z;
    if (dx * dx + dy * dy + dz * dz > double(params.max_distance_m) * params.max_distance_m) continue;
    if (dot(rotate(estimate, cur.normals[i]), n) < min_cos) continue;
    const double r = n.x * dx + n.y * dy + n.z * dz;
    const double J[6] = {double(p.y) * n.z - double(p.z) * n.y, double(p.z) * n.x - double(p.x) * n.z,
                         double(p.x) * n.y - double(p.y) * n.x, n.x, n.y, n.z};
    int idx = 0;
    for (int a = 0; a < 6; ++a)
      for (int c = a; c < 6; ++c) A[idx++] += J[a] * J[c];
    for (int a = 0; a < 6; ++a) b[a] += J[a] * r;
    r2 += r * r;
    ++inliers;
  }
  EXPECT_EQ(got.valid_points, valid);
  EXPECT_NEAR(got.associated, associated, 2);
  EXPECT_NEAR(got.inliers, inliers, 2);  // float vs double at the thresholds
  ASSERT_GT(inliers, 100000);
  double amax = 0, bmax = 0;
  for (double v : A) amax = std::max(amax, std::fabs(v));
  for (double v : b) bmax = std::max(bmax, std::fabs(v));
  for (int i = 0; i < 21; ++i) EXPECT_NEAR(got.A[i], A[i], 1e-4 * amax) << "A[" << i << "]";
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(got.b[i], b[i], 2e-3 * bmax) << "b[" << i << "]";
  EXPECT_NEAR(got.residual_sq_sum, r2, 1e-3 * r2);
}

TEST(IcpLinearise, TunedReductionMatchesThePortableOne) {
  if (std::string(backend::name()) != "cuda")
    GTEST_SKIP() << "on the CPU backend the tuned and the portable reduction are the same code";
  const Intrinsics k = test::kinect_intrinsics();
  const Rigid3 pose = synthetic::room_scene().camera_pose(4.0);
  const Maps cur = camera_maps(test::render(pose, true).depth, k);
  std::vector<Vec3> mv(cur.vertices.size()), mn(cur.normals.size());
  for (std::size_t i = 0; i < mv.size(); ++i) {
    mv[i] = is_valid(cur.vertices[i]) ? pose * cur.vertices[i] : invalid_vec3();
    mn[i] = is_valid(cur.normals[i]) ? rotate(pose, cur.normals[i]) : invalid_vec3();
  }
  DeviceImage<Vec3> dcv(k.width, k.height), dcn(k.width, k.height), dmv(k.width, k.height), dmn(k.width, k.height);
  dcv.buffer().upload(cur.vertices);
  dcn.buffer().upload(cur.normals);
  dmv.buffer().upload(mv);
  dmn.buffer().upload(mn);
  IcpParams params;
  params.huber_delta_m = 0.005f;
  params.depth_noise_weighting = true;
  const Rigid3 estimate = perturbed(pose, Vec3{1, 0, 0}, 0.005f, Vec3{0.004f, 0, 0});
  const IcpSystem fast = icp_linearise(dcv.view(), dcn.view(), dmv.view(), dmn.view(), k, estimate, pose, params);
  const IcpSystem ref = icp_linearise_reference(dcv.view(), dcn.view(), dmv.view(), dmn.view(), k, estimate, pose, params);
  EXPECT_EQ(fast.inliers, ref.inliers);
  EXPECT_EQ(fast.associated, ref.associated);
  EXPECT_EQ(fast.valid_points, ref.valid_points);
  for (int i = 0; i < 21; ++i) EXPECT_NEAR(fast.A[i], ref.A[i], 1e-4 * std::fabs(ref.A[i]) + 1e-3) << i;
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(fast.b[i], ref.b[i], 1e-3 * std::fabs(ref.b[i]) + 1e-4) << i;
}

TEST(Tracking, RecoversAKnownCameraMotion) {
  const Intrinsics k = test::kinect_intrinsics();
  const Rigid3 p0 = synthetic::room_scene().camera_pose(2.0);
  // 2 cm and 1.5 degrees between frames: a fast hand-held motion at 30 Hz.
  const Rigid3 p1 = perturbed(p0, Vec3{0.2f, 1.0f, -0.3f}, 0.026f, Vec3{0.015f, -0.01f, 0.008f});
  KinfuConfig cfg;
  cfg.volume.dims = Int3{256, 256, 256};
  cfg.volume.voxel_size_m = 0.01f;
  KinectFusion kf(cfg, k, p0);
  const auto f0 = test::render(p0), f1 = test::render(p1);
  ASSERT_EQ(kf.process(f0.depth.data(), f0.color.data()).state, TrackState::First);
  const FrameReport r = kf.process(f1.depth.data(), f1.color.data());
  ASSERT_EQ(r.state, TrackState::Tracked) << r.loss_reason;
  EXPECT_LT(norm(r.pose.t - p1.t), 0.002f);
  const Mat3 dR = transpose(r.pose.R) * p1.R;
  const float angle = std::acos(std::min(1.0f, (dR.m[0] + dR.m[4] + dR.m[8] - 1.0f) / 2.0f));
  EXPECT_LT(angle * 180.0f / float(M_PI), 0.1f);
  EXPECT_GT(r.inlier_ratio, 0.9f);
}

TEST(Tracking, DeclaresLossAndKeepsTheLastGoodPose) {
  const Intrinsics k = test::kinect_intrinsics();
  const Rigid3 p0 = synthetic::room_scene().camera_pose(0.0);
  KinfuConfig cfg;
  cfg.volume.dims = Int3{128, 128, 128};
  cfg.volume.voxel_size_m = 0.02f;
  cfg.volume.integration.truncation_m = 0.06f;
  KinectFusion kf(cfg, k, p0);
  const auto f0 = test::render(p0);
  kf.process(f0.depth.data(), nullptr);
  // A frame of a different place (the camera turned 90 degrees away).
  const Rigid3 away = perturbed(p0, Vec3{0, 1, 0}, 1.57f, Vec3{0, 0, 0});
  const auto f1 = test::render(away);
  const FrameReport r = kf.process(f1.depth.data(), nullptr);
  EXPECT_EQ(r.state, TrackState::Lost);
  EXPECT_FALSE(r.loss_reason.empty());
  EXPECT_FALSE(r.integrated);
  EXPECT_LT(norm(r.pose.t - p0.t), 1e-6f);
  // The original view re-acquires.
  const FrameReport back = kf.process(f0.depth.data(), nullptr);
  EXPECT_EQ(back.state, TrackState::Tracked) << back.loss_reason << " inliers " << back.inlier_ratio << " fraction " << back.inlier_fraction << " rmse " << back.rmse_m << " cond " << back.condition;
}

TEST(Tracking, ResetPolicyClearsTheModelAfterRepeatedLoss) {
  const Intrinsics k = test::kinect_intrinsics();
  const Rigid3 p0 = synthetic::room_scene().camera_pose(0.0);
  KinfuConfig cfg;
  cfg.volume.dims = Int3{128, 128, 128};
  cfg.volume.voxel_size_m = 0.02f;
  cfg.volume.integration.truncation_m = 0.06f;
  cfg.recovery = RecoveryPolicy::Reset;
  cfg.reset_after_lost = 2;
  KinectFusion kf(cfg, k, p0);
  const auto f0 = test::render(p0);
  kf.process(f0.depth.data(), nullptr);
  const auto f1 = test::render(perturbed(p0, Vec3{0, 1, 0}, 1.57f, Vec3{0, 0, 0}));
  EXPECT_EQ(kf.process(f1.depth.data(), nullptr).state, TrackState::Lost);
  const FrameReport r = kf.process(f1.depth.data(), nullptr);
  EXPECT_EQ(r.state, TrackState::Reset);
  EXPECT_TRUE(r.integrated);  // the new view starts the new model
  EXPECT_EQ(kf.process(f1.depth.data(), nullptr).state, TrackState::Tracked);
}
