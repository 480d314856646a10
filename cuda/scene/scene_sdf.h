#pragma once
// What physics sees of the real scene: a signed distance (metres, positive in
// free space) and its gradient at any point, by trilinear lookup in the fused
// TSDF grid. The solver reads the scene only through this view, never the
// volume's storage; a sparse volume would hand out its own view of this shape.
#include "core/hd.h"
#include "core/math.h"
#include "core/voxel_grid.h"

namespace arsim::scene {

struct SceneSdf {
  DenseGridView grid{};
  float truncation_m = 0.0f;  // distances saturate at +-truncation
  bool present = false;       // false: no scene to collide with

  // Distance and outward unit normal at p; false where the scene is unknown
  // (never observed, outside the grid), where p lies so deep behind a
  // surface that the field is flat and carries no direction, or where p is
  // at least `reach` from the scene: a contact test needs no normal there,
  // and the gradient's six trilinear samples are most of a query's cost
  // (most particles of a tank are far from its walls).
  ARSIM_HD bool query_within(Vec3 p, float reach, float& distance, Vec3& normal) const {
    if (!present) return false;
    float t;
    if (!grid.trilinear(p, t)) return false;
    if (t * truncation_m >= reach) return false;
    Vec3 g;
    if (!grid.gradient(p, g)) return false;
    const float len = norm(g);
    if (!(len > 1e-6f)) return false;
    distance = t * truncation_m;
    normal = g / len;
    return true;
  }
};

}  // namespace arsim::scene
