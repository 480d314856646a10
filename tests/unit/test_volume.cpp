// The dense TSDF volume: integration against the known signed distance,
// raycasting and marching cubes of an observed sphere.
#include <gtest/gtest.h>

#include <cmath>
#include <algorithm>
#include <map>

#include "fusion/volume.h"
#include "synthetic/room.h"
#include "test_util.h"

using namespace arsim;
using namespace arsim::fusion;

namespace {

DenseVolumeConfig small_volume(float voxel = 0.01f, int n = 128) {
  DenseVolumeConfig c;
  c.dims = Int3{n, n, n};
  c.voxel_size_m = voxel;
  c.origin = Vec3{-n * voxel / 2, -n * voxel / 2, -n * voxel / 2};
  c.integration.truncation_m = 4 * voxel;
  return c;
}

const Vec3 kCenter{0.0f, 0.0f, 0.0f};
constexpr float kRadius = 0.3f;

synthetic::SceneDesc sphere_scene() {
  synthetic::SceneBuilder b;
  const int m = b.material({0.8f, 0.1f, 0.1f});
  b.begin_group();
  b.add(synthetic::Shape::Sphere, kCenter, {kRadius, 0, 0}, m);
  b.end_group(true);
  return b.scene();
}

// Integrates the sphere seen from 26 directions at 1 m (rings of 8 at -45, 0
// and 45 degrees elevation, and the poles).
std::unique_ptr<TsdfVolume> observed_sphere(float voxel = 0.01f) {
  auto vol = make_dense_volume(small_volume(voxel));
  const synthetic::SceneDesc scene = sphere_scene();
  const Intrinsics k = test::kinect_intrinsics();
  std::vector<Vec3> eyes = {{0, 1, 0.01f}, {0, -1, 0.01f}};
  for (float el : {-0.785f, 0.0f, 0.785f})
    for (int i = 0; i < 8; ++i) {
      const float az = i * 0.785f;
      eyes.push_back(Vec3{std::cos(el) * std::cos(az), std::sin(el), std::cos(el) * std::sin(az)});
    }
  for (const Vec3& e : eyes) {
    const Rigid3 T = synthetic::look_at(e, kCenter);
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
  auto vol = make_dense_volume(small_volume());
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

TEST(DenseVolume, MarchingCubesMeshIsClosedOrientedAndOnTheSurface) {
  auto vol = observed_sphere();
  const Mesh m = vol->extract_mesh();
  ASSERT_GT(m.triangle_count(), 5000u);
  ASSERT_EQ(m.positions.size(), m.colors.size());
  // Closed: every edge belongs to exactly two triangles, once in each direction.
  std::map<std::pair<uint32_t, uint32_t>, int> directed;
  for (std::size_t t = 0; t < m.triangle_count(); ++t)
    for (int e = 0; e < 3; ++e) ++directed[{m.indices[3 * t + e], m.indices[3 * t + (e + 1) % 3]}];
  for (const auto& [edge, count] : directed) {
    ASSERT_EQ(count, 1) << "edge used twice in one direction";
    ASSERT_EQ(directed.count({edge.second, edge.first}), 1u) << "boundary edge " << edge.first << "-" << edge.second;
  }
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
  DenseVolumeConfig c = small_volume();
  c.voxel_size_m = 0;
  EXPECT_THROW(make_dense_volume(c), std::invalid_argument);
  c = small_volume();
  c.dims = Int3{1, 10, 10};
  EXPECT_THROW(make_dense_volume(c), std::invalid_argument);
}
