#pragma once
// Pinhole intrinsics of a depth image (pixel centres at integer coordinates).
#include "core/hd.h"
#include "core/math.h"

namespace arsim {

struct Intrinsics {
  float fx = 0, fy = 0, cx = 0, cy = 0;
  int width = 0, height = 0;

  ARSIM_HD Vec3 unproject(float u, float v, float depth) const {
    return Vec3{(u - cx) * depth / fx, (v - cy) * depth / fy, depth};
  }
  // Pixel coordinates of a camera-frame point (z > 0 assumed by callers).
  ARSIM_HD float u(Vec3 p) const { return fx * p.x / p.z + cx; }
  ARSIM_HD float v(Vec3 p) const { return fy * p.y / p.z + cy; }
  // Intrinsics of pyramid level `level` (each level halves the resolution;
  // pixel centres move as (c + 0.5) / 2 - 0.5).
  ARSIM_HD Intrinsics level(int lvl) const {
    Intrinsics k = *this;
    for (int i = 0; i < lvl; ++i) {
      k.fx *= 0.5f;
      k.fy *= 0.5f;
      k.cx = (k.cx + 0.5f) * 0.5f - 0.5f;
      k.cy = (k.cy + 0.5f) * 0.5f - 0.5f;
      k.width /= 2;
      k.height /= 2;
    }
    return k;
  }
};

// Invalid vertices and normals carry NaN in x; depth uses 0 for "no measurement".
ARSIM_HD inline Vec3 invalid_vec3() { return Vec3{NAN, 0.0f, 0.0f}; }
ARSIM_HD inline bool is_valid(Vec3 v) { return v.x == v.x; }

}  // namespace arsim
