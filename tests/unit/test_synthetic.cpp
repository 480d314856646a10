// The synthetic Kinect: exact geometry without noise, and a noise model whose
// statistics match its definition.
#include <gtest/gtest.h>

#include <cmath>

#include "synthetic/room.h"
#include "test_util.h"

using namespace arsim;
using namespace arsim::synthetic;

namespace {

// A wall whose front face is the plane z = distance, seen from the origin.
SceneDesc wall_scene(float distance) {
  SceneBuilder b;
  const int m = b.material({0.5f, 0.5f, 0.5f});
  b.begin_group();
  b.add(Shape::Box, {0, 0, distance + 0.5f}, {50, 50, 0.5f}, m);
  b.end_group(true);
  return b.scene();
}

test::RenderedFrame render_with(const Rigid3& T, const SceneDesc& s, const KinectNoise& n, uint32_t frame = 0) {
  const Intrinsics k = test::kinect_intrinsics();
  DeviceImage<float> clean(k.width, k.height), depth(k.width, k.height);
  DeviceImage<Vec3> normals(k.width, k.height);
  DeviceImage<Rgb8> color(k.width, k.height);
  render_kinect_frame(s, k, T, n, 3, frame, {clean.view(), normals.view(), depth.view(), color.view()});
  return {depth.buffer().download(), color.buffer().download()};
}

}  // namespace


TEST(SyntheticKinect, NoiseFreeDepthIsExact) {
  const SceneDesc s = wall_scene(1.5f);
  KinectNoise n;
  n.enabled = false;
  const auto f = render_with(rigid_identity(), s, n);
  for (float d : f.depth) ASSERT_NEAR(d, 1.5f, 2e-6f);
}

TEST(SyntheticKinect, AxialNoiseFollowsTheDepthSquaredModel) {
  const SceneDesc s = wall_scene(2.0f);
  KinectNoise n;
  n.quantise = false;
  const auto f = render_with(rigid_identity(), s, n);
  double sum = 0, sq = 0;
  int count = 0;
  for (float d : f.depth) {
    if (d <= 0) continue;
    sum += d;
    sq += double(d) * d;
    ++count;
  }
  const double mean = sum / count, sd = std::sqrt(sq / count - mean * mean);
  const double expected = n.sigma_a + n.sigma_b * (2.0 - n.sigma_z0) * (2.0 - n.sigma_z0);
  EXPECT_GT(count, 300000);
  EXPECT_NEAR(mean, 2.0, 2e-4);
  EXPECT_NEAR(sd, expected, 0.05 * expected);
}

TEST(SyntheticKinect, QuantisesInDisparity) {
  const SceneDesc s = wall_scene(3.0f);
  KinectNoise n;
  const auto f = render_with(rigid_identity(), s, n);
  const double fb = n.subpixel * n.focal_px * n.baseline_m;
  int checked = 0;
  for (float d : f.depth) {
    if (d <= 0) continue;
    const double disparity = fb / d;
    ASSERT_NEAR(disparity, std::round(disparity), 1e-3);
    ++checked;
  }
  EXPECT_GT(checked, 300000);
}

TEST(SyntheticKinect, GrazingSurfacesAndDepthEdgesBecomeHoles) {
  KinectNoise n;
  // A wall 0.8 m away turned 70 degrees: incidence varies across the image.
  const SceneDesc s = wall_scene(0.8f);
  const Rigid3 turned{test::rotation(Vec3{0, 1, 0}, 1.22f), Vec3{0, 0, 0}};
  const auto g = render_with(turned, s, n);
  const Intrinsics k = test::kinect_intrinsics();
  int grazing = 0, grazing_valid = 0, facing = 0, facing_valid = 0;
  for (int y = 0; y < k.height; ++y)
    for (int x = 0; x < k.width; ++x) {
      const Vec3 ray_z1 = rotate(turned, k.unproject(float(x), float(y), 1.0f));  // 1 m of camera depth
      const Vec3 ray = normalized(ray_z1);
      if (ray.z <= 0.0f || 0.8f / ray_z1.z > n.max_depth_m - 0.1f) continue;  // misses the wall or out of range
      const bool valid = g.depth[y * k.width + x] > 0;
      if (ray.z < n.grazing_hole_cos) ++grazing, grazing_valid += valid;
      if (ray.z > n.grazing_ramp_cos) ++facing, facing_valid += valid;
    }
  ASSERT_GT(grazing, 10000);
  ASSERT_GT(facing, 10000);
  EXPECT_EQ(grazing_valid, 0);
  EXPECT_EQ(facing_valid, facing);
  // The same wall head-on has no holes at all.
  int valid = 0;
  for (float d : render_with(rigid_identity(), s, n).depth) valid += d > 0;
  EXPECT_EQ(valid, 640 * 480);
  // A box in front of the wall: pixels along its silhouette lose depth.
  SceneBuilder b;
  const int m = b.material({0.5f, 0.5f, 0.5f});
  b.begin_group();
  b.add(Shape::Box, {0, 0, 2.5f}, {50, 50, 0.5f}, m);
  b.add(Shape::Box, {0, 0, 1.0f}, {0.2f, 0.2f, 0.05f}, m);
  b.end_group(true);
  const auto f = render_with(rigid_identity(), b.scene(), n);
  KinectNoise off;
  off.enabled = false;
  const auto clean = render_with(rigid_identity(), b.scene(), off);
  int edge = 0, edge_holes = 0;
  for (int y = 1; y < 479; ++y)
    for (int x = 1; x < 639; ++x) {
      const int i = y * 640 + x;
      const bool at_edge = std::fabs(clean.depth[i] - clean.depth[i + 1]) > 0.5f ||
                           std::fabs(clean.depth[i] - clean.depth[i - 1]) > 0.5f;
      if (!at_edge) continue;
      ++edge;
      edge_holes += f.depth[i] == 0.0f;
    }
  ASSERT_GT(edge, 100);
  EXPECT_NEAR(double(edge_holes) / edge, n.edge_hole_probability, 0.1);
}

TEST(SyntheticKinect, NoiseIsReproduciblePerFrame) {
  const SceneDesc s = wall_scene(2.0f);
  KinectNoise n;
  const auto a = render_with(rigid_identity(), s, n, 5), b = render_with(rigid_identity(), s, n, 5);
  const auto c = render_with(rigid_identity(), s, n, 6);
  EXPECT_EQ(a.depth, b.depth);
  EXPECT_NE(a.depth, c.depth);
}

TEST(SyntheticRoom, GroundTruthPoseSeesTheDeskAtItsTrueDistance) {
  const BuiltinScene& room = room_scene();
  for (double t : {0.0, 3.3, 9.9}) {
    const Rigid3 T = room.camera_pose(t);
    const auto f = test::render(T);
    // Every valid pixel's 3D point lies on the scene's surface.
    const Intrinsics k = test::kinect_intrinsics();
    double worst = 0;
    for (int y = 0; y < k.height; y += 7)
      for (int x = 0; x < k.width; x += 7) {
        const float d = f.depth[y * k.width + x];
        if (d <= 0) continue;
        const Vec3 p = T * k.unproject(float(x), float(y), d);
        worst = std::max(worst, double(std::fabs(scene_sdf(room.scene, p))));
      }
    EXPECT_LT(worst, 1e-4) << "t = " << t;
  }
  EXPECT_EQ(room.default_frames, 300);
  EXPECT_NE(find_builtin_scene("room"), nullptr);
  EXPECT_EQ(find_builtin_scene("attic"), nullptr);
}
