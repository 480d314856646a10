// What the solver reads of the scene (scene/scene_sdf.h) against fields of
// known shape: a fused TSDF stores distances along the camera's rays, which
// overstate the distance to a floor seen at incidence theta by 1 / cos(theta);
// the query gives the metric distance back from the field's gradient.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "core/voxel_grid.h"
#include "scene/scene_sdf.h"

using namespace arsim;

namespace {

constexpr float kVoxel = 0.01f, kTruncation = 0.03f, kFloor = 0.1f;

// A floor at y = kFloor whose distances were measured along rays at
// incidence theta: stored = (y - floor) / cos(theta), truncated.
struct SlantedFloor {
  std::vector<Voxel> voxels;
  scene::SceneSdf sdf;
  explicit SlantedFloor(float cos_incidence) {
    const Int3 dims{24, 24, 24};
    voxels.resize(std::size_t(dims.x) * std::size_t(dims.y) * std::size_t(dims.z));
    VoxelGridView g{voxels.data(), nullptr, dims, kVoxel, Vec3{0, 0, 0}};
    for (int z = 0; z < dims.z; ++z)
      for (int y = 0; y < dims.y; ++y)
        for (int x = 0; x < dims.x; ++x) {
          const float stored = (g.center(x, y, z).y - kFloor) / cos_incidence;
          const float t = std::fmax(-1.0f, std::fmin(1.0f, stored / kTruncation));
          voxels[std::size_t(g.index(x, y, z))] = Voxel{int16_t(std::lrint(t * kTsdfScale)), 1};
        }
    sdf = scene::SceneSdf{g, kTruncation, true};
  }
  // Rewrites the band from `from` above the floor on: t(voxel centre, height above the floor).
  template <class F>
  void rewrite_band(float from, F t) {
    const VoxelGridView& g = sdf.grid;
    for (int z = 0; z < g.dims.z; ++z)
      for (int y = 0; y < g.dims.y; ++y)
        for (int x = 0; x < g.dims.x; ++x) {
          const Vec3 c = g.center(x, y, z);
          const float above = c.y - kFloor;
          if (above < from) continue;
          voxels[std::size_t(g.index(x, y, z))] = Voxel{int16_t(std::lrint(t(c, above) * kTsdfScale)), 1};
        }
  }
};

}  // namespace

TEST(SceneSdf, AFloorSeenAtSixtyDegreesGivesItsMetricDistance) {
  // cos 60 deg = 0.5: 1 cm above the floor is stored as 2 cm.
  SlantedFloor floor(0.5f);
  float d = 0;
  Vec3 n{};
  ASSERT_TRUE(floor.sdf.query_within(Vec3{0.12f, kFloor + 0.01f, 0.12f}, 0.015f, d, n));
  EXPECT_NEAR(d, 0.01f, 2e-4f);
  EXPECT_NEAR(n.y, 1.0f, 1e-4f);
  // 2 cm up is beyond a 1.5 cm reach, though its stored 4 cm would be too.
  EXPECT_FALSE(floor.sdf.query_within(Vec3{0.12f, kFloor + 0.02f, 0.12f}, 0.015f, d, n));
  // Below the floor the distance is negative, and metric too.
  ASSERT_TRUE(floor.sdf.query_within(Vec3{0.12f, kFloor - 0.005f, 0.12f}, 0.015f, d, n));
  EXPECT_NEAR(d, -0.005f, 2e-4f);
}

TEST(SceneSdf, AMetricFieldIsLeftAsItIs) {
  SlantedFloor floor(1.0f);
  float d = 0;
  Vec3 n{};
  ASSERT_TRUE(floor.sdf.query_within(Vec3{0.12f, kFloor + 0.012f, 0.12f}, 0.02f, d, n));
  EXPECT_NEAR(d, 0.012f, 2e-4f);
  // Where the band saturates (the field flat above 3 cm), no contact is reported.
  EXPECT_FALSE(floor.sdf.query_within(Vec3{0.12f, kFloor + 0.05f, 0.12f}, 0.1f, d, n));
}

TEST(SceneSdf, AFloorOnlyGrazingRaysSawIsFoundLaterButAtItsMetricDistance) {
  // cos = 0.2 (78 deg): 1 cm is stored as 5 cm, beyond kMaxStretch times a
  // 1.1 cm reach, so no contact is reported there yet; at 4 mm (stored
  // 2 cm) the query finds the crossing and measures to it.
  SlantedFloor floor(0.2f);
  float d = 0;
  Vec3 n{};
  EXPECT_FALSE(floor.sdf.query_within(Vec3{0.12f, kFloor + 0.01f, 0.12f}, 0.011f, d, n));
  ASSERT_TRUE(floor.sdf.query_within(Vec3{0.12f, kFloor + 0.004f, 0.12f}, 0.011f, d, n));
  EXPECT_NEAR(d, 0.004f, 2e-4f);
}

TEST(SceneSdf, TheDistanceIsToTheZeroCrossingNotToWhereTheBandIsNoisy) {
  // A metric floor whose band above 5 mm was raised by 2 mm (rays that ended
  // elsewhere): the crossing is where it was, and so is the distance.
  SlantedFloor floor(1.0f);
  floor.rewrite_band(0.005f, [](Vec3, float above) { return std::fmin(1.0f, (above + 0.002f) / kTruncation); });
  float d = 0;
  Vec3 n{};
  ASSERT_TRUE(floor.sdf.query_within(Vec3{0.12f, kFloor + 0.01f, 0.12f}, 0.02f, d, n));
  EXPECT_NEAR(d, 0.01f, 3e-4f);
}

TEST(SceneSdf, FarFromTheSurfaceTheNormalIsTakenWhereTheSurfaceWasMeasured) {
  // A metric floor whose band beyond half the truncation leans sideways by
  // 0.3 (17 degrees: what the clamped samples of slanted frames do near a
  // tank's walls): 2 cm up, the gradient there is the lean's, but the normal
  // and the distance are the floor's, from the crossing below.
  SlantedFloor floor(1.0f);
  floor.rewrite_band(0.015f,
                     [](Vec3 c, float above) { return std::fmin(1.0f, (above + 0.3f * (c.x - 0.12f)) / kTruncation); });
  float d = 0;
  Vec3 n{};
  ASSERT_TRUE(floor.sdf.query_within(Vec3{0.12f, kFloor + 0.02f, 0.12f}, 0.04f, d, n));
  EXPECT_GT(n.y, std::cos(1.0f * 3.14159265f / 180.0f));
  EXPECT_NEAR(d, 0.02f, 5e-4f);
}

TEST(DenseGrid, TheGradientIsTheCentralDifferenceOfTrilinearSamples) {
  // A field of no particular shape (a product of sines) on an 8^3 grid with
  // one unobserved voxel: the gradient, where its stencil lies in observed
  // voxels, is (T(p + h e) - T(p - h e)) / 2h along each axis of the
  // trilinear field T, h one voxel; elsewhere the cell's own gradient.
  const Int3 dims{8, 8, 8};
  std::vector<Voxel> voxels(512);
  VoxelGridView g{voxels.data(), nullptr, dims, 0.02f, Vec3{-0.05f, 0.1f, 0.2f}};
  for (int z = 0; z < 8; ++z)
    for (int y = 0; y < 8; ++y)
      for (int x = 0; x < 8; ++x)
        voxels[std::size_t(g.index(x, y, z))] =
            Voxel{int16_t(kTsdfScale * 0.9f * std::sin(0.9f * x + 0.3f) * std::cos(0.7f * y - 0.2f * z)), 1};
  voxels[std::size_t(g.index(5, 2, 3))].weight = 0;
  int stencils = 0, cells = 0;
  for (int i = 0; i < 2000; ++i) {
    // Points over the whole grid, the edges included, never at a whole
    // voxel coordinate (where a sample one voxel away may round into the
    // cell on either side, and either gradient is right).
    const Vec3 p = g.origin + Vec3{0.16f * (float((i * 37) % 101) + 0.37f) / 101.0f,
                                   0.16f * (float((i * 53) % 97) + 0.61f) / 97.0f,
                                   0.16f * (float((i * 71) % 89) + 0.23f) / 89.0f};
    Vec3 got;
    const bool ok = g.gradient(p, got);
    const float h = g.voxel_size;
    float s[6];
    const Vec3 axes[3] = {{h, 0, 0}, {0, h, 0}, {0, 0, h}};
    bool stencil = true;
    for (int a = 0; a < 3; ++a)
      stencil = stencil && g.trilinear(p + axes[a], s[2 * a]) && g.trilinear(p - axes[a], s[2 * a + 1]);
    Vec3 cell;
    if (stencil) {
      ++stencils;
      ASSERT_TRUE(ok) << i;
      const Vec3 want = Vec3{s[0] - s[1], s[2] - s[3], s[4] - s[5]} / (2.0f * h);
      // The samples' fractions round differently by a few ulps of a grid
      // coordinate below 8: 1e-6 of a voxel, 1e-4 of a unit slope here.
      EXPECT_NEAR(got.x, want.x, 1e-3f) << i;
      EXPECT_NEAR(got.y, want.y, 1e-3f) << i;
      EXPECT_NEAR(got.z, want.z, 1e-3f) << i;
    } else if (g.cell_gradient(p, cell)) {
      ++cells;
      ASSERT_TRUE(ok) << i;
      EXPECT_FLOAT_EQ(got.x, cell.x / h) << i;
      EXPECT_FLOAT_EQ(got.y, cell.y / h) << i;
      EXPECT_FLOAT_EQ(got.z, cell.z / h) << i;
    } else {
      EXPECT_FALSE(ok) << i;
    }
  }
  EXPECT_GT(stencils, 200);  // both paths are exercised
  EXPECT_GT(cells, 100);
}
