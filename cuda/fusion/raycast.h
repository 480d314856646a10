#pragma once
// One ray of the TSDF raycast, for the dense and the hashed grid alike: march
// from the camera to the first zero crossing from positive to negative, refine
// it by secant steps, and take the normal from the field's gradient. The
// volumes differ only in how a ray crosses space with nothing to find (a
// dense grid's bricks without surface, a hashed grid's blocks it does not
// store), which each passes in as a Skip.
#include <cmath>

#include "core/hd.h"
#include "core/image.h"
#include "core/math.h"
#include "core/voxel_grid.h"

namespace arsim::fusion {

// A Skip is called as skip(p, dir, cursor) with the march's cursor
// (core/voxel_grid.h). What it tells the march at a point: how far (in voxels along the ray)
// it can go before the field may hold a surface, and whether the space it
// crosses is observed free space (+1 throughout) or unobserved.
struct SkipRun {
  float voxels = 0.0f;  // 0: march on sample by sample
  bool observed = false;
};

struct RayHit {
  Vec3 vertex, normal;
  Rgb8 color{0, 0, 0};
};

// The march from start (metres along dir from o) to t1; t0 is where the ray
// enters the volume's range, where a search that started behind a surface
// is repeated from. mu is the truncation distance.
template <class Skip>
ARSIM_HD bool cast_ray(const VoxelGridView& g, const Skip& skip, Vec3 o, Vec3 dir, float t0, float t1, float start,
                       float mu, bool want_color, RayHit& hit_out) {
  // Consecutive samples mostly lie in one block: one cursor for the march
  // finds a hashed grid's block once.
  VoxelGridView::Cursor cursor;
  for (int attempt = 0; attempt < 2; ++attempt) {
    float t = start, t_prev = start, f_prev = 1.0f;
    bool have_prev = false, behind = false;
    while (t < t1) {
      float f;
      const Vec3 p = o + dir * t;
      const SkipRun run = skip(p, dir, cursor);
      if (run.voxels > 0.0f) {
        // Every sample up to there is +1 or unobserved: nothing to find.
        // Past observed free space the field is still +1 wherever the last
        // sample was seen; past unobserved space there is no last sample.
        t += (run.voxels + 1e-3f) * g.voxel_size;
        t_prev = t;
        f_prev = 1.0f;
        if (!run.observed) have_prev = false;
        continue;
      }
      if (!g.nearest(p, f, cursor)) {
        have_prev = false;
        t += mu;  // unobserved space: big steps are safe
        continue;
      }
      // Inside the band the sign test uses the interpolated field: the
      // nearest voxel's value can put the crossing up to a voxel off.
      if (f < 1.0f) {
        float fi;
        if (g.trilinear(p, fi, cursor)) f = fi;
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
        if (g.trilinear(o + dir * ts, fs, cursor)) {
          if (fs > 0.0f)
            ts = ts + (t - ts) * fs / (fs - f);
          else if (fs < 0.0f)
            ts = t_prev + (ts - t_prev) * f_prev / (f_prev - fs);
        }
        const Vec3 hit = o + dir * ts;
        Vec3 grad;
        if (!g.gradient(hit, grad, cursor)) return false;
        const float gn = norm(grad);
        if (gn <= 0.0f) return false;
        hit_out.vertex = hit;
        hit_out.normal = grad / gn;
        if (want_color) {
          float rgb[3];
          if (g.trilinear_color(hit, rgb, cursor))
            hit_out.color = Rgb8{uint8_t(lrintf(rgb[0])), uint8_t(lrintf(rgb[1])), uint8_t(lrintf(rgb[2]))};
        }
        return true;
      }
      have_prev = true;
      t_prev = t;
      f_prev = f;
      // The TSDF bounds the distance to the nearest surface from below; step
      // at most 0.8 of it, and never less than one voxel.
      t += max_finite(0.8f * f * mu, g.voxel_size);
    }
    // A hinted search that reaches the far side found what the frame just
    // fused: free space. Only one that started behind a surface (something
    // in the model before the measurement) searches the whole ray again.
    if (!behind || start == t0) return false;
    start = t0;
  }
  return false;
}

}  // namespace arsim::fusion
