// Preprocessing kernels against straightforward host references.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "fusion/preprocess.h"

using namespace arsim;
using namespace arsim::fusion;

namespace {

std::vector<float> random_depth(int w, int h, unsigned seed, float hole_fraction) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.8f, 1.2f), hole(0.0f, 1.0f);
  std::vector<float> d(w * h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      d[y * w + x] = hole(rng) < hole_fraction ? 0.0f : (x < w / 2 ? 1.0f : 1.6f) + 0.02f * (u(rng) - 1.0f);
  return d;
}

std::vector<float> reference_bilateral(const std::vector<float>& in, int w, int h, const BilateralParams& p) {
  std::vector<float> out(in.size());
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const double c = in[y * w + x];
      if (c <= 0) {
        out[y * w + x] = 0;
        continue;
      }
      double s = 0, ws = 0;
      for (int dy = -p.radius_px; dy <= p.radius_px; ++dy)
        for (int dx = -p.radius_px; dx <= p.radius_px; ++dx) {
          const int xx = x + dx, yy = y + dy;
          if (xx < 0 || yy < 0 || xx >= w || yy >= h) continue;
          const double d = in[yy * w + xx];
          if (d <= 0) continue;
          const double wt = std::exp(-(dx * dx + dy * dy) / (2.0 * p.sigma_space_px * p.sigma_space_px) -
                                     (d - c) * (d - c) / (2.0 * p.sigma_depth_m * p.sigma_depth_m));
          s += wt * d;
          ws += wt;
        }
      out[y * w + x] = float(s / ws);
    }
  return out;
}

}  // namespace

TEST(BilateralFilter, MatchesHostReference) {
  const int w = 64, h = 48;
  const auto depth = random_depth(w, h, 7, 0.1f);
  DeviceImage<float> in(w, h), out(w, h);
  in.buffer().upload(depth);
  BilateralParams p;
  bilateral_filter(in.view(), out.view(), p);
  const auto got = out.buffer().download();
  const auto ref = reference_bilateral(depth, w, h, p);
  for (int i = 0; i < w * h; ++i) ASSERT_NEAR(got[i], ref[i], 2e-6f) << "pixel " << i;
}

TEST(BilateralFilter, KeepsHolesAndDoesNotBlurAcrossDepthEdges) {
  const int w = 32, h = 16;
  std::vector<float> depth(w * h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) depth[y * w + x] = x < w / 2 ? 1.0f : 2.0f;
  depth[5 * w + 5] = 0.0f;
  DeviceImage<float> in(w, h), out(w, h);
  in.buffer().upload(depth);
  bilateral_filter(in.view(), out.view(), BilateralParams{});
  const auto got = out.buffer().download();
  EXPECT_EQ(got[5 * w + 5], 0.0f);
  // One metre is 33 sigma of the range kernel: nothing leaks across the edge.
  for (int y = 0; y < h; ++y) {
    EXPECT_NEAR(got[y * w + w / 2 - 1], 1.0f, 1e-6f);
    EXPECT_NEAR(got[y * w + w / 2], 2.0f, 1e-6f);
  }
}

TEST(PyramidDown, AveragesOnlyConsistentPixels) {
  const int w = 4, h = 2;
  // Block 0: 1.0, 1.02, 1.04, 0 (hole): mean of the valid three.
  // Block 1: 1.0, 3.0 (other surface), 1.0, 1.0: the 3.0 is left out.
  const std::vector<float> d = {1.0f, 1.02f, 1.0f, 3.0f, 1.04f, 0.0f, 1.0f, 1.0f};
  DeviceImage<float> in(w, h), out(2, 1);
  in.buffer().upload(d);
  pyramid_down(in.view(), out.view(), 0.03f);
  const auto got = out.buffer().download();
  EXPECT_NEAR(got[0], (1.0f + 1.02f + 1.04f) / 3.0f, 1e-6f);
  EXPECT_NEAR(got[1], 1.0f, 1e-6f);
}

TEST(VertexAndNormalMaps, PlaneGivesItsNormalFacingTheCamera) {
  const int w = 40, h = 30;
  const Intrinsics k{50.0f, 50.0f, 19.5f, 14.5f, w, h};
  // Plane n . p = 1 with n = normalised (0.2, -0.1, -1): depth z = 1 / (n . ray).
  const Vec3 n = normalized(Vec3{0.2f, -0.1f, -1.0f});
  std::vector<float> depth(w * h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const Vec3 ray = k.unproject(float(x), float(y), 1.0f);
      depth[y * w + x] = -1.0f / dot(n, ray);
    }
  depth[10 * w + 10] = 0.0f;
  DeviceImage<float> din(w, h);
  din.buffer().upload(depth);
  DeviceImage<Vec3> v(w, h), nm(w, h);
  vertex_map(din.view(), k, v.view());
  normal_map(v.view(), nm.view(), 0.1f);
  const auto verts = v.buffer().download();
  const auto norms = nm.buffer().download();
  EXPECT_FALSE(is_valid(verts[10 * w + 10]));
  EXPECT_FALSE(is_valid(norms[10 * w + 11]));  // neighbour of a hole
  EXPECT_FALSE(is_valid(norms[0]));            // border
  const Vec3 v5 = verts[5 * w + 7];
  EXPECT_NEAR(v5.z, depth[5 * w + 7], 1e-6f);
  EXPECT_NEAR(v5.x, (7 - k.cx) * v5.z / k.fx, 1e-6f);
  int checked = 0;
  for (int i = 0; i < w * h; ++i) {
    if (!is_valid(norms[i])) continue;
    EXPECT_GT(dot(norms[i], n), 0.9999f) << "pixel " << i;
    EXPECT_LT(dot(norms[i], verts[i]), 0.0f);  // faces the camera
    ++checked;
  }
  EXPECT_GT(checked, (w - 2) * (h - 2) - 12);
}

TEST(ClipDepth, RemovesOutOfRangeAndCountsTheRest) {
  const std::vector<float> d = {0.1f, 0.5f, 3.9f, 4.1f, 0.0f, NAN, 2.0f, 10.0f};
  DeviceImage<float> img(4, 2);
  img.buffer().upload(d);
  EXPECT_EQ(clip_depth(img.view(), 0.3f, 4.0f), 3);
  const auto got = img.buffer().download();
  const std::vector<float> want = {0, 0.5f, 3.9f, 0, 0, 0, 2.0f, 0};
  EXPECT_EQ(got, want);
}
