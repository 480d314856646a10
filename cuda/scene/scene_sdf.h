#pragma once
// What physics sees of the real scene: a signed distance (metres, positive in
// free space) and its gradient at any point, by trilinear lookup in the fused
// TSDF grid, corrected to a metric distance where fusion measured it along
// slanted rays. The solver reads the scene only through this view, never the
// volume's storage; a sparse volume would hand out its own view of this shape.
#include "core/hd.h"
#include "core/math.h"
#include "core/voxel_grid.h"

namespace arsim::scene {

struct SceneSdf {
  DenseGridView grid{};
  float truncation_m = 0.0f;  // distances saturate at +-truncation
  bool present = false;       // false: no scene to collide with

  // A fused TSDF stores distances measured along the camera's rays (the
  // projective distance of KinectFusion), which overstate the distance to a
  // surface seen at incidence theta by 1 / cos(theta): the field's gradient
  // has that magnitude there, so the distance divided by it is the metric
  // distance. Queries trust stretches up to kMaxStretch: a standing camera
  // (1.5 m up) sees the floor at its sensor's 4 m range at 70 degrees, a
  // stretch of 2.9; what only grazing rays saw is not corrected further.
  static constexpr float kMaxStretch = 3.0f;

  // Metric distance and outward unit normal at p; false where the scene is
  // unknown (never observed, outside the grid), where p lies so deep behind a
  // surface that the field is flat and carries no direction, or where p is
  // at least `reach` from the scene: a contact test needs no normal there,
  // and the gradient's six trilinear samples are most of a query's cost
  // (most particles of a tank are far from its walls).
  ARSIM_HD bool query_within(Vec3 p, float reach, float& distance, Vec3& normal) const {
    if (!present) return false;
    float t;
    if (!grid.trilinear(p, t)) return false;
    const float stored = t * truncation_m;  // never less than the metric distance
    if (stored >= reach * kMaxStretch) return false;
    Vec3 g;
    if (!grid.gradient(p, g)) return false;
    const float len = norm(g);
    if (!(len > 1e-6f)) return false;
    normal = g / len;
    distance = stored / stretch_along(p, t, normal, len);
    return distance < reach;
  }

  // How much the field overstates distance at p along the normal n: its
  // slope there times the truncation distance. The slope comes from samples
  // half a voxel either side, a stencil that stays where the field is still
  // linear (a slanted floor's stored distance saturates at truncation
  // distance times cos(theta) above it), one-sided where a sample has
  // saturated. A stretch below 1 (a field flattening into saturation) leaves
  // the stored distance as it is.
  ARSIM_HD float stretch_along(Vec3 p, float t, Vec3 n, float gradient_len) const {
    const float h = 0.5f * grid.voxel_size;
    float above = 0.0f, below = 0.0f;
    const bool up = grid.trilinear(p + n * h, above) && fabsf(above) < 0.999f;
    const bool down = grid.trilinear(p - n * h, below) && fabsf(below) < 0.999f;
    const float slope = up && down ? (above - below) / (2.0f * h)
                        : up       ? (above - t) / h
                        : down     ? (t - below) / h
                                   : gradient_len;
    return fminf(fmaxf(slope * truncation_m, 1.0f), kMaxStretch);
  }
};

}  // namespace arsim::scene
