#pragma once
// Per-voxel math of fusing depth into a TSDF grid, dense or hashed
// (core/voxel_grid.h holds the grids' layout and reads, which physics shares):
// both volumes fuse a voxel by the same function, so that where both hold it
// they hold the same value.
#include <cstdint>

#include "core/hd.h"
#include "core/image.h"
#include "core/intrinsics.h"
#include "core/math.h"
#include "core/voxel_grid.h"
#include "fusion/robust.h"

namespace arsim::fusion {

using arsim::VoxelGridView;
using arsim::kTsdfScale;
using arsim::Rgba8;
using arsim::Voxel;

// Running weighted average of one observation into a voxel (Curless & Levoy
// 1996): tsdf' = (w tsdf + w_obs obs) / (w + w_obs), w' = min(w + w_obs,
// max_weight); weights in the grid's units (one per observation, or
// kNoiseWeightUnit per observation at the sensor's best range when
// observations are weighted by their depth noise).
ARSIM_HD ARSIM_INLINE Voxel fuse_observation(Voxel v, float observed_tsdf, int max_weight, int observation_weight = 1) {
  const float w = float(v.weight), w_obs = float(observation_weight);
  const float fused = (VoxelGridView::tsdf_of(v) * w + observed_tsdf * w_obs) / (w + w_obs);
  Voxel out;
  out.tsdf = int16_t(lrintf(clamp_finite(fused, -1.0f, 1.0f) * kTsdfScale));
  const int total = int(v.weight) + observation_weight;
  out.weight = uint16_t(total > max_weight ? max_weight : total);
  return out;
}

// Weight units of one observation at or nearer than 1 m, where Kinect v1's
// depth noise is at its smallest (under 2 mm), when integration weights
// observations by the inverse variance of that noise
// (IntegrationParams::depth_noise_weighting): one at 4 m (2.6 cm) counts
// 1/190 as much, and never less than one unit.
constexpr int kNoiseWeightUnit = 256;

// An observation's weight in those units: kNoiseWeightUnit at 1 m and
// nearer, times the ratio of the noise variances beyond.
ARSIM_HD inline int noise_observation_weight(float depth_m) {
  const int units = int(lrintf(float(kNoiseWeightUnit) * kinect_noise_weight_rel_1m(max_finite(depth_m, 1.0f))));
  return units > 1 ? units : 1;
}

// The measured depth where a voxel projects: bilinear between the four pixels
// around (fu, fv) when they are valid and lie on one surface (within half a
// truncation band), else the nearest pixel (u, v). Taking the nearest pixel
// alone biases slanted surfaces by up to half a pixel of depth slope.
ARSIM_HD ARSIM_INLINE float sample_depth(ImageView<const float> depth, float fu, float fv, int u, int v, float mu) {
  const int x0 = int(floorf(fu)), y0 = int(floorf(fv));
  if (x0 < 0 || y0 < 0 || x0 + 1 >= depth.width || y0 + 1 >= depth.height) return depth(u, v);
  const float d00 = depth(x0, y0), d10 = depth(x0 + 1, y0), d01 = depth(x0, y0 + 1), d11 = depth(x0 + 1, y0 + 1);
  const float lo = min_finite(min_finite(d00, d10), min_finite(d01, d11));
  const float hi = max_finite(max_finite(d00, d10), max_finite(d01, d11));
  if (lo <= 0.0f || hi - lo > 0.5f * mu) return depth(u, v);
  const float ax = fu - x0, ay = fv - y0;
  return (d00 * (1 - ax) + d10 * ax) * (1 - ay) + (d01 * (1 - ax) + d11 * ax) * ay;
}

// One depth frame as each voxel receives it: the images, where they were
// seen from, and the integration parameters in the units the update uses.
struct FrameObservation {
  ImageView<const float> depth;
  ImageView<const Rgb8> color;     // data null: no colour fused
  ImageView<const Vec3> normals;   // data null: no incidence tests
  Intrinsics k;
  float near_m, far_depth_m;  // depth fused: [near_m, far_depth_m]
  float mu;                   // truncation distance
  int max_weight;             // in the weights' units
  bool noise_weighting, perpendicular;
  float min_incidence_cos;

  // Fuses the frame into the voxel whose centre lies at p in the camera's
  // frame; false where the frame tells it nothing (outside the image or the
  // depth range, or deeper than the band behind the surface). voxel and
  // color (null: none stored) are updated in place; entered_band is set
  // when the voxel left the free-space value with this observation.
  ARSIM_HD ARSIM_INLINE bool fuse(Vec3 p, Voxel& voxel, Rgba8* color_out, bool& entered_band) const {
    entered_band = false;
    if (p.z < near_m) return false;
    const float fu = k.u(p), fv = k.v(p);
    const int u = int(floorf(fu + 0.5f));
    const int v = int(floorf(fv + 0.5f));
    if (u < 0 || v < 0 || u >= depth.width || v >= depth.height) return false;
    const float d = sample_depth(depth, fu, fv, u, v, mu);
    if (!(d >= near_m && d <= far_depth_m)) return false;  // beyond this volume's range (or invalid)
    float sdf = d - p.z;
    // Behind the surface only a band of mu along the ray is assumed solid,
    // whatever the incidence: deeper along a slanted ray may be free space.
    if (sdf < -mu) return false;
    if (normals.data) {
      const Vec3 n = normals(u, v);
      if (is_valid(n)) {
        const float ray_len = norm(p) / p.z;  // metres along the ray per metre of depth
        const float c = fabsf(dot(n, p)) / (p.z * ray_len);
        if (c < min_incidence_cos) return false;
        if (perpendicular) sdf *= ray_len * c;
      }
    }
    const Voxel old = voxel;
    const int observation_weight = noise_weighting ? noise_observation_weight(d) : 1;
    voxel = fuse_observation(old, clamp_finite(sdf / mu, -1.0f, 1.0f), max_weight, observation_weight);
    const bool was_band = old.weight != 0 && old.tsdf < int16_t(kTsdfScale);
    entered_band = voxel.tsdf < int16_t(kTsdfScale) && !was_band;
    if (color_out && color.data && fabsf(sdf) < 0.5f * mu) {
      const Rgb8 c = color(u, v);
      Rgba8 o = *color_out;
      const float w = float(o.a);  // colour observations, capped at 255
      const float inv = 1.0f / (w + 1.0f);
      o.r = uint8_t(lrintf((o.r * w + c.r) * inv));
      o.g = uint8_t(lrintf((o.g * w + c.g) * inv));
      o.b = uint8_t(lrintf((o.b * w + c.b) * inv));
      o.a = uint8_t(o.a < 255 ? o.a + 1 : 255);
      *color_out = o;
    }
    return true;
  }
};

}  // namespace arsim::fusion
