#pragma once
// Per-voxel math of fusing depth into the dense TSDF grid (core/voxel_grid.h
// holds the grid's layout and reads, which physics shares).
#include <cstdint>

#include "core/hd.h"
#include "core/math.h"
#include "core/voxel_grid.h"
#include "fusion/robust.h"

namespace arsim::fusion {

using arsim::DenseGridView;
using arsim::kTsdfScale;
using arsim::Rgba8;
using arsim::Voxel;

// Running weighted average of one observation into a voxel (Curless & Levoy
// 1996): tsdf' = (w tsdf + w_obs obs) / (w + w_obs), w' = min(w + w_obs,
// max_weight); weights in the grid's units (one per observation, or
// kNoiseWeightUnit per observation at the sensor's best range when
// observations are weighted by their depth noise).
ARSIM_HD inline Voxel fuse_observation(Voxel v, float observed_tsdf, int max_weight, int observation_weight = 1) {
  const float w = float(v.weight), w_obs = float(observation_weight);
  const float fused = (DenseGridView::tsdf_of(v) * w + observed_tsdf * w_obs) / (w + w_obs);
  Voxel out;
  out.tsdf = int16_t(lrintf(clampf(fused, -1.0f, 1.0f) * kTsdfScale));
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
  const int units = int(lrintf(float(kNoiseWeightUnit) * kinect_noise_weight_rel_1m(fmaxf(depth_m, 1.0f))));
  return units > 1 ? units : 1;
}

}  // namespace arsim::fusion
