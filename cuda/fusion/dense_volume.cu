// Dense TSDF grid: integration, raycast and marching cubes over a regular grid.
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "core/parallel.h"
#include "fusion/collision_field.h"
#include "fusion/tsdf_update.h"
#include "fusion/grid_kernels.h"
#include "fusion/raycast.h"
#include "fusion/surface_bricks.h"
#include "fusion/volume.h"

namespace arsim::fusion {

namespace {

// Inclusive-exclusive voxel index range.
struct VoxelRange {
  Int3 lo, hi;
  bool empty() const { return lo.x >= hi.x || lo.y >= hi.y || lo.z >= hi.z; }
};

struct DepthRange {
  float lo, hi;
};

struct DepthMinMax {
  ARSIM_HD DepthRange operator()(DepthRange a, DepthRange b) const {
    return DepthRange{fminf(a.lo, b.lo), fmaxf(a.hi, b.hi)};
  }
};

class DenseTsdfVolume final : public TsdfVolume {
 public:
  explicit DenseTsdfVolume(const VolumeConfig& c) : config_(c) {
    const auto& d = c.dims;
    if (d.x < 2 || d.y < 2 || d.z < 2) throw std::invalid_argument("volume dims must be at least 2 per axis");
    if (double(d.x) * d.y * d.z > 2.0e9) throw std::invalid_argument("volume dims exceed 2^31 voxels");
    if (!(c.voxel_size_m > 0.0f)) throw std::invalid_argument("voxel size must be positive");
    if (!(c.integration.truncation_m > 0.0f)) throw std::invalid_argument("truncation must be positive");
    const std::size_t n = std::size_t(d.x) * d.y * d.z;
    voxels_.resize(n);
    if (c.store_colors) colors_.resize(n);
    const Int3 bd = SurfaceBricks::dims_for(d), cd = SurfaceBricks::dims_for(d, SurfaceBricks::kChunkShift);
    brick_flags_.resize(std::size_t(bd.x) * bd.y * bd.z);
    if (c.smooth_collision_field) collision_.resize(n);
    chunk_flags_.resize(std::size_t(cd.x) * cd.y * cd.z);
    reset();
  }

  std::string kind() const override { return "dense"; }
  Box bounds() const override {
    const auto& d = config_.dims;
    return Box{config_.origin, config_.origin + Vec3{float(d.x), float(d.y), float(d.z)} * config_.voxel_size_m};
  }
  float voxel_size() const override { return config_.voxel_size_m; }
  std::size_t memory_bytes() const override {
    return voxels_.bytes() + colors_.bytes() + collision_.bytes() + brick_flags_.bytes() + chunk_flags_.bytes();
  }
  const IntegrationParams& params() const override { return config_.integration; }

  void reset() override {
    voxels_.fill_zero();
    colors_.fill_zero();
    if (config_.smooth_collision_field) collision_.fill_zero();
    collision_current_ = true;  // both empty
    brick_flags_.fill_zero();
    chunk_flags_.fill_zero();
  }

  void integrate(ImageView<const float> depth, ImageView<const Rgb8> color, const Intrinsics& k,
                 const Rigid3& cam_to_world, ImageView<const Vec3> normals) override;
  void raycast(const Intrinsics& k, const Rigid3& cam_to_world, ImageView<Vec3> vertices, ImageView<Vec3> normals,
               ImageView<Rgb8> colors, ImageView<const float> depth_hint) const override;
  Mesh extract_mesh() const override;
  std::vector<Voxel> read_voxels(const std::vector<Int3>& coords) const override {
    return read_grid_voxels(view(), coords);
  }
  void sample_sdf(const std::vector<Vec3>& points, std::vector<float>& sdf_m,
                  std::vector<uint8_t>& known) const override;
  // Refilters the collision field where the voxels of `changed` can reach it.
  // Public only because nvcc refuses device lambdas in private member functions.
  void update_collision_field(VoxelRange changed) const;

  // The first request for the scene view starts the collision field's upkeep
  // (filtering what was fused so far at once, then each frame's change): a
  // volume that only tracks and renders pays nothing for it.
  scene::SceneSdf scene_sdf() const override {
    scene::SceneSdf s;
    s.grid = view();
    if (config_.smooth_collision_field) {
      collision_wanted_ = true;
      if (!collision_current_) update_collision_field(VoxelRange{Int3{0, 0, 0}, config_.dims});
      collision_current_ = true;
      s.grid.voxels = const_cast<Voxel*>(collision_.data());
    }
    s.truncation_m = config_.integration.truncation_m;
    s.present = true;
    return s;
  }

 private:
  VoxelGridView view() const {
    return VoxelGridView{const_cast<Voxel*>(voxels_.data()), const_cast<Rgba8*>(colors_.data()), config_.dims,
                         config_.voxel_size_m, config_.origin};
  }
  SurfaceBricks bricks() const {
    return SurfaceBricks{const_cast<uint8_t*>(brick_flags_.data()), const_cast<uint8_t*>(chunk_flags_.data()),
                         SurfaceBricks::dims_for(config_.dims),
                         SurfaceBricks::dims_for(config_.dims, SurfaceBricks::kChunkShift)};
  }
  VoxelRange frustum_range(const Intrinsics& k, const Rigid3& cam_to_world, DepthRange depth) const;

  VolumeConfig config_;
  DeviceBuffer<Voxel> voxels_;
  DeviceBuffer<Rgba8> colors_;
  // The TSDF filtered for physics (fusion/collision_field.h), kept up to date
  // once someone has asked for it; current: it matches the TSDF.
  mutable DeviceBuffer<Voxel> collision_;
  mutable bool collision_wanted_ = false, collision_current_ = true;
  DeviceBuffer<uint8_t> brick_flags_, chunk_flags_;
  McTables mc_tables_;
};

// Voxels that can receive an update lie inside the viewing frustum between the
// near clipping plane (free space in front of a surface is fused too, so
// things that moved away are carved out) and the farthest measurement plus
// the truncation band; only the grid-aligned box around that frustum is visited.
VoxelRange DenseTsdfVolume::frustum_range(const Intrinsics& k, const Rigid3& T, DepthRange depth) const {
  const float mu = config_.integration.truncation_m;
  const float zn = std::max(config_.integration.min_depth_m, 1e-3f), zf = depth.hi + mu;
  Vec3 lo{1e30f, 1e30f, 1e30f}, hi{-1e30f, -1e30f, -1e30f};
  const float us[2] = {-0.5f, k.width - 0.5f}, vs[2] = {-0.5f, k.height - 0.5f}, zs[2] = {zn, zf};
  for (float z : zs)
    for (float u : us)
      for (float v : vs) {
        const Vec3 w = T * k.unproject(u, v, z);
        lo = vmin(lo, w);
        hi = vmax(hi, w);
      }
  const Vec3 glo = (lo - config_.origin) / config_.voxel_size_m;
  const Vec3 ghi = (hi - config_.origin) / config_.voxel_size_m;
  const auto& d = config_.dims;
  VoxelRange r;
  r.lo = Int3{clampi(int(std::floor(glo.x)), 0, d.x), clampi(int(std::floor(glo.y)), 0, d.y),
              clampi(int(std::floor(glo.z)), 0, d.z)};
  r.hi = Int3{clampi(int(std::ceil(ghi.x)) + 1, 0, d.x), clampi(int(std::ceil(ghi.y)) + 1, 0, d.y),
              clampi(int(std::ceil(ghi.z)) + 1, 0, d.z)};
  return r;
}

void DenseTsdfVolume::integrate(ImageView<const float> depth, ImageView<const Rgb8> color, const Intrinsics& k,
                                const Rigid3& cam_to_world, ImageView<const Vec3> normals) {
  const float far_depth = config_.integration.max_depth_m;
  DepthRange dr = transform_reduce(
      "depth_range", depth.size(),
      [=] ARSIM_DEVICE_LAMBDA(int i) -> DepthRange {
        const float d = depth[i];
        return d > 0.0f ? DepthRange{d, d} : DepthRange{1e30f, -1e30f};
      },
      DepthRange{1e30f, -1e30f}, DepthMinMax());
  if (dr.lo > dr.hi) return;  // nothing measured
  // A voxel is fused only from depth within this volume's range, and only
  // within mu behind it: none beyond the nearer of the farthest measurement
  // and the range's end (plus mu) can change, so a volume of a shorter range
  // (the tracking model's) visits only the frustum to that range.
  dr.hi = std::min(dr.hi, far_depth);
  const VoxelRange r = frustum_range(k, cam_to_world, dr);
  if (r.empty()) return;

  const VoxelGridView g = view();
  const Rigid3 world_to_cam = inverse(cam_to_world);
  const FrameObservation frame = frame_observation(config_.integration, depth, color, k, normals);
  const bool has_color = color.data != nullptr && config_.store_colors;
  const int nx = r.hi.x - r.lo.x, ny = r.hi.y - r.lo.y;
  const Int3 lo = r.lo;
  const int z_end = r.hi.z;
  const SurfaceBricks bricks = this->bricks();
  // One thread per (x, y) column walking z: consecutive threads touch
  // consecutive voxels.
  const float near = frame.near_m, far = dr.hi + frame.mu;
  parallel_for_2d("tsdf_integrate", nx, ny, [=] ARSIM_DEVICE_LAMBDA(int cx, int cy) {
    const int x = lo.x + cx, y = lo.y + cy;
    const Vec3 p0 = world_to_cam * g.center(x, y, lo.z);
    const Vec3 step = rotate(world_to_cam, Vec3{0.0f, 0.0f, g.voxel_size});
    // The column is a line p0 + i * step in the camera frame; clip it to the
    // frustum's six half-spaces so that only voxels that can project into the
    // image between the near plane and the far measurement are visited.
    float i_lo = 0.0f, i_hi = float(z_end - lo.z);
    const Vec3 planes[6] = {{0, 0, 1},   {0, 0, -1},  {k.fx, 0, k.cx + 0.5f}, {-k.fx, 0, float(k.width) - 0.5f - k.cx},
                            {0, k.fy, k.cy + 0.5f}, {0, -k.fy, float(k.height) - 0.5f - k.cy}};
    const float offsets[6] = {-near, far, 0, 0, 0, 0};
    for (int j = 0; j < 6; ++j) {
      // a . p + b >= 0 along the column.
      const float a0 = dot(planes[j], p0) + offsets[j], a1 = dot(planes[j], step);
      if (fabsf(a1) < 1e-12f) {
        if (a0 < 0.0f) return;
        continue;
      }
      const float root = -a0 / a1;
      if (a1 > 0.0f) i_lo = fmaxf(i_lo, root);
      else i_hi = fminf(i_hi, root);
    }
    if (i_lo >= i_hi) return;
    const int z_first = lo.z + int(floorf(i_lo));
    const int z_clip = lo.z + int(ceilf(i_hi)) + 1, z_last = z_clip < z_end ? z_clip : z_end;
    for (int z = z_first; z < z_last; ++z) {
      // Each voxel's position from its own centre (not a running sum along
      // the column), so that a hashed volume fed the same frame computes the
      // same value for it.
      const Vec3 p = world_to_cam * g.center(x, y, z);
      const int idx = g.index(x, y, z);
      const Voxel old = g.voxels[idx];
      Voxel fused = old;
      bool entered_band;
      if (!frame.fuse(p, fused, has_color ? g.colors + idx : nullptr, entered_band)) continue;
      // Free space seen again at full weight changes nothing: skip the store.
      if (fused.tsdf != old.tsdf || fused.weight != old.weight) g.voxels[idx] = fused;
      // A voxel entering the band marks its bricks; one already in it did so before.
      if (entered_band) bricks.mark_around(x, y, z);
    }
  });
  if (config_.smooth_collision_field) {
    if (collision_wanted_) update_collision_field(r);
    else collision_current_ = false;
  }
}

// The filter reaches two voxels, so the voxels within two of the integrated
// range are the ones whose filtered value can have changed. Only bricks that
// hold or border a surface (SurfaceBricks' marks, which cover every voxel
// that has left the free-space value and one voxel around it) are filtered:
// elsewhere every observed voxel is free space, and filtering free space gives
// free space, less an error of 1% where a surface lies two voxels away.
// One thread per column walks z with the five planes' partial sums in a ring.
void DenseTsdfVolume::update_collision_field(VoxelRange changed) const {
  constexpr int reach = CollisionFilter::kRadius;
  const auto& d = config_.dims;
  const Int3 lo{std::max(changed.lo.x - reach, 0), std::max(changed.lo.y - reach, 0), std::max(changed.lo.z - reach, 0)};
  const Int3 hi{std::min(changed.hi.x + reach, d.x), std::min(changed.hi.y + reach, d.y),
                std::min(changed.hi.z + reach, d.z)};
  const VoxelGridView g = view();
  Voxel* out = collision_.data();
  const SurfaceBricks bricks = this->bricks();
  parallel_for_2d("collision_field", hi.x - lo.x, hi.y - lo.y, [=] ARSIM_DEVICE_LAMBDA(int cx, int cy) {
    const int x = lo.x + cx, y = lo.y + cy;
    const int bx = x >> SurfaceBricks::kShift, by = y >> SurfaceBricks::kShift;
    auto marked = [&](int z) {
      return z >= 0 && z < g.dims.z && bricks.flags[bricks.index(bx, by, z >> SurfaceBricks::kShift)] != 0;
    };
    CollisionFilter::Partial planes[2 * reach + 1];
    // planes[k] holds z + k - reach once the walk reaches z; those of
    // unmarked stretches are not needed and stay empty.
    for (int k = 0; k < 2 * reach; ++k) {
      const int zk = lo.z + k - reach;
      planes[k + 1] = marked(zk - reach) || marked(zk) || marked(zk + reach) ? CollisionFilter::plane(g, x, y, zk)
                                                                             : CollisionFilter::Partial{};
    }
    for (int z = lo.z; z < hi.z; ++z) {
      for (int k = 0; k < 2 * reach; ++k) planes[k] = planes[k + 1];
      const int zn = z + reach;
      planes[2 * reach] = marked(zn - reach) || marked(zn) || marked(zn + reach)
                              ? CollisionFilter::plane(g, x, y, zn)
                              : CollisionFilter::Partial{};
      const int idx = g.index(x, y, z);
      const Voxel raw = g.voxels[idx];
      out[idx] = marked(z) ? CollisionFilter::filtered(raw, planes) : raw;
    }
  });
}

void DenseTsdfVolume::raycast(const Intrinsics& k, const Rigid3& cam_to_world, ImageView<Vec3> vertices,
                              ImageView<Vec3> normals, ImageView<Rgb8> colors, ImageView<const float> depth_hint) const {
  const VoxelGridView g = view();
  const Box b = bounds();
  const float mu = config_.integration.truncation_m;
  const float near = config_.integration.min_depth_m, far = config_.integration.max_depth_m;
  const Rigid3 T = cam_to_world;
  const bool want_color = colors.data != nullptr && config_.store_colors;
  const bool have_hint = depth_hint.data != nullptr;
  // Samples are valid only between the outermost voxel centres.
  const float half = 0.5f * g.voxel_size;
  const Vec3 bmin = b.min + Vec3{half, half, half}, bmax = b.max - Vec3{half, half, half};
  const bool skip = config_.skip_free_bricks;
  const SurfaceBricks bricks = this->bricks();
  parallel_for_2d("tsdf_raycast", vertices.width, vertices.height, [=] ARSIM_DEVICE_LAMBDA(int x, int y) {
    vertices(x, y) = invalid_vec3();
    normals(x, y) = invalid_vec3();
    if (want_color) colors(x, y) = Rgb8{0, 0, 0};
    const Vec3 ray_cam = k.unproject(float(x), float(y), 1.0f);
    const float ray_len = norm(ray_cam);  // metres of ray per metre of depth
    const Vec3 dir = rotate(T, ray_cam / ray_len);
    const Vec3 o = T.t;
    // Slab intersection with the volume.
    float t0 = near * ray_len, t1 = far * ray_len;
    const float ov[3] = {o.x, o.y, o.z}, dv[3] = {dir.x, dir.y, dir.z};
    const float lo[3] = {bmin.x, bmin.y, bmin.z}, hi[3] = {bmax.x, bmax.y, bmax.z};
    for (int a = 0; a < 3; ++a) {
      if (fabsf(dv[a]) < 1e-9f) {
        if (ov[a] < lo[a] || ov[a] > hi[a]) return;
        continue;
      }
      float ta = (lo[a] - ov[a]) / dv[a], tb = (hi[a] - ov[a]) / dv[a];
      if (ta > tb) {
        const float s = ta;
        ta = tb;
        tb = s;
      }
      t0 = fmaxf(t0, ta);
      t1 = fminf(t1, tb);
    }
    if (t0 >= t1) return;

    // With a hint, search from two truncation bands before the measured
    // surface rather than from the near plane.
    float start = t0;
    if (have_hint) {
      const float d = depth_hint(x, y);
      if (d > 0.0f) start = fmaxf(t0, (d - 2.0f * mu) * ray_len);
    }
    const auto free_bricks = [&](Vec3 p, Vec3 ray, VoxelGridView::Cursor&) {
      return SkipRun{skip ? bricks.free_run(g.to_grid(p), ray) : 0.0f, true};
    };
    RayHit hit;
    if (!cast_ray(g, free_bricks, o, dir, t0, t1, start, mu, want_color, hit)) return;
    vertices(x, y) = hit.vertex;
    normals(x, y) = hit.normal;
    if (want_color) colors(x, y) = hit.color;
  });
}

Mesh DenseTsdfVolume::extract_mesh() const {
  // Only the cells of marked bricks are visited: a cell with a sign change
  // has a corner that left the free-space value, and that corner marked the
  // bricks of every voxel within one of it, the cell's base voxel among them
  // (fusion/surface_bricks.h). The same triangles as a march over the whole
  // grid, at the cost of the bricks near a surface.
  static_assert(SurfaceBricks::kSize == kBlockSide, "bricks are marching cubes' blocks");
  const SurfaceBricks surface = bricks();
  const int brick_count = surface.dims.x * surface.dims.y * surface.dims.z;
  DeviceBuffer<int> marked(brick_count);
  const int marked_count = select_indices(
      "mc_bricks", brick_count, [=] ARSIM_DEVICE_LAMBDA(int b) { return surface.flags[b] != 0; }, marked.data());
  DeviceBuffer<Int3> origins(std::max(marked_count, 1));
  Int3* origin = origins.data();
  const int* brick = marked.data();
  const Int3 bd = surface.dims;
  parallel_for("mc_brick_origins", marked_count, [=] ARSIM_DEVICE_LAMBDA(int i) {
    const int b = brick[i];
    origin[i] = Int3{(b % bd.x) << kBlockShift, ((b / bd.x) % bd.y) << kBlockShift, (b / (bd.x * bd.y)) << kBlockShift};
  });
  const Int3 d = config_.dims;
  return march_blocks(view(), origins.data(), marked_count, Int3{d.x - 1, d.y - 1, d.z - 1}, mc_tables_);
}

void DenseTsdfVolume::sample_sdf(const std::vector<Vec3>& points, std::vector<float>& sdf_m,
                                 std::vector<uint8_t>& known) const {
  sample_grid(view(), config_.integration.truncation_m, points, sdf_m, known);
}

}  // namespace

std::unique_ptr<TsdfVolume> make_dense_volume(const VolumeConfig& config) {
  return std::make_unique<DenseTsdfVolume>(config);
}

const char* to_string(VolumeKind kind) { return kind == VolumeKind::Hashed ? "hashed" : "dense"; }

std::unique_ptr<TsdfVolume> make_volume(const VolumeConfig& config) {
  return config.kind == VolumeKind::Hashed ? make_hashed_volume(config) : make_dense_volume(config);
}

}  // namespace arsim::fusion
