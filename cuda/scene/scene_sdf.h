#pragma once
// What physics sees of the real scene: a signed distance (metres, positive in
// free space) and its gradient at any point, by trilinear lookup in the fused
// TSDF grid, measured to the field's zero crossing (a metric distance where
// fusion measured it along slanted rays). The solver reads the scene only through this view, never the
// volume's storage; a hashed volume's view carries its hash, and the reads
// cross its blocks' borders as a dense grid's cross voxels.
#include "core/hd.h"
#include "core/math.h"
#include "core/voxel_grid.h"

namespace arsim::scene {

struct SceneSdf {
  VoxelGridView grid{};
  float truncation_m = 0.0f;  // distances saturate at +-truncation
  bool present = false;       // false: no scene to collide with

  // A fused TSDF stores distances measured along the camera's rays (the
  // projective distance of KinectFusion), which overstate the distance to a
  // surface seen at incidence theta by 1 / cos(theta); and away from its
  // zero crossing the field is only as good as the rays that ended near
  // there, so on a floor whose crossing is flat to 0.3 mm the value 1 cm
  // above it wanders by 3 mm, bumps a sliding body feels. What fusion
  // averages best is the crossing itself, so a query measures the distance
  // to it: from p down the field's normal to where the field is zero
  // (Newton steps against the field's slope, which is 1 / cos(theta) in
  // TSDF units per truncation distance). Queries start only where the stored
  // distance is under kMaxStretch times their reach: a standing camera (1.5 m
  // up) sees the floor at its sensor's 4 m range at 70 degrees, a stretch of
  // 2.9; what only grazing rays saw is found that much later.
  static constexpr float kMaxStretch = 3.0f;

  // Metric distance and outward unit normal at p; false where the scene is
  // unknown (never observed, outside the grid), where p lies so deep behind a
  // surface that the field is flat and carries no direction, or where p is
  // at least `reach` from the scene: a contact test needs no normal there,
  // and the gradient's six trilinear samples are most of a query's cost
  // (most particles of a tank are far from its walls).
  ARSIM_HD bool query_within(Vec3 p, float reach, float& distance, Vec3& normal) const {
    if (!present) return false;
    // A hashed grid finds the block of a query's samples once.
    VoxelGridView::Cursor cursor;
    float t;
    if (!grid.trilinear(p, t, cursor)) return false;
    const float stored = t * truncation_m;  // never less than the metric distance
    if (stored >= reach * kMaxStretch) return false;
    Vec3 g;
    if (!grid.gradient(p, g, cursor)) return false;
    const float len = norm(g);
    if (!(len > 1e-6f)) return false;
    normal = g / len;
    // Along the normal is the distance to a plane; towards a concave corner
    // (a floor meeting a wall) the normal leads to the corner, farther than
    // either face, and there the stored value is the nearer one: a distance
    // measured along rays is never shorter than the metric one, on either
    // side of the surface.
    float along_normal = distance_to_crossing(p, t, normal, len, cursor);
    // Beyond half the band the field's direction is its weakest: there the
    // frames that saw the surface at a slant had clamped their samples at
    // the truncation, and the mean of clamped and unclamped values bends it
    // (on a tank floor fused at 5 mm, 12 to 18 degrees 2.5 to 3 cm up, where
    // water's share of the scene in its density is still read, and the water
    // never came to rest). The normal is taken again where p's way to the
    // surface meets it, where fusion measured best, and the distance is
    // p's height above that tangent plane.
    if (fabsf(t) > 0.5f) {
      const Vec3 foot = p - normal * along_normal;
      Vec3 g_foot;
      if (grid.gradient(foot, g_foot, cursor)) {
        const float len_foot = norm(g_foot);
        if (len_foot > 1e-6f && dot(g_foot, normal) > 0.0f) {
          normal = g_foot / len_foot;
          along_normal = dot(p - foot, normal);
        }
      }
    }
    distance = stored >= 0.0f ? fminf(along_normal, stored) : fmaxf(along_normal, stored);
    return distance < reach;
  }

  // The distance from p along -n to the field's zero crossing (negative
  // behind the surface). The first step divides the stored distance by the
  // field's slope at p; the next ones use the slope between the last two
  // samples (secant steps), which near the crossing is the crossing's own.
  // Where a sample leaves the observed band, the last estimate stands.
  ARSIM_HD float distance_to_crossing(Vec3 p, float t, Vec3 n, float gradient_len,
                                      VoxelGridView::Cursor& cursor) const {
    float s0 = 0.0f, f0 = t;
    float slope = fminf(fmaxf(stretch_along(p, t, n, gradient_len, cursor), 1.0f), kMaxStretch) / truncation_m;
    float s1 = t / slope;
    for (int step = 0; step < 3; ++step) {
      float f1;
      if (!grid.trilinear(p - n * s1, f1, cursor) || fabsf(f1) >= 0.999f) break;
      if (fabsf(f1) * truncation_m < 1e-5f) break;  // within 10 microns of the crossing
      if (fabsf(f0) < 0.999f && f0 != f1) {
        const float secant = (f0 - f1) / (s1 - s0);
        if (secant > 0.5f / truncation_m && secant < 2.0f * kMaxStretch / truncation_m) slope = secant;
      }
      s0 = s1, f0 = f1;
      s1 = s1 + f1 / slope;
    }
    return s1;
  }

  // How much the field overstates distance at p along the normal n: its
  // slope there times the truncation distance, from samples half a voxel
  // either side (one-sided where one has saturated), else the gradient's.
  ARSIM_HD float stretch_along(Vec3 p, float t, Vec3 n, float gradient_len, VoxelGridView::Cursor& cursor) const {
    const float h = 0.5f * grid.voxel_size;
    float above = 0.0f, below = 0.0f;
    const bool up = grid.trilinear(p + n * h, above, cursor) && fabsf(above) < 0.999f;
    const bool down = grid.trilinear(p - n * h, below, cursor) && fabsf(below) < 0.999f;
    const float slope = up && down ? (above - below) / (2.0f * h)
                        : up       ? (above - t) / h
                        : down     ? (t - below) / h
                                   : gradient_len;
    return slope * truncation_m;
  }
};

}  // namespace arsim::scene
