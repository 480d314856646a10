#pragma once
// Per-voxel math of fusing depth into the dense TSDF grid (core/voxel_grid.h
// holds the grid's layout and reads, which physics shares).
#include <cstdint>

#include "core/hd.h"
#include "core/math.h"
#include "core/voxel_grid.h"

namespace arsim::fusion {

using arsim::DenseGridView;
using arsim::kTsdfScale;
using arsim::Rgba8;
using arsim::Voxel;

// Running weighted average of one observation into a voxel (Curless & Levoy
// 1996): tsdf' = (w tsdf + obs) / (w + 1), w' = min(w + 1, max_weight).
ARSIM_HD inline Voxel fuse_observation(Voxel v, float observed_tsdf, int max_weight) {
  const float w = float(v.weight);
  const float fused = (DenseGridView::tsdf_of(v) * w + observed_tsdf) / (w + 1.0f);
  Voxel out;
  out.tsdf = int16_t(lrintf(clampf(fused, -1.0f, 1.0f) * kTsdfScale));
  out.weight = uint16_t(v.weight + 1 > max_weight ? max_weight : v.weight + 1);
  return out;
}

}  // namespace arsim::fusion
