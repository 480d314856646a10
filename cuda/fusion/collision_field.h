#pragma once
// The field physics collides with: the fused TSDF low-passed at the grid's
// own resolution. Depth noise that fusion has not averaged away (a Kinect's
// disparity steps seen from a few viewpoints) leaves the fused zero crossing
// a relief of a fraction of a millimetre at one to two voxels' wavelength,
// with slopes of 5 to 10%: no more than the grid can sample, but enough to
// make a box sliding at 1.5 m/s hop and tip. A binomial filter of five taps
// per axis ([1 4 6 4 1] / 16, sigma one voxel; its response cos^4 of half
// the frequency) cancels relief of two voxels' wavelength, passes a quarter
// of one of four and 82% of one of ten, and leaves a plane where it was (a
// symmetric filter of a linear field is the field). Tracking, the
// mesh and the raycast keep the unfiltered TSDF.
#include <cmath>

#include "core/hd.h"
#include "core/voxel_grid.h"

namespace arsim::fusion {

struct CollisionFilter {
  static constexpr int kRadius = 2;  // voxels each side
  static ARSIM_HD float tap(int offset) {
    const int a = offset < 0 ? -offset : offset;
    return a == 0 ? 6.0f / 16.0f : a == 1 ? 4.0f / 16.0f : 1.0f / 16.0f;
  }

  // The filtered sum over x and y of the plane z, and the sum of the taps of
  // the observed voxels in it (unobserved ones and those outside the grid
  // take no part: the filter is renormalised over what was seen).
  struct Partial {
    float sum = 0.0f, taps = 0.0f;
  };
  static ARSIM_HD Partial plane(const VoxelGridView& g, int x, int y, int z) {
    Partial p;
    if (z < 0 || z >= g.dims.z) return p;
    for (int j = -kRadius; j <= kRadius; ++j) {
      const int yj = y + j;
      if (yj < 0 || yj >= g.dims.y) continue;
      for (int i = -kRadius; i <= kRadius; ++i) {
        const int xi = x + i;
        if (xi < 0 || xi >= g.dims.x) continue;
        const Voxel v = g.voxels[g.index(xi, yj, z)];
        if (v.weight == 0) continue;
        const float w = tap(i) * tap(j);
        p.sum += w * VoxelGridView::tsdf_of(v);
        p.taps += w;
      }
    }
    return p;
  }

  // The filtered voxel from the planes z - 2 .. z + 2 around it (planes[k]
  // for z + k - 2): unobserved stays unobserved, and the weight is the
  // voxel's own.
  static ARSIM_HD Voxel filtered(Voxel raw, const Partial planes[2 * kRadius + 1]) {
    if (raw.weight == 0) return raw;
    float sum = 0.0f, taps = 0.0f;
    for (int k = 0; k <= 2 * kRadius; ++k) {
      sum += tap(k - kRadius) * planes[k].sum;
      taps += tap(k - kRadius) * planes[k].taps;
    }
    if (!(taps > 0.0f)) return raw;
    const float t = fminf(fmaxf(sum / taps, -1.0f), 1.0f);
    return Voxel{int16_t(lrintf(t * kTsdfScale)), raw.weight};
  }
};

}  // namespace arsim::fusion
