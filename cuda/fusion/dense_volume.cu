// Dense TSDF grid: integration, raycast and marching cubes over a regular grid.
#include <thrust/binary_search.h>
#include <thrust/unique.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "core/parallel.h"
#include "fusion/collision_field.h"
#include "fusion/dense_grid.h"
#include "fusion/marching_cubes_table.h"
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

// The marching-cubes cells of a list of bricks, brick by brick: cell i is
// voxel i % kCells of brick bricks[i / kCells] (x fastest); false where that
// voxel is not the base of a cell (the grid's last voxel along an axis).
struct BrickCells {
  static constexpr int kCells = SurfaceBricks::kSize * SurfaceBricks::kSize * SurfaceBricks::kSize;
  const int* bricks;
  Int3 brick_dims;
  Int3 cell_dims;  // cells per axis: voxels - 1
  ARSIM_HD bool operator()(int i, int& x, int& y, int& z) const {
    constexpr int s = SurfaceBricks::kShift, m = SurfaceBricks::kSize - 1;
    const int b = bricks[i / kCells], v = i % kCells;
    const int bx = b % brick_dims.x, by = (b / brick_dims.x) % brick_dims.y, bz = b / (brick_dims.x * brick_dims.y);
    x = (bx << s) + (v & m);
    y = (by << s) + ((v >> s) & m);
    z = (bz << s) + (v >> (2 * s));
    return x < cell_dims.x && y < cell_dims.y && z < cell_dims.z;
  }
};

// Case index of a marching-cubes cell (corner voxel at x, y, z), or -1 where a
// corner is unobserved or a sign change jumps across the whole truncation band
// (the back of a surface next to free space seen from elsewhere), which is not
// a surface.
struct CellClassifier {
  DenseGridView g;
  ARSIM_HD int operator()(int x, int y, int z) const {
    float f[8];
    int cube = 0;
    for (int c = 0; c < 8; ++c) {
      const Voxel v = g.voxels[g.index(x + (c & 1), y + ((c >> 1) & 1), z + ((c >> 2) & 1))];
      if (v.weight == 0) return -1;
      f[c] = DenseGridView::tsdf_of(v);
      if (f[c] < 0.0f) cube |= 1 << c;
    }
    if (cube == 0 || cube == 255) return cube;
    for (int e = 0; e < 12; ++e) {
      const int c0 = mc_edge_base_corner(e), c1 = c0 | (1 << mc_edge_axis(e));
      if ((f[c0] < 0.0f) != (f[c1] < 0.0f) && fabsf(f[c0] - f[c1]) > 1.0f) return -1;
    }
    return cube;
  }
};

class DenseTsdfVolume final : public TsdfVolume {
 public:
  explicit DenseTsdfVolume(const DenseVolumeConfig& c) : config_(c) {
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
    const McTable& t = marching_cubes_table();
    std::vector<int8_t> tri(256 * 3 * kMcMaxTriangles);
    std::vector<uint8_t> count(256);
    for (int i = 0; i < 256; ++i) {
      std::copy(t.triangles[i].begin(), t.triangles[i].end(), tri.begin() + i * 3 * kMcMaxTriangles);
      count[i] = t.triangle_count[i];
    }
    mc_triangles_.upload(tri);
    mc_counts_.upload(count);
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
  DenseGridView view() const {
    return DenseGridView{const_cast<Voxel*>(voxels_.data()), const_cast<Rgba8*>(colors_.data()), config_.dims,
                         config_.voxel_size_m, config_.origin};
  }
  SurfaceBricks bricks() const {
    return SurfaceBricks{const_cast<uint8_t*>(brick_flags_.data()), const_cast<uint8_t*>(chunk_flags_.data()),
                         SurfaceBricks::dims_for(config_.dims),
                         SurfaceBricks::dims_for(config_.dims, SurfaceBricks::kChunkShift)};
  }
  VoxelRange frustum_range(const Intrinsics& k, const Rigid3& cam_to_world, DepthRange depth) const;

  DenseVolumeConfig config_;
  DeviceBuffer<Voxel> voxels_;
  DeviceBuffer<Rgba8> colors_;
  // The TSDF filtered for physics (fusion/collision_field.h), kept up to date
  // once someone has asked for it; current: it matches the TSDF.
  mutable DeviceBuffer<Voxel> collision_;
  mutable bool collision_wanted_ = false, collision_current_ = true;
  DeviceBuffer<uint8_t> brick_flags_, chunk_flags_;
  DeviceBuffer<int8_t> mc_triangles_;
  DeviceBuffer<uint8_t> mc_counts_;
};

// The measured depth where a voxel projects: bilinear between the four pixels
// around (fu, fv) when they are valid and lie on one surface (within half a
// truncation band), else the nearest pixel (u, v). Taking the nearest pixel
// alone biases slanted surfaces by up to half a pixel of depth slope.
ARSIM_HD inline float sample_depth(ImageView<const float> depth, float fu, float fv, int u, int v, float mu) {
  const int x0 = int(floorf(fu)), y0 = int(floorf(fv));
  if (x0 < 0 || y0 < 0 || x0 + 1 >= depth.width || y0 + 1 >= depth.height) return depth(u, v);
  const float d00 = depth(x0, y0), d10 = depth(x0 + 1, y0), d01 = depth(x0, y0 + 1), d11 = depth(x0 + 1, y0 + 1);
  const float lo = fminf(fminf(d00, d10), fminf(d01, d11)), hi = fmaxf(fmaxf(d00, d10), fmaxf(d01, d11));
  if (lo <= 0.0f || hi - lo > 0.5f * mu) return depth(u, v);
  const float ax = fu - x0, ay = fv - y0;
  return (d00 * (1 - ax) + d10 * ax) * (1 - ay) + (d01 * (1 - ax) + d11 * ax) * ay;
}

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
  const float near = std::max(config_.integration.min_depth_m, 1e-3f), far_depth = config_.integration.max_depth_m;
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

  const DenseGridView g = view();
  const Rigid3 world_to_cam = inverse(cam_to_world);
  const float mu = config_.integration.truncation_m;
  const bool noise_weighting = config_.integration.depth_noise_weighting;
  const int max_w = config_.integration.max_weight * (noise_weighting ? kNoiseWeightUnit : 1);
  const bool has_color = color.data != nullptr && config_.store_colors;
  const int nx = r.hi.x - r.lo.x, ny = r.hi.y - r.lo.y;
  const Int3 lo = r.lo;
  const int z_end = r.hi.z;
  const bool use_normals = normals.data != nullptr;
  const bool perpendicular = config_.integration.perpendicular_sdf;
  const float min_cos = config_.integration.min_incidence_cos;
  const SurfaceBricks bricks = this->bricks();
  // One thread per (x, y) column walking z: consecutive threads touch
  // consecutive voxels, and the camera-frame position advances by a constant.
  const float far = dr.hi + mu;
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
    Vec3 p = p0 + step * float(z_first - lo.z);
    for (int z = z_first; z < z_last; ++z, p += step) {
      if (p.z < near) continue;
      const float fu = k.u(p), fv = k.v(p);
      const int u = int(floorf(fu + 0.5f));
      const int v = int(floorf(fv + 0.5f));
      if (u < 0 || v < 0 || u >= depth.width || v >= depth.height) continue;
      const float d = sample_depth(depth, fu, fv, u, v, mu);
      if (!(d >= near && d <= far_depth)) continue;  // beyond this volume's range (or invalid)
      float sdf = d - p.z;
      // Behind the surface only a band of mu along the ray is assumed solid,
      // whatever the incidence: deeper along a slanted ray may be free space.
      if (sdf < -mu) continue;
      if (use_normals) {
        const Vec3 n = normals(u, v);
        if (is_valid(n)) {
          const float ray_len = norm(p) / p.z;  // metres along the ray per metre of depth
          const float c = fabsf(dot(n, p)) / (p.z * ray_len);
          if (c < min_cos) continue;
          if (perpendicular) sdf *= ray_len * c;
        }
      }
      const int idx = g.index(x, y, z);
      const Voxel old = g.voxels[idx];
      const int observation_weight = noise_weighting ? noise_observation_weight(d) : 1;
      const Voxel fused = fuse_observation(old, clampf(sdf / mu, -1.0f, 1.0f), max_w, observation_weight);
      // Free space seen again at full weight changes nothing: skip the store.
      if (fused.tsdf != old.tsdf || fused.weight != old.weight) g.voxels[idx] = fused;
      // A voxel entering the band marks its bricks; one already in it did so before.
      const bool was_band = old.weight != 0 && old.tsdf < int16_t(kTsdfScale);
      if (fused.tsdf < int16_t(kTsdfScale) && !was_band) bricks.mark_around(x, y, z);
      if (has_color && fabsf(sdf) < 0.5f * mu) {
        const Rgb8 c = color(u, v);
        Rgba8 o = g.colors[idx];
        const float w = float(o.a);  // colour observations, capped at 255
        const float inv = 1.0f / (w + 1.0f);
        o.r = uint8_t(lrintf((o.r * w + c.r) * inv));
        o.g = uint8_t(lrintf((o.g * w + c.g) * inv));
        o.b = uint8_t(lrintf((o.b * w + c.b) * inv));
        o.a = uint8_t(o.a < 255 ? o.a + 1 : 255);
        g.colors[idx] = o;
      }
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
  const DenseGridView g = view();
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
  const DenseGridView g = view();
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
    for (int attempt = 0; attempt < 2; ++attempt) {
      float t = start, t_prev = start, f_prev = 1.0f;
      bool have_prev = false, behind = false;
      while (t < t1) {
        float f;
        const Vec3 p = o + dir * t;
        if (skip) {
          const float run = bricks.free_run(g.to_grid(p), dir);
          if (run > 0.0f) {
            // Every sample up to there is +1 or unobserved: nothing to find.
            // Past it the field is still +1 wherever the last sample was seen.
            t += (run + 1e-3f) * g.voxel_size;
            t_prev = t;
            f_prev = 1.0f;
            continue;
          }
        }
        if (!g.nearest(p, f)) {
          have_prev = false;
          t += mu;  // unobserved space: big steps are safe
          continue;
        }
        // Inside the band the sign test uses the interpolated field: the
        // nearest voxel's value can put the crossing up to a voxel off.
        if (f < 1.0f) {
          float fi;
          if (g.trilinear(p, fi)) f = fi;
        }
        if (f < 0.0f) {
          if (!have_prev) {
            behind = true;  // started behind a surface
            break;
          }
          // Zero crossing between t_prev and t: a secant step, then one more
          // on whichever side the field at the first estimate lies.
          float ts = t_prev + (t - t_prev) * f_prev / (f_prev - f);
          float fs;
          if (g.trilinear(o + dir * ts, fs)) {
            if (fs > 0.0f) ts = ts + (t - ts) * fs / (fs - f);
            else if (fs < 0.0f) ts = t_prev + (ts - t_prev) * f_prev / (f_prev - fs);
          }
          const Vec3 hit = o + dir * ts;
          Vec3 grad;
          if (!g.gradient(hit, grad)) return;
          const float gn = norm(grad);
          if (gn <= 0.0f) return;
          vertices(x, y) = hit;
          normals(x, y) = grad / gn;
          if (want_color) {
            float rgb[3];
            if (g.trilinear_color(hit, rgb))
              colors(x, y) = Rgb8{uint8_t(lrintf(rgb[0])), uint8_t(lrintf(rgb[1])), uint8_t(lrintf(rgb[2]))};
          }
          return;
        }
        have_prev = true;
        t_prev = t;
        f_prev = f;
        // The TSDF bounds the distance to the nearest surface from below; step
        // at most 0.8 of it, and never less than one voxel.
        t += fmaxf(0.8f * f * mu, g.voxel_size);
      }
      // A hinted search that reaches the far side found what the frame just
      // fused: free space. Only one that started behind a surface (something
      // in the model before the measurement) searches the whole ray again.
      if (!behind || start == t0) return;
      start = t0;
    }
  });
}

Mesh DenseTsdfVolume::extract_mesh() const {
  const DenseGridView g = view();
  const Int3 d = config_.dims;
  const int8_t* tri = mc_triangles_.data();
  const uint8_t* tri_count = mc_counts_.data();

  const CellClassifier cell_case{g};

  // Only the cells of marked bricks are visited: a cell with a sign change
  // has a corner that left the free-space value, and that corner marked the
  // bricks of every voxel within one of it, the cell's base voxel among them
  // (fusion/surface_bricks.h). The same triangles as a march over the whole
  // grid, at the cost of the bricks near a surface.
  const SurfaceBricks surface = bricks();
  const int brick_count = surface.dims.x * surface.dims.y * surface.dims.z;
  DeviceBuffer<int> marked(brick_count);
  const int marked_count = select_indices(
      "mc_bricks", brick_count, [=] ARSIM_DEVICE_LAMBDA(int b) { return surface.flags[b] != 0; }, marked.data());
  const BrickCells cell_of{marked.data(), surface.dims, Int3{d.x - 1, d.y - 1, d.z - 1}};
  const int cells = marked_count * BrickCells::kCells;

  DeviceBuffer<int> offsets(cells);
  int* off = offsets.data();
  parallel_for("mc_count", cells, [=] ARSIM_DEVICE_LAMBDA(int i) {
    int x, y, z;
    const int cube = cell_of(i, x, y, z) ? cell_case(x, y, z) : -1;
    off[i] = cube < 0 ? 0 : tri_count[cube];
  });
  const int triangles = exclusive_scan_total("mc_scan", off, cells);
  Mesh mesh;
  if (triangles == 0) return mesh;

  // Each triangle corner names its grid edge by 3 * (base voxel index) + axis,
  // so cells sharing an edge share the vertex.
  DeviceBuffer<long long> corner_edges(std::size_t(triangles) * 3);
  long long* ce = corner_edges.data();
  parallel_for("mc_emit", cells, [=] ARSIM_DEVICE_LAMBDA(int i) {
    int x, y, z;
    if (!cell_of(i, x, y, z)) return;
    const int cube = cell_case(x, y, z);
    if (cube <= 0 || cube == 255) return;
    const int n = tri_count[cube];
    const int8_t* tr = tri + cube * 3 * kMcMaxTriangles;
    for (int j = 0; j < 3 * n; ++j) {
      const int e = tr[j];
      const int axis = mc_edge_axis(e), c0 = mc_edge_base_corner(e);
      const long long base = g.index(x + (c0 & 1), y + ((c0 >> 1) & 1), z + ((c0 >> 2) & 1));
      ce[3ll * off[i] + j] = 3 * base + axis;
    }
  });

  DeviceBuffer<long long> unique_edges(corner_edges.size());
  backend::copy_device_to_device(unique_edges.data(), ce, corner_edges.bytes());
  long long* ue = unique_edges.data();
  thrust::sort(thrust::device, ue, ue + corner_edges.size());
  const int vertices = int(thrust::unique(thrust::device, ue, ue + corner_edges.size()) - ue);
  check_launch("mc_unique");

  DeviceBuffer<uint32_t> indices(corner_edges.size());
  thrust::lower_bound(thrust::device, ue, ue + vertices, ce, ce + corner_edges.size(), indices.data());
  check_launch("mc_index");

  DeviceBuffer<Vec3> positions(vertices);
  DeviceBuffer<Rgb8> colors(vertices);
  Vec3* pos = positions.data();
  Rgb8* col = colors.data();
  const int sx = 1, sy = d.x, sz = d.x * d.y;
  parallel_for("mc_vertices", vertices, [=] ARSIM_DEVICE_LAMBDA(int i) {
    const long long id = ue[i];
    const int axis = int(id % 3);
    const int a = int(id / 3);
    const int b = a + (axis == 0 ? sx : (axis == 1 ? sy : sz));
    const float fa = DenseGridView::tsdf_of(g.voxels[a]), fb = DenseGridView::tsdf_of(g.voxels[b]);
    const float s = fa / (fa - fb);
    const int x = a % d.x, y = (a / d.x) % d.y, z = a / (d.x * d.y);
    const Vec3 ca = g.center(x, y, z);
    Vec3 off3{0, 0, 0};
    if (axis == 0) off3.x = g.voxel_size;
    if (axis == 1) off3.y = g.voxel_size;
    if (axis == 2) off3.z = g.voxel_size;
    pos[i] = ca + off3 * s;
    if (!g.colors) {
      col[i] = Rgb8{0, 0, 0};
      return;
    }
    const Rgba8 qa = g.colors[a], qb = g.colors[b];
    col[i] = Rgb8{uint8_t(lrintf(qa.r + (qb.r - qa.r) * s)), uint8_t(lrintf(qa.g + (qb.g - qa.g) * s)),
                  uint8_t(lrintf(qa.b + (qb.b - qa.b) * s))};
  });

  mesh.positions = positions.download();
  mesh.colors = colors.download();
  mesh.indices = indices.download();
  // Area-weighted vertex normals from the faces (cheap on the host, and well
  // defined even where the TSDF gradient is not).
  mesh.normals.assign(mesh.positions.size(), Vec3{0, 0, 0});
  for (std::size_t t = 0; t + 2 < mesh.indices.size(); t += 3) {
    const uint32_t i0 = mesh.indices[t], i1 = mesh.indices[t + 1], i2 = mesh.indices[t + 2];
    const Vec3 n = cross(mesh.positions[i1] - mesh.positions[i0], mesh.positions[i2] - mesh.positions[i0]);
    mesh.normals[i0] += n;
    mesh.normals[i1] += n;
    mesh.normals[i2] += n;
  }
  for (auto& n : mesh.normals) n = normalized(n);
  return mesh;
}

void DenseTsdfVolume::sample_sdf(const std::vector<Vec3>& points, std::vector<float>& sdf_m,
                                 std::vector<uint8_t>& known) const {
  DeviceBuffer<Vec3> p;
  p.upload(points);
  DeviceBuffer<float> d(points.size());
  DeviceBuffer<uint8_t> k(points.size());
  const Vec3* pp = p.data();
  float* dp = d.data();
  uint8_t* kp = k.data();
  const DenseGridView g = view();
  const float mu = config_.integration.truncation_m;
  parallel_for("tsdf_sample", int(points.size()), [=] ARSIM_DEVICE_LAMBDA(int i) {
    float f = 0.0f;
    const bool ok = g.trilinear(pp[i], f);
    dp[i] = ok ? f * mu : 0.0f;
    kp[i] = ok ? 1 : 0;
  });
  sdf_m = d.download();
  known = k.download();
}

}  // namespace

std::unique_ptr<TsdfVolume> make_dense_volume(const DenseVolumeConfig& config) {
  return std::make_unique<DenseTsdfVolume>(config);
}

}  // namespace arsim::fusion
