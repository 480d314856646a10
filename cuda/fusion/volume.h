#pragma once
// The TSDF volume behind an interface: KinectFusion talks to this, so the
// dense grid and the voxel-block hash (Niessner et al. 2013; InfiniTAM) serve
// tracking and the pipeline alike (VolumeConfig::kind chooses).
#include <cstddef>
#include <memory>
#include <string>
#include <vector>

#include "core/image.h"
#include "core/math.h"
#include "core/intrinsics.h"
#include "fusion/mesh.h"
#include "fusion/tsdf_update.h"
#include "scene/scene_sdf.h"

namespace arsim::fusion {

struct Box {
  Vec3 min, max;
};

struct IntegrationParams {
  float truncation_m = 0.03f;  // TSDF truncation distance mu
  int max_weight = 128;        // running-average cap, so the model can follow change
  // Each observation weighs by the inverse variance of Kinect v1's depth
  // noise at its range (Nguyen et al. 2012), relative to 1 m and nearer:
  // where a surface was seen near and far, the near views make the model.
  // Weights then count in fusion/tsdf_update.h's kNoiseWeightUnit.
  bool depth_noise_weighting = false;
  float min_depth_m = 0.3f;
  float max_depth_m = 4.0f;
  // The projective distance d - z overstates the distance to a surface seen
  // at a slant by 1 / cos(incidence). With the frame's normals, the distance
  // can be measured along the normal instead, and observations at grazing
  // incidence (where depth is least reliable) can be left out.
  bool perpendicular_sdf = false;
  float min_incidence_cos = 0.0f;
};

// How much of a volume's storage holds data (reported in the stats).
struct VolumeUse {
  std::size_t blocks = 0, block_capacity = 0;  // a hashed volume's pool (a dense one: 0)
  std::size_t overflow_entries = 0, overflow_capacity = 0;
  // Blocks a frame's truncation band crossed that the pool (or the overflow
  // list) could not hold, summed over frames: what the model is missing.
  std::size_t blocks_refused = 0;
};

// The frame as integrate() hands it to each voxel (fusion/tsdf_update.h).
inline FrameObservation frame_observation(const IntegrationParams& p, ImageView<const float> depth,
                                          ImageView<const Rgb8> color, const Intrinsics& k,
                                          ImageView<const Vec3> normals) {
  FrameObservation f;
  f.depth = depth;
  f.color = color;
  f.normals = normals;
  f.k = k;
  f.near_m = p.min_depth_m > 1e-3f ? p.min_depth_m : 1e-3f;
  f.far_depth_m = p.max_depth_m;
  f.mu = p.truncation_m;
  f.noise_weighting = p.depth_noise_weighting;
  f.max_weight = p.max_weight * (p.depth_noise_weighting ? kNoiseWeightUnit : 1);
  f.perpendicular = p.perpendicular_sdf;
  f.min_incidence_cos = p.min_incidence_cos;
  return f;
}

class TsdfVolume {
 public:
  virtual ~TsdfVolume() = default;

  virtual std::string kind() const = 0;
  virtual Box bounds() const = 0;
  virtual float voxel_size() const = 0;
  virtual std::size_t memory_bytes() const = 0;
  virtual VolumeUse use() const { return VolumeUse{}; }
  virtual const IntegrationParams& params() const = 0;

  // Forgets everything fused so far.
  virtual void reset() = 0;

  // Fuses one metric depth image (0 = invalid) and, if color.data is not null,
  // its registered colour, seen from cam_to_world. normals (optional, camera
  // frame, invalid = NaN) enable the incidence-aware options of the params.
  virtual void integrate(ImageView<const float> depth, ImageView<const Rgb8> color, const Intrinsics& k,
                         const Rigid3& cam_to_world, ImageView<const Vec3> normals = {}) = 0;

  // Renders the zero level set seen from cam_to_world: world-frame vertices and
  // normals (invalid where no surface), and colours if colors.data is not null.
  // depth_hint (optional, same size) is a depth image just fused from this
  // pose: each ray then starts its search a little before the measured depth
  // instead of at the near plane, and falls back to the full march where the
  // hint is missing or wrong.
  virtual void raycast(const Intrinsics& k, const Rigid3& cam_to_world, ImageView<Vec3> vertices,
                       ImageView<Vec3> normals, ImageView<Rgb8> colors,
                       ImageView<const float> depth_hint = {}) const = 0;

  // Marching-cubes mesh of the zero level set, in world coordinates.
  virtual Mesh extract_mesh() const = 0;

  // Trilinear signed distance (metres, within the truncation band) at world
  // points; known[i] is 0 where the volume has not observed the point.
  virtual void sample_sdf(const std::vector<Vec3>& points, std::vector<float>& sdf_m,
                          std::vector<uint8_t>& known) const = 0;

  // The stored voxels at integer voxel coordinates (voxel (i, j, k) centred
  // at origin + (i + 0.5, j + 0.5, k + 0.5) voxel sizes); unobserved (weight
  // 0) where none is stored. For tests and tools: it copies through the host.
  virtual std::vector<Voxel> read_voxels(const std::vector<Int3>& coords) const = 0;

  // The view physics collides with (valid while the volume lives and is not
  // resized); a hashed volume's view carries its hash (core/voxel_grid.h).
  virtual scene::SceneSdf scene_sdf() const = 0;
};

enum class VolumeKind {
  Dense,   // a regular grid over a fixed box: every voxel stored
  Hashed,  // 8^3-voxel blocks where surfaces were seen, found through a spatial hash
};
const char* to_string(VolumeKind kind);

// The hashed volume's storage (core/voxel_hash.h).
struct HashParams {
  // Blocks in the pool: 2 KiB of TSDF each, and as much again with colours.
  int block_capacity = 1 << 17;
  // Buckets of BlockHashView::kSlots entries (16 bytes each), and the
  // overflow list behind them. Twice as many slots as blocks keeps the
  // lists short (Niessner et al. 2013).
  int bucket_count = 1 << 16;
  int overflow_capacity = 1 << 15;
  // Every block into one bucket (the table's collision handling under test).
  bool single_bucket = false;
};

struct VolumeConfig {
  VolumeKind kind = VolumeKind::Dense;
  // The box the volume covers, from its minimum corner: all of a dense
  // grid; for a hashed one only where it starts (the scene bounds clients
  // see until fusion reaches beyond), its voxels on the same lattice.
  Int3 dims{384, 384, 384};  // voxels per axis
  float voxel_size_m = 0.01f;
  Vec3 origin{-1.92f, -1.92f, -0.42f};  // world position of the volume's minimum corner
  IntegrationParams integration;
  // Rays cross bricks that hold no surface in one step (fusion/surface_bricks.h);
  // off only to measure what that saves. Dense only.
  bool skip_free_bricks = true;
  // The scene view physics collides with reads the TSDF low-passed at the
  // grid's resolution (fusion/collision_field.h), kept beside it (4 bytes a
  // voxel more) and, once scene_sdf() has been asked for, updated where each
  // frame is fused; false collides with the TSDF itself. Dense only: a
  // hashed volume's scene view reads its TSDF.
  bool smooth_collision_field = true;
  // Each voxel's colour (4 bytes); a volume only tracked against needs none.
  bool store_colors = true;
  HashParams hash;
};

std::unique_ptr<TsdfVolume> make_volume(const VolumeConfig& config);

// The blocks of one frame's truncation band when a wall fills the view at the
// far end of the depth range (the band 2 mu deep): what a hashed volume's pool
// must hold at least, for a camera of intrinsics k.
std::size_t blocks_for_one_frame(const VolumeConfig& config, const Intrinsics& k);
std::unique_ptr<TsdfVolume> make_dense_volume(const VolumeConfig& config);
std::unique_ptr<TsdfVolume> make_hashed_volume(const VolumeConfig& config);

}  // namespace arsim::fusion
