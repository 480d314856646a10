// The dense TSDF volume: integration against the known signed distance,
// raycasting and marching cubes of an observed sphere, and the filter of the
// field physics collides with.
#include <gtest/gtest.h>

#include <cmath>
#include <algorithm>
#include <random>

#include "fusion/collision_field.h"
#include "fusion/tsdf_update.h"
#include "fusion/surface_bricks.h"
#include "fusion/volume.h"
#include "synthetic/room.h"
#include "test_util.h"

using namespace arsim;
using namespace arsim::fusion;

namespace {

VolumeConfig small_volume(float voxel = 0.01f, int n = 128) {
  VolumeConfig c;
  c.dims = Int3{n, n, n};
  c.voxel_size_m = voxel;
  c.origin = Vec3{-n * voxel / 2, -n * voxel / 2, -n * voxel / 2};
  c.integration.truncation_m = 4 * voxel;
  return c;
}

const Vec3 kCenter{0.0f, 0.0f, 0.0f};
constexpr float kRadius = 0.3f;

// Integrates the sphere seen from 26 directions at 1 m (rings of 8 at -45, 0
// and 45 degrees elevation, and the poles).
std::unique_ptr<TsdfVolume> observed_sphere(float voxel = 0.01f, bool skip_free_bricks = true) {
  VolumeConfig config = small_volume(voxel);
  config.skip_free_bricks = skip_free_bricks;
  auto vol = make_volume(config);
  const synthetic::SceneDesc scene = test::sphere_scene(kCenter, kRadius);
  const Intrinsics k = test::kinect_intrinsics();
  for (const Rigid3& T : test::views_around(kCenter, 1.0f)) {
    const auto f = test::render(T, false, &scene);
    DeviceImage<float> d(k.width, k.height);
    DeviceImage<Rgb8> c(k.width, k.height);
    d.buffer().upload(f.depth);
    c.buffer().upload(f.color);
    vol->integrate(d.view(), c.view(), k, T);
  }
  return vol;
}

}  // namespace

TEST(DenseVolume, IntegratedPlaneHasTheTruncatedSignedDistance) {
  auto vol = make_volume(small_volume());
  const Intrinsics k = test::kinect_intrinsics();
  // A wall 0.5 m in front of a camera at z = -0.5 looking along +z: the wall is z = 0.
  const Rigid3 T{mat3_identity(), Vec3{0, 0, -0.5f}};
  DeviceImage<float> d(k.width, k.height);
  d.buffer().upload(std::vector<float>(k.width * k.height, 0.5f));
  for (int i = 0; i < 3; ++i) vol->integrate(d.view(), ImageView<const Rgb8>{}, k, T);
  const float mu = vol->params().truncation_m;
  std::vector<Vec3> pts;
  for (float z = -0.15f; z <= 0.2f; z += 0.0037f) pts.push_back(Vec3{0.01f, -0.02f, z});
  std::vector<float> sdf;
  std::vector<uint8_t> known;
  vol->sample_sdf(pts, sdf, known);
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const float z = pts[i].z;
    if (z < -mu - 0.01f) {
      // Free space in front of the band: truncated at +mu.
      ASSERT_TRUE(known[i]) << z;
      EXPECT_NEAR(sdf[i], mu, 1e-3f) << z;
    } else if (z > -mu + 0.01f && z < mu - 0.01f) {
      ASSERT_TRUE(known[i]) << z;
      EXPECT_NEAR(sdf[i], -z, 1e-3f) << z;  // positive in front of the wall
    } else if (z > mu + 0.02f) {
      EXPECT_FALSE(known[i]) << "behind the band is unobserved, z = " << z;
    }
  }
}

TEST(DepthNoiseWeighting, HandDerivedObservationWeights) {
  // sigma(z) = 0.0012 + 0.0019 (z - 0.4)^2: 1.884 mm at 1 m, 6.064 mm at
  // 2 m, 25.824 mm at 4 m. Weights 256 (sigma_1m / sigma)^2 units.
  EXPECT_EQ(noise_observation_weight(0.5f), kNoiseWeightUnit);  // nearer than 1 m counts as 1 m
  EXPECT_EQ(noise_observation_weight(1.0f), kNoiseWeightUnit);
  EXPECT_EQ(noise_observation_weight(2.0f), 25);  // 256 * 0.09653 = 24.7
  EXPECT_EQ(noise_observation_weight(4.0f), 1);   // 256 * 0.00532 = 1.36
  EXPECT_EQ(noise_observation_weight(6.0f), 1);   // never below one unit
  // The running average: a voxel seen once at 1 m (tsdf 0) and once at 2 m
  // (tsdf 1) sits at 25 / 281 of the way to the far view.
  const Voxel near_view{0, uint16_t(kNoiseWeightUnit)};
  const Voxel both = fuse_observation(near_view, 1.0f, 128 * kNoiseWeightUnit, noise_observation_weight(2.0f));
  EXPECT_EQ(both.weight, 281);
  EXPECT_NEAR(VoxelGridView::tsdf_of(both), 25.0f / 281.0f, 1e-4f);
  // Capped at max_weight observations at 1 m.
  EXPECT_EQ(fuse_observation(Voxel{0, uint16_t(128 * kNoiseWeightUnit - 3)}, 0.0f, 128 * kNoiseWeightUnit, 256).weight,
            128 * kNoiseWeightUnit);
}

TEST(DenseVolume, NoiseWeightingKeepsASurfaceSeenNearWhereTheNearViewsPutIt) {
  // A wall at z = 0 seen from 1 m, then three times from 3.5 m with its depth
  // 2 cm too far (about Kinect v1's noise there, 2.0 cm). Weighted by the
  // noise (256 units near, 2 a far view), the far views move the zero
  // crossing by 6 / 262 of their 2 cm (0.5 mm); unweighted, by three quarters
  // of it (1.5 cm).
  const Intrinsics k = test::kinect_intrinsics();
  auto wall_at = [&](bool weighting) {
    VolumeConfig c = small_volume();
    c.integration.truncation_m = 0.03f;
    c.integration.depth_noise_weighting = weighting;
    c.integration.max_depth_m = 4.0f;
    c.dims = Int3{128, 128, 400};
    c.origin = Vec3{-0.64f, -0.64f, -3.8f};
    auto vol = make_volume(c);
    DeviceImage<float> d(k.width, k.height);
    d.buffer().upload(std::vector<float>(k.width * k.height, 1.0f));
    vol->integrate(d.view(), ImageView<const Rgb8>{}, k, Rigid3{mat3_identity(), Vec3{0, 0, -1.0f}});
    d.buffer().upload(std::vector<float>(k.width * k.height, 3.52f));
    for (int i = 0; i < 3; ++i) vol->integrate(d.view(), ImageView<const Rgb8>{}, k, Rigid3{mat3_identity(), Vec3{0, 0, -3.5f}});
    // The zero crossing along the axis, from the SDF at z = 0 and its slope of -1.
    std::vector<float> sdf;
    std::vector<uint8_t> known;
    vol->sample_sdf({Vec3{0.005f, 0.005f, 0.0f}}, sdf, known);
    EXPECT_TRUE(known[0]);
    return sdf[0];
  };
  // sigma(3.52 m) = 0.0012 + 0.0019 * 3.12^2 = 19.7 mm: 256 (1.884 / 19.7)^2 = 2.3, 2 units a view.
  EXPECT_EQ(noise_observation_weight(3.52f), 2);
  const float weighted = wall_at(true), unweighted = wall_at(false);
  EXPECT_NEAR(weighted, 0.02f * 6.0f / 262.0f, 5e-4f);
  EXPECT_NEAR(unweighted, 0.02f * 0.75f, 1e-3f);
}

TEST(DenseVolume, FusesOnlyDepthWithinItsRange) {
  // A wall at 2 m and one at 3 m (the left and right halves of a frame);
  // a volume fused to 2.55 m holds the near wall and leaves the far one
  // unobserved, though its voxels lie inside the grid.
  const Intrinsics k = test::kinect_intrinsics();
  VolumeConfig c = small_volume();
  c.integration.truncation_m = 0.03f;
  c.integration.max_depth_m = 2.55f;
  c.dims = Int3{128, 128, 160};
  c.origin = Vec3{-0.64f, -0.64f, 1.6f};
  auto vol = make_volume(c);
  DeviceImage<float> d(k.width, k.height);
  d.buffer().upload(test::two_walls_depth(k, 2.0f, 3.0f));
  vol->integrate(d.view(), ImageView<const Rgb8>{}, k, rigid_identity());
  std::vector<float> sdf;
  std::vector<uint8_t> known;
  // Points on the two walls, 10 cm either side of the optical axis.
  vol->sample_sdf({Vec3{-0.1f, 0.0f, 2.0f}, Vec3{0.15f, 0.0f, 3.0f}}, sdf, known);
  EXPECT_TRUE(known[0]);
  EXPECT_NEAR(sdf[0], 0.0f, 0.002f);
  EXPECT_FALSE(known[1]) << "the wall beyond the volume's range was fused: sdf " << sdf[1];
}

TEST(DenseVolume, RaycastFindsTheSphereSurfaceWithRadialNormals) {
  auto vol = observed_sphere();
  const Intrinsics k = test::kinect_intrinsics();
  const Rigid3 T = synthetic::look_at(Vec3{0.6f, 0.4f, 0.7f}, kCenter);
  DeviceImage<Vec3> v(k.width, k.height), n(k.width, k.height);
  DeviceImage<Rgb8> c(k.width, k.height);
  vol->raycast(k, T, v.view(), n.view(), c.view());
  const auto verts = v.buffer().download();
  const auto norms = n.buffer().download();
  const auto cols = c.buffer().download();
  int hits = 0, off_normals = 0, red = 0;
  double max_err = 0, cos_sum = 0, err_sum = 0;
  std::vector<double> errs;
  for (std::size_t i = 0; i < verts.size(); ++i) {
    if (!is_valid(verts[i])) continue;
    ++hits;
    const Vec3 r = verts[i] - kCenter;
    const double e = std::fabs(norm(r) - kRadius);
    max_err = std::max(max_err, e);
    err_sum += e;
    errs.push_back(e);
    const float c = dot(norms[i], normalized(r));
    cos_sum += c;
    off_normals += c < 0.97f;  // more than 14 degrees off
    red += cols[i].r > 100 && cols[i].r > 2 * cols[i].g;
  }
  std::sort(errs.begin(), errs.end());
  const double p99 = errs[errs.size() * 99 / 100];
  std::printf("%d hits, %d red, mean normal cosine %.5f, %d beyond 14 degrees, radial error mean %.2f p99 %.2f max %.2f mm\n",
              hits, red, cos_sum / hits, off_normals, err_sum / hits * 1000, p99 * 1000, max_err * 1000);
  EXPECT_GT(red, hits * 99 / 100);
  // A TSDF blurs a curved surface near each view's silhouette, where the band
  // behind the visible surface covers free space: a few degrees on average.
  EXPECT_GT(cos_sum / hits, 0.995);
  EXPECT_LT(off_normals, hits / 100);
  EXPECT_LT(err_sum / hits, 0.0015);  // 0.15 voxel
  EXPECT_LT(p99, 0.01);  // one voxel
  // The sphere covers about pi (0.3 * 525 / 1.19)^2 pixels.
  EXPECT_GT(hits, 50000);
}

namespace {

struct HostBricks {
  std::vector<uint8_t> flags, chunk_flags;
  SurfaceBricks view;
  explicit HostBricks(Int3 voxels) {
    const Int3 b = SurfaceBricks::dims_for(voxels), c = SurfaceBricks::dims_for(voxels, SurfaceBricks::kChunkShift);
    flags.assign(std::size_t(b.x) * b.y * b.z, 0);
    chunk_flags.assign(std::size_t(c.x) * c.y * c.z, 0);
    view = SurfaceBricks{flags.data(), chunk_flags.data(), b, c};
  }
  int marked() const { return int(std::count(flags.begin(), flags.end(), 1)); }
};

}  // namespace

namespace {

// A 16^3 grid of TSDF values from f(x, y, z) (voxel indices), truncated to
// [-1, 1]; weight 0 where observed(x, y, z) is false.
template <class F, class O>
std::vector<Voxel> grid_of(Int3 dims, F f, O observed) {
  std::vector<Voxel> v(std::size_t(dims.x) * dims.y * dims.z);
  for (int z = 0; z < dims.z; ++z)
    for (int y = 0; y < dims.y; ++y)
      for (int x = 0; x < dims.x; ++x) {
        const float t = std::fmax(-1.0f, std::fmin(1.0f, f(x, y, z)));
        v[std::size_t(x + dims.x * (y + dims.y * z))] =
            Voxel{int16_t(std::lrint(t * kTsdfScale)), uint16_t(observed(x, y, z) ? 1 : 0)};
      }
  return v;
}

// The filtered voxel at (x, y, z), as update_collision_field computes it.
Voxel filtered_at(const VoxelGridView& g, int x, int y, int z) {
  CollisionFilter::Partial planes[2 * CollisionFilter::kRadius + 1];
  for (int k = 0; k <= 2 * CollisionFilter::kRadius; ++k)
    planes[k] = CollisionFilter::plane(g, x, y, z + k - CollisionFilter::kRadius);
  return CollisionFilter::filtered(g.voxels[g.index(x, y, z)], planes);
}

float tsdf(Voxel v) { return VoxelGridView::tsdf_of(v); }

}  // namespace

TEST(CollisionFilter, TapsAreTheBinomialOfFiveAndSumToOne) {
  float sum = 0.0f;
  for (int i = -2; i <= 2; ++i) sum += CollisionFilter::tap(i);
  EXPECT_FLOAT_EQ(sum, 1.0f);
  EXPECT_FLOAT_EQ(CollisionFilter::tap(0), 6.0f / 16.0f);
  EXPECT_FLOAT_EQ(CollisionFilter::tap(-1), 4.0f / 16.0f);
  EXPECT_FLOAT_EQ(CollisionFilter::tap(2), 1.0f / 16.0f);
}

TEST(CollisionFilter, LeavesATiltedPlaneWhereItIs) {
  // A plane through the grid at a slant, in the band (|t| < 1 everywhere the
  // filter reads): a symmetric filter of a linear field is the field.
  const Int3 dims{16, 16, 16};
  auto plane = [](int x, int y, int z) { return 0.03f * (x - 8) + 0.05f * (y - 8) - 0.02f * (z - 8); };
  std::vector<Voxel> v = grid_of(dims, plane, [](int, int, int) { return true; });
  const VoxelGridView g{v.data(), nullptr, dims, 0.01f, Vec3{0, 0, 0}};
  for (int z = 2; z < 14; ++z)
    for (int y = 2; y < 14; ++y)
      for (int x = 2; x < 14; ++x) EXPECT_NEAR(tsdf(filtered_at(g, x, y, z)), plane(x, y, z), 2e-4f);
}

TEST(CollisionFilter, CancelsReliefOfTwoVoxelsAndQuartersOneOfFour) {
  // A floor (t = (y - 8) / 4) with relief along x of amplitude 0.1: at a
  // wavelength of two voxels the filter's response is cos^4(pi / 2) = 0, at
  // four voxels cos^4(pi / 4) = 1 / 4.
  const Int3 dims{16, 16, 16};
  for (int wavelength : {2, 4}) {
    auto floor = [&](int x, int y, int) {
      return 0.25f * (y - 8) + 0.1f * std::cos(2.0f * 3.14159265f * x / float(wavelength));
    };
    std::vector<Voxel> v = grid_of(dims, floor, [](int, int, int) { return true; });
    const VoxelGridView g{v.data(), nullptr, dims, 0.01f, Vec3{0, 0, 0}};
    const float kept = wavelength == 2 ? 0.0f : 0.25f;
    for (int x = 2; x < 14; ++x) {
      const float relief = tsdf(filtered_at(g, x, 8, 8));  // the floor's own part is 0 at y = 8
      EXPECT_NEAR(relief, kept * 0.1f * std::cos(2.0f * 3.14159265f * x / float(wavelength)), 2e-4f)
          << wavelength << " " << x;
    }
  }
}

TEST(CollisionFilter, ReadsOnlyWhatWasObservedAndKeepsTheUnobservedUnknown) {
  // Half the grid unobserved (x >= 8): a plane in y beside it keeps its value
  // up to the edge (the taps renormalise over the observed half), and the
  // unobserved voxels stay unobserved.
  const Int3 dims{16, 16, 16};
  auto plane = [](int, int y, int) { return 0.25f * (y - 8); };
  std::vector<Voxel> v = grid_of(dims, plane, [](int x, int, int) { return x < 8; });
  const VoxelGridView g{v.data(), nullptr, dims, 0.01f, Vec3{0, 0, 0}};
  for (int x = 2; x < 8; ++x) EXPECT_NEAR(tsdf(filtered_at(g, x, 7, 8)), plane(x, 7, 8), 2e-4f) << x;
  EXPECT_EQ(filtered_at(g, 9, 7, 8).weight, 0);
  // At the grid's border the same holds (taps outside the grid take no part).
  EXPECT_NEAR(tsdf(filtered_at(g, 0, 7, 0)), plane(0, 7, 0), 2e-4f);
}

TEST(SurfaceBricks, MarksEveryBrickWithinOneVoxel) {
  HostBricks b(Int3{72, 24, 24});  // 9 x 3 x 3 bricks, 2 x 1 x 1 chunks
  b.view.mark_around(8, 5, 5);     // x - 1 is in brick 0, x + 1 in brick 1
  EXPECT_EQ(b.marked(), 2);
  EXPECT_TRUE(b.flags[b.view.index(0, 0, 0)] && b.flags[b.view.index(1, 0, 0)]);
  b.view.mark_around(20, 15, 16);  // inside brick 2 along x, on brick boundaries along y and z
  EXPECT_EQ(b.marked(), 6);
  for (int y : {1, 2})
    for (int z : {1, 2}) EXPECT_TRUE(b.flags[b.view.index(2, y, z)]) << y << " " << z;
  b.view.mark_around(0, 0, 0);  // the grid's corner: nothing outside it
  EXPECT_EQ(b.marked(), 6);
  EXPECT_EQ(b.chunk_flags[0], 1);
  EXPECT_EQ(b.chunk_flags[1], 0);
}

TEST(SurfaceBricks, FreeRunEndsAtTheEmptyChunkOrBrick) {
  HostBricks b(Int3{72, 24, 24});
  b.view.mark_around(12, 4, 4);  // brick (1, 0, 0)
  EXPECT_EQ(b.view.free_run(Vec3{12.5f, 4.0f, 4.0f}, Vec3{1, 0, 0}), 0.0f);
  // In the unmarked chunk x >= 64: to the chunk's end.
  EXPECT_NEAR(b.view.free_run(Vec3{70.5f, 3.2f, 3.2f}, Vec3{1, 0, 0}), 57.5f, 1e-4f);
  EXPECT_NEAR(b.view.free_run(Vec3{70.5f, 3.2f, 3.2f}, Vec3{-1, 0, 0}), 6.5f, 1e-4f);
  // In a marked chunk's unmarked brick (3, 0, 0): to the nearer brick face.
  EXPECT_NEAR(b.view.free_run(Vec3{30.25f, 3.5f, 3.5f}, Vec3{0.6f, 0.8f, 0}), (32 - 30.25f) / 0.6f, 1e-4f);
  EXPECT_NEAR(b.view.free_run(Vec3{30.25f, 3.5f, 3.5f}, Vec3{0, -0.8f, 0.6f}), 3.5f / 0.8f, 1e-4f);
}

TEST(SurfaceBricks, NoTrilinearSampleAlongAFreeRunTouchesAMarkedVoxel) {
  const Int3 voxels{80, 72, 72};
  HostBricks b(voxels);
  std::mt19937 rng(7);
  std::vector<Int3> band;
  std::uniform_int_distribution<int> ux(0, voxels.x - 1), uy(0, voxels.y - 1), uz(0, voxels.z - 1);
  for (int i = 0; i < 40; ++i) {
    band.push_back(Int3{ux(rng), uy(rng), uz(rng)});
    b.view.mark_around(band.back().x, band.back().y, band.back().z);
  }
  auto touches_band = [&](Vec3 g) {
    const int x = int(std::floor(g.x)), y = int(std::floor(g.y)), z = int(std::floor(g.z));
    for (const Int3& v : band)
      if ((v.x == x || v.x == x + 1) && (v.y == y || v.y == y + 1) && (v.z == z || v.z == z + 1)) return true;
    return false;
  };
  std::uniform_real_distribution<float> fx(0, voxels.x - 1), fy(0, voxels.y - 1), fz(0, voxels.z - 1), fd(-1, 1);
  int runs = 0;
  for (int i = 0; i < 20000; ++i) {
    const Vec3 g{fx(rng), fy(rng), fz(rng)};
    const Vec3 d = normalized(Vec3{fd(rng), fd(rng), fd(rng)});
    const float run = b.view.free_run(g, d);
    if (run <= 0.0f) continue;
    ++runs;
    for (float s = 0; s < run; s += 0.05f) {
      const Vec3 p = g + d * s;
      if (p.x < 0 || p.y < 0 || p.z < 0 || p.x > voxels.x - 1 || p.y > voxels.y - 1 || p.z > voxels.z - 1) break;
      ASSERT_FALSE(touches_band(p)) << "sample " << s << " voxels along a free run of " << run;
    }
  }
  EXPECT_GT(runs, 10000);
}

// Skipping changes where a ray samples, so a ray that grazes the sphere near
// its silhouette may meet the band at another point of the same surface, or
// miss where the march hit: both stay rare, and every hit stays on the sphere.
TEST(DenseVolume, BrickSkippingRaycastFindsWhatTheFullMarchFinds) {
  constexpr double kVoxel = 0.01;
  auto skipping = observed_sphere(float(kVoxel), true), marching = observed_sphere(float(kVoxel), false);
  const Intrinsics k = test::kinect_intrinsics();
  for (const Vec3 eye : {Vec3{0.6f, 0.4f, 0.7f}, Vec3{-0.2f, -0.5f, -0.55f}}) {
    const Rigid3 T = synthetic::look_at(eye, kCenter);
    const std::vector<Vec3> verts[2] = {test::raycast_vertices(*skipping, k, T), test::raycast_vertices(*marching, k, T)};
    int hits[2] = {0, 0}, one_only = 0, apart = 0;
    double max_radial_error = 0;
    for (std::size_t p = 0; p < verts[0].size(); ++p) {
      const bool a = is_valid(verts[0][p]), c = is_valid(verts[1][p]);
      hits[0] += a;
      hits[1] += c;
      one_only += a != c;
      if (a) max_radial_error = std::max<double>(max_radial_error, std::fabs(norm(verts[0][p] - kCenter) - kRadius));
      if (a && c && norm(verts[0][p] - verts[1][p]) > 1e-3f) ++apart;
    }
    std::printf("hits: skipping %d, marching %d; in one only %d; more than 1 mm apart %d; skipping's max radial error %.2f mm\n",
                hits[0], hits[1], one_only, apart, max_radial_error * 1000);
    EXPECT_GT(hits[1], 50000);
    EXPECT_NEAR(hits[0], hits[1], hits[1] / 1000);
    EXPECT_LT(one_only, hits[1] / 500);
    EXPECT_LT(apart, hits[1] / 100);
    // How far a hit may lie from the sphere, term by term, with voxel h = 1 cm,
    // truncation mu = 4 h, the sphere's radius R = 0.3 m seen from 1 m:
    // - the noise model is off: the depth is exact (no quantisation, no noise);
    // - the depth at a voxel's projection is bilinear between exact samples of a
    //   smooth depth map (error p^2 / (4 R cos^3) for a pixel footprint p of
    //   1.3 mm: micrometres), or the nearest pixel at a depth edge (at most
    //   half a pixel's diagonal across the surface, 0.9 mm);
    // - the TSDF's 16 bits quantise mu to 1 um;
    // - trilinear interpolation of a field linear in the distance to a sphere
    //   errs by h^2 / (4 R) = 0.08 mm;
    // - the secant steps of the raycast converge on that interpolant.
    // What dominates is the truncation: a view that sees a voxel's cell near
    // its silhouette observes nothing outside the sphere (its rays miss) and,
    // inside, a distance along the ray that grows as sqrt(2 R depth), not as
    // the depth, or nothing beyond mu. Its observations are one-sided steps
    // across the cell, and where they outweigh the views that see the cell
    // squarely, the fused field's zero moves towards the middle of the
    // cell's bracket of the surface: up to half a voxel.
    EXPECT_LT(max_radial_error, 0.5 * kVoxel);
  }
}

TEST(DenseVolume, MarchingCubesMeshIsClosedOrientedAndOnTheSurface) {
  auto vol = observed_sphere();
  const Mesh m = vol->extract_mesh();
  ASSERT_GT(m.triangle_count(), 5000u);
  ASSERT_EQ(m.positions.size(), m.colors.size());
  // Closed: every edge belongs to exactly two triangles, once in each direction.
  EXPECT_EQ(test::open_mesh_edge(m), "");
  double sum = 0;
  int outward = 0;
  for (std::size_t i = 0; i < m.positions.size(); ++i) {
    const Vec3 r = m.positions[i] - kCenter;
    sum += std::fabs(norm(r) - kRadius);
    if (dot(m.normals[i], r) > 0) ++outward;
  }
  EXPECT_LT(sum / m.positions.size(), 0.001);  // a tenth of a voxel
  EXPECT_EQ(outward, int(m.positions.size()));
}

TEST(DenseVolume, ResetForgetsEverything) {
  auto vol = observed_sphere(0.02f);
  EXPECT_GT(vol->extract_mesh().triangle_count(), 0u);
  vol->reset();
  EXPECT_EQ(vol->extract_mesh().triangle_count(), 0u);
}

TEST(DenseVolume, RejectsInvalidConfiguration) {
  VolumeConfig c = small_volume();
  c.voxel_size_m = 0;
  EXPECT_THROW(make_volume(c), std::invalid_argument);
  c = small_volume();
  c.dims = Int3{1, 10, 10};
  EXPECT_THROW(make_volume(c), std::invalid_argument);
}
