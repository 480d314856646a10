// The hashed volume against the dense grid fed the same frames: the same
// voxels where both hold them, the same raycast, mesh and scene distances;
// its hash table when every block collides; and what it does at its limits.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "fusion/kinfu.h"
#include "fusion/volume.h"
#include "scene/scene_sdf.h"
#include "scene_query_kernels.h"
#include "synthetic/room.h"
#include "test_util.h"

using namespace arsim;
using namespace arsim::fusion;

namespace {

const Vec3 kCenter{0.0f, 0.0f, 0.0f};
constexpr float kRadius = 0.3f;

// A dense grid of n^3 voxels centred on the origin, or a hashed volume on
// the same lattice (the same origin and voxel size).
VolumeConfig config_of(VolumeKind kind, float voxel = 0.01f, int n = 128) {
  VolumeConfig c;
  c.kind = kind;
  c.dims = Int3{n, n, n};
  c.voxel_size_m = voxel;
  c.origin = Vec3{-n * voxel / 2, -n * voxel / 2, -n * voxel / 2};
  c.integration.truncation_m = 4 * voxel;
  c.smooth_collision_field = false;  // the scene view reads the TSDF itself, as the hashed one does
  c.hash.block_capacity = 1 << 14;
  c.hash.bucket_count = 1 << 13;
  c.hash.overflow_capacity = 1 << 12;
  return c;
}

synthetic::SceneDesc sphere_scene() { return test::sphere_scene(kCenter, kRadius); }
std::vector<Rigid3> views_around_the_sphere() { return test::views_around(kCenter, 1.0f); }

void integrate_views(const std::vector<Rigid3>& poses, const synthetic::SceneDesc* scene, bool noise,
                     const Intrinsics& k, std::initializer_list<TsdfVolume*> volumes) {
  DeviceImage<float> d(k.width, k.height);
  DeviceImage<Rgb8> c(k.width, k.height);
  for (std::size_t i = 0; i < poses.size(); ++i) {
    const auto f = test::render(poses[i], noise, scene, uint32_t(i), k);
    d.buffer().upload(f.depth);
    c.buffer().upload(f.color);
    for (TsdfVolume* v : volumes) v->integrate(d.view(), c.view(), k, poses[i]);
  }
}

std::vector<Int3> all_voxels(Int3 dims) {
  std::vector<Int3> coords;
  coords.reserve(std::size_t(dims.x) * dims.y * dims.z);
  for (int z = 0; z < dims.z; ++z)
    for (int y = 0; y < dims.y; ++y)
      for (int x = 0; x < dims.x; ++x) coords.push_back(Int3{x, y, z});
  return coords;
}

struct Agreement {
  long both = 0, equal = 0, max_tsdf_step = 0;
  long dense_band = 0, band_held = 0;  // the dense grid's voxels inside the band, and those the hash holds
  long hashed_only = 0;
};

Agreement compare(const std::vector<Voxel>& dense, const std::vector<Voxel>& hashed) {
  Agreement a;
  for (std::size_t i = 0; i < dense.size(); ++i) {
    const Voxel d = dense[i], h = hashed[i];
    if (d.weight != 0 && d.tsdf < int16_t(kTsdfScale)) {
      ++a.dense_band;
      a.band_held += h.weight != 0;
    }
    if (h.weight != 0 && d.weight == 0) ++a.hashed_only;
    if (d.weight == 0 || h.weight == 0) continue;
    ++a.both;
    if (d.weight == h.weight) {
      ++a.equal;
      a.max_tsdf_step = std::max<long>(a.max_tsdf_step, std::labs(long(d.tsdf) - long(h.tsdf)));
    }
  }
  return a;
}

}  // namespace

// The room through the Kinect noise model along the first second of its
// path: every block the first frame's band crosses is stored from that
// frame on, so wherever both volumes hold a voxel with the same number of
// observations, they hold the same value (both fuse it by one function, from
// the same voxel centre); and the hash holds the dense grid's band.
TEST(HashedVolume, HoldsTheDenseGridsVoxelsWhereBothSawTheSameFrames) {
  const auto& room = synthetic::room_scene();
  const Intrinsics k = test::kinect_intrinsics();
  std::vector<Rigid3> poses;
  for (int i = 0; i < 8; ++i) poses.push_back(room.camera_pose(i / 8.0));
  VolumeConfig dc = config_of(VolumeKind::Dense, 0.02f, 192);
  dc.integration.truncation_m = 0.06f;
  dc.origin = poses[0] * Vec3{0, 0, 1.5f} - Vec3{1.92f, 1.92f, 1.92f};
  VolumeConfig hc = dc;
  hc.kind = VolumeKind::Hashed;
  auto dense = make_volume(dc), hashed = make_volume(hc);
  integrate_views(poses, &room.scene, true, k, {dense.get(), hashed.get()});

  const std::vector<Int3> coords = all_voxels(dc.dims);
  const Agreement a = compare(dense->read_voxels(coords), hashed->read_voxels(coords));
  std::printf(
      "voxels both hold %ld, with equal weights %ld (largest tsdf difference %ld of 32767); dense band %ld, "
      "held by the hash %ld; the hash alone %ld; %zu blocks\n",
      a.both, a.equal, a.max_tsdf_step, a.dense_band, a.band_held, a.hashed_only, hashed->use().blocks);
  ASSERT_GT(a.dense_band, 50000);
  EXPECT_EQ(a.hashed_only, 0) << "the hash holds voxels the dense grid never observed";
  // Float rounding only: one step of the 16-bit TSDF.
  EXPECT_LE(a.max_tsdf_step, 1);
  // Equal weights wherever the block was stored from the first frame that
  // observed the voxel; a block first crossed by a later frame's band lacks
  // the free-space observations the dense grid made before.
  EXPECT_GT(a.equal, a.both * 95 / 100);
  // The bands of the rays cover the band of the voxels but at depth edges,
  // where a voxel's bilinear depth comes from a neighbouring pixel.
  EXPECT_GT(a.band_held, a.dense_band * 995 / 1000);
}

// Every block in one bucket: the bucket's slots and then one overflow list
// of hundreds hold them all, and the volume holds exactly what one with a
// spread table holds.
TEST(HashedVolume, EveryBlockInOneBucketChangesNoVoxel) {
  const synthetic::SceneDesc scene = sphere_scene();
  const Intrinsics k = test::kinect_intrinsics().level(2);  // 160 x 120: every lookup walks the whole list
  const std::vector<Rigid3> all = views_around_the_sphere();
  const std::vector<Rigid3> poses(all.begin(), all.begin() + 6);
  VolumeConfig spread = config_of(VolumeKind::Hashed, 0.02f, 64);
  VolumeConfig one = spread;
  one.hash.single_bucket = true;
  auto a = make_volume(spread), b = make_volume(one);
  integrate_views(poses, &scene, false, k, {a.get(), b.get()});
  ASSERT_EQ(a->use().blocks, b->use().blocks);
  std::printf("%zu blocks, %zu of them in the overflow list\n", b->use().blocks, b->use().overflow_entries);
  // The bucket's slots, then the list: every block but the first four.
  EXPECT_GT(b->use().blocks, 50u);
  EXPECT_EQ(b->use().overflow_entries, b->use().blocks - 4);
  EXPECT_EQ(b->use().blocks_refused, 0u);
  const std::vector<Int3> coords = all_voxels(Int3{64, 64, 64});
  const std::vector<Voxel> va = a->read_voxels(coords), vb = b->read_voxels(coords);
  long observed = 0, differ = 0;
  for (std::size_t i = 0; i < va.size(); ++i) {
    observed += va[i].weight != 0;
    differ += va[i].weight != vb[i].weight || va[i].tsdf != vb[i].tsdf;
  }
  EXPECT_GT(observed, 10000);
  EXPECT_EQ(differ, 0);
  // And what it raycasts.
  const Rigid3 T = synthetic::look_at(Vec3{0.6f, 0.4f, 0.7f}, kCenter);
  const std::vector<Vec3> hits[2] = {test::raycast_vertices(*a, k, T), test::raycast_vertices(*b, k, T)};
  int found = 0;
  for (std::size_t p = 0; p < hits[0].size(); ++p) {
    ASSERT_EQ(is_valid(hits[0][p]), is_valid(hits[1][p]));
    if (!is_valid(hits[0][p])) continue;
    ++found;
    EXPECT_EQ(hits[0][p].x, hits[1][p].x);
  }
  EXPECT_GT(found, 2000);
}

// The sphere from 26 views: the raycast from a new viewpoint and the mesh
// of the hashed volume are the dense grid's, up to the voxels the hash
// stores with fewer free-space observations.
TEST(HashedVolume, RaycastsAndMeshesAsTheDenseGridDoes) {
  const synthetic::SceneDesc scene = sphere_scene();
  const Intrinsics k = test::kinect_intrinsics();
  auto dense = make_volume(config_of(VolumeKind::Dense)), hashed = make_volume(config_of(VolumeKind::Hashed));
  integrate_views(views_around_the_sphere(), &scene, false, k, {dense.get(), hashed.get()});

  for (const Vec3 eye : {Vec3{0.6f, 0.4f, 0.7f}, Vec3{-0.2f, -0.5f, -0.55f}}) {
    const Rigid3 T = synthetic::look_at(eye, kCenter);
    std::vector<Vec3> verts[2], norms[2];
    std::vector<Rgb8> cols[2];
    int i = 0;
    for (const TsdfVolume* vol : {dense.get(), hashed.get()}) {
      DeviceImage<Vec3> v(k.width, k.height), n(k.width, k.height);
      DeviceImage<Rgb8> c(k.width, k.height);
      vol->raycast(k, T, v.view(), n.view(), c.view());
      verts[i] = v.buffer().download();
      norms[i] = n.buffer().download();
      cols[i++] = c.buffer().download();
    }
    int hits[2] = {0, 0}, one_only = 0, apart = 0, red = 0;
    double max_radial_error = 0;
    for (std::size_t p = 0; p < verts[0].size(); ++p) {
      const bool a = is_valid(verts[0][p]), c = is_valid(verts[1][p]);
      hits[0] += a;
      hits[1] += c;
      one_only += a != c;
      if (!c) continue;
      max_radial_error = std::max<double>(max_radial_error, std::fabs(norm(verts[1][p] - kCenter) - kRadius));
      red += cols[1][p].r > 100 && cols[1][p].r > 2 * cols[1][p].g;
      if (a && (norm(verts[0][p] - verts[1][p]) > 1e-3f || dot(norms[0][p], norms[1][p]) < 0.99f)) ++apart;
    }
    std::printf(
        "hits: dense %d, hashed %d; in one only %d; more than 1 mm or 8 degrees apart %d; hashed's max "
        "radial error %.2f mm\n",
        hits[0], hits[1], one_only, apart, max_radial_error * 1000);
    EXPECT_GT(hits[0], 50000);
    EXPECT_NEAR(hits[1], hits[0], hits[0] / 200);
    EXPECT_LT(one_only, hits[0] / 200);
    EXPECT_LT(apart, hits[0] / 100);
    EXPECT_GT(red, hits[1] * 99 / 100);
    EXPECT_LT(max_radial_error, 0.005);  // half a voxel, as the dense grid's bound
  }

  const Mesh md = dense->extract_mesh(), mh = hashed->extract_mesh();
  std::printf("mesh: dense %zu triangles, hashed %zu\n", md.triangle_count(), mh.triangle_count());
  ASSERT_GT(mh.triangle_count(), 5000u);
  EXPECT_NEAR(double(mh.triangle_count()), double(md.triangle_count()), md.triangle_count() * 0.01);
  // Closed across the blocks' seams: every edge in two triangles, once each way.
  EXPECT_EQ(test::open_mesh_edge(mh), "");
  double sum = 0;
  for (const Vec3& p : mh.positions) sum += std::fabs(norm(p - kCenter) - kRadius);
  EXPECT_LT(sum / mh.positions.size(), 0.001);  // a tenth of a voxel
}

// Physics' view of the hashed volume: distances and normals at points near
// the sphere, many of them near block borders (where a trilinear cell or the
// gradient's stencil reads two to eight blocks), as a dense grid holding the
// same voxels gives them: no seam between blocks.
TEST(HashedVolume, ThePhysicsViewReadsAcrossBlockBordersAsADenseGridOfTheSameVoxels) {
  const synthetic::SceneDesc scene = sphere_scene();
  const Intrinsics k = test::kinect_intrinsics();
  const std::vector<Rigid3> views = views_around_the_sphere();
  const VolumeConfig c = config_of(VolumeKind::Hashed);
  auto hashed = make_volume(c);
  integrate_views({views[5], views[9], views[13]}, &scene, true, k, {hashed.get()});
  const test::DenseGridCopy dense(hashed->read_voxels(all_voxels(c.dims)), c.dims, c.voxel_size_m, c.origin);
  const scene::SceneSdf sd = dense.sdf(c.integration.truncation_m), sh = hashed->scene_sdf();
  ASSERT_TRUE(sh.grid.hashed());
  ASSERT_FALSE(sd.grid.hashed());

  std::mt19937 rng(7);
  std::uniform_real_distribution<float> unit(-1.0f, 1.0f);
  std::vector<Vec3> points;
  const float side = kBlockSide * c.voxel_size_m;
  for (int i = 0; i < 30000; ++i) {
    // Within 3 cm of the sphere, a third of them snapped to within a tenth
    // of a voxel of a block border on one axis, a third on all three.
    Vec3 p = kCenter + normalized(Vec3{unit(rng), unit(rng), unit(rng)}) * (kRadius + 0.03f * unit(rng));
    float* axes[3] = {&p.x, &p.y, &p.z};
    for (int a = 0; a < (i % 3 == 0 ? 0 : i % 3 == 1 ? 1 : 3); ++a) {
      float& x = *axes[(i + a) % 3];
      x = c.origin.x + (std::round((x - c.origin.x) / side) + 0.0125f * unit(rng)) * side;
    }
    points.push_back(p);
  }
  const auto a = test::query_scene(sd, points, 0.03f), b = test::query_scene(sh, points, 0.03f);
  int answered = 0, at_corners = 0;
  for (std::size_t i = 0; i < points.size(); ++i) {
    ASSERT_EQ(a[i].found, b[i].found) << "at " << points[i].x << ", " << points[i].y << ", " << points[i].z;
    if (!a[i].found) continue;
    ++answered;
    at_corners += i % 3 == 2;
    ASSERT_EQ(a[i].distance, b[i].distance);
    ASSERT_EQ(a[i].normal.x, b[i].normal.x);
    ASSERT_EQ(a[i].normal.y, b[i].normal.y);
    ASSERT_EQ(a[i].normal.z, b[i].normal.z);
  }
  std::printf("%d of %zu queries answered, %d of them by a corner of blocks\n", answered, points.size(), at_corners);
  EXPECT_GT(answered, 3000);
  EXPECT_GT(at_corners, 1000);
}

// A wall 5 m away, beyond the box a dense grid would cover: the hashed
// volume stores it and its bounds grow to hold it.
TEST(HashedVolume, FusesBeyondItsStartingBox) {
  const Intrinsics k = test::kinect_intrinsics();
  VolumeConfig c = config_of(VolumeKind::Hashed, 0.02f, 64);  // a box of 1.28 m around the origin
  c.integration.truncation_m = 0.06f;
  c.integration.max_depth_m = 6.0f;
  auto vol = make_volume(c);
  DeviceImage<float> d(k.width, k.height);
  d.buffer().upload(std::vector<float>(k.width * k.height, 5.0f));
  vol->integrate(d.view(), ImageView<const Rgb8>{}, k, rigid_identity());
  std::vector<float> sdf;
  std::vector<uint8_t> known;
  vol->sample_sdf({Vec3{0.3f, -0.2f, 5.0f}, Vec3{0.3f, -0.2f, 4.97f}}, sdf, known);
  ASSERT_TRUE(known[0] && known[1]);
  EXPECT_NEAR(sdf[0], 0.0f, 0.002f);
  EXPECT_NEAR(sdf[1], 0.03f, 0.002f);
  EXPECT_GT(vol->bounds().max.z, 5.0f);
  // The band of a wall seen fronto-parallel at 5 m: 4.6 m x 3.4 m over 16 cm
  // blocks, two or three deep.
  EXPECT_GT(vol->use().blocks, 600u);
  EXPECT_LT(vol->use().blocks, 3000u);
}

// A pool of 60 blocks, where two views of the sphere's band need 178: what
// it holds it keeps and fuses, what it cannot hold is counted (once a frame
// for each pixel's band that crossed it), and raycasts and meshes go on from
// what it has.
TEST(HashedVolume, AFullPoolKeepsWhatItHasAndCountsWhatItCannotHold) {
  const synthetic::SceneDesc scene = sphere_scene();
  const Intrinsics k = test::kinect_intrinsics();
  VolumeConfig c = config_of(VolumeKind::Hashed);
  c.hash.block_capacity = 60;
  auto vol = make_volume(c);
  const std::vector<Rigid3> poses = views_around_the_sphere();
  integrate_views({poses[3], poses[4]}, &scene, false, k, {vol.get()});
  EXPECT_EQ(vol->use().blocks, 60u);
  EXPECT_GT(vol->use().blocks_refused, 1000u);
  // What it holds is where it was: on the sphere but at the edges of the
  // blocks it holds, where a cell's other corners are missing.
  int hits = 0, off = 0;
  for (const Vec3& p : test::raycast_vertices(*vol, k, poses[3]))
    if (is_valid(p)) {
      ++hits;
      off += std::fabs(norm(p - kCenter) - kRadius) > 0.005f;
    }
  EXPECT_GT(hits, 5000);
  EXPECT_LT(off, hits / 100);
  EXPECT_GT(vol->extract_mesh().triangle_count(), 100u);
  vol->reset();
  EXPECT_EQ(vol->use().blocks, 0u);
  EXPECT_EQ(vol->extract_mesh().triangle_count(), 0u);
}

TEST(HashedVolume, RefusesAStorageItCannotHave) {
  VolumeConfig c = config_of(VolumeKind::Hashed);
  c.hash.block_capacity = 0;
  EXPECT_THROW(make_volume(c), std::invalid_argument);
  c = config_of(VolumeKind::Hashed);
  c.hash.bucket_count = 0;
  EXPECT_THROW(make_volume(c), std::invalid_argument);
}

// One frame of Kinect v1 at 5 mm: a wall across the view at 4 m spans
// 640 * 4 / 525 = 4.88 m by 3.66 m, 123 by 93 blocks of 4 cm (counting the
// partial one at each side), and its band of 2 x 3 cm crosses three layers
// of them: 34,317 blocks, which a pool of 1,000 cannot hold.
TEST(HashedVolume, APoolThatCannotHoldOneFrameIsRefusedWithTheNumberItNeeds) {
  KinfuConfig c;
  c.volume.kind = VolumeKind::Hashed;
  c.volume.voxel_size_m = 0.005f;
  c.volume.hash.block_capacity = 1000;
  EXPECT_EQ(blocks_for_one_frame(c.volume, test::kinect_intrinsics()), 34317u);
  try {
    KinectFusion fusion(c, test::kinect_intrinsics());
    FAIL() << "a pool of 1000 blocks was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(),
                 "volume.block_capacity: 1000 blocks cannot hold one frame: a wall across the view at "
                 "volume.max_depth_m (4.00 m) needs 34317");
  }
  c.volume.hash.block_capacity = 34317;
  EXPECT_NO_THROW(KinectFusion(c, test::kinect_intrinsics()));
}
