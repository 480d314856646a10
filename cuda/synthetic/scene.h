#pragma once
// Built-in synthetic scenes: a room described by exact signed distance
// functions, so depth can be rendered by sphere tracing and any reconstructed
// point can be checked against the true surface.
#include <cstdint>

#include "core/hd.h"
#include "core/math.h"

namespace arsim::synthetic {

enum class Shape : int { Box, RoomInterior, CylinderY, Sphere };

// One primitive: a box (half extents), the inside of a room (the walls, floor
// and ceiling seen from within), a vertical cylinder (radius, half height) or
// a sphere (radius).
struct Primitive {
  Shape shape;
  Vec3 center;
  Vec3 size;  // box/room: half extents; cylinder: (radius, half height, -); sphere: (radius, -, -)
  int material;
};

struct Material {
  Vec3 albedo;    // linear RGB in [0, 1]
  float pattern;  // 0 plain, 1 checker, 2 stripes, 3 grain
  float pattern_scale_m;
};

// A group of primitives with a bounding box, so the SDF skips far groups.
struct Group {
  int first, count;
  Vec3 bbox_center, bbox_half;
};

constexpr int kMaxPrimitives = 32;
constexpr int kMaxGroups = 8;
constexpr int kMaxMaterials = 12;

struct SceneDesc {
  Primitive primitives[kMaxPrimitives];
  Group groups[kMaxGroups];
  Material materials[kMaxMaterials];
  int primitive_count = 0, group_count = 0, material_count = 0;
};

ARSIM_HD inline float sd_box(Vec3 p, Vec3 half) {
  const Vec3 q = vabs(p) - half;
  const Vec3 outside = vmax(q, Vec3{0, 0, 0});
  return norm(outside) + fminf(max_component(q), 0.0f);
}

ARSIM_HD inline float sd_cylinder_y(Vec3 p, float radius, float half_height) {
  const float dr = sqrtf(p.x * p.x + p.z * p.z) - radius;
  const float dy = fabsf(p.y) - half_height;
  const float ox = fmaxf(dr, 0.0f), oy = fmaxf(dy, 0.0f);
  return sqrtf(ox * ox + oy * oy) + fminf(fmaxf(dr, dy), 0.0f);
}

ARSIM_HD inline float sd_primitive(const Primitive& s, Vec3 p) {
  const Vec3 q = p - s.center;
  switch (s.shape) {
    case Shape::Box: return sd_box(q, s.size);
    case Shape::RoomInterior: return -sd_box(q, s.size);
    case Shape::CylinderY: return sd_cylinder_y(q, s.size.x, s.size.y);
    case Shape::Sphere: return norm(q) - s.size.x;
  }
  return 1e30f;
}

// Signed distance to the scene (positive in free space) and the material hit.
ARSIM_HD inline float scene_sdf(const SceneDesc& scene, Vec3 p, int* material = nullptr) {
  float best = 1e30f;
  int mat = -1;
  for (int gi = 0; gi < scene.group_count; ++gi) {
    const Group& g = scene.groups[gi];
    // The bounding box's distance bounds every member's from below.
    if (g.bbox_half.x > 0.0f && sd_box(p - g.bbox_center, g.bbox_half) > best) continue;
    for (int i = g.first; i < g.first + g.count; ++i) {
      const float d = sd_primitive(scene.primitives[i], p);
      if (d < best) {
        best = d;
        mat = scene.primitives[i].material;
      }
    }
  }
  if (material) *material = mat;
  return best;
}

// Ray-box slab test: entry and exit distances along o + t d.
ARSIM_HD inline bool ray_box(Vec3 o, Vec3 d, Vec3 center, Vec3 half, float& t_in, float& t_out, int& axis_in,
                             int& axis_out) {
  const float ov[3] = {o.x - center.x, o.y - center.y, o.z - center.z};
  const float dv[3] = {d.x, d.y, d.z}, hv[3] = {half.x, half.y, half.z};
  t_in = -1e30f;
  t_out = 1e30f;
  axis_in = axis_out = 0;
  for (int a = 0; a < 3; ++a) {
    if (fabsf(dv[a]) < 1e-12f) {
      if (fabsf(ov[a]) > hv[a]) return false;
      continue;
    }
    float t0 = (-hv[a] - ov[a]) / dv[a], t1 = (hv[a] - ov[a]) / dv[a];
    if (t0 > t1) {
      const float s = t0;
      t0 = t1;
      t1 = s;
    }
    if (t0 > t_in) t_in = t0, axis_in = a;
    if (t1 < t_out) t_out = t1, axis_out = a;
  }
  return t_in <= t_out && t_out > 0.0f;
}

ARSIM_HD inline Vec3 axis_vector(int a, float sign) {
  return Vec3{a == 0 ? sign : 0.0f, a == 1 ? sign : 0.0f, a == 2 ? sign : 0.0f};
}
ARSIM_HD inline float component(Vec3 v, int a) { return a == 0 ? v.x : (a == 1 ? v.y : v.z); }

// Nearest intersection beyond t_min of a ray with one primitive: distance and
// outward normal (into free space).
ARSIM_HD inline bool ray_primitive(const Primitive& s, Vec3 o, Vec3 d, float t_min, float& t, Vec3& n) {
  if (s.shape == Shape::Box || s.shape == Shape::RoomInterior) {
    float t_in, t_out;
    int a_in, a_out;
    if (!ray_box(o, d, s.center, s.size, t_in, t_out, a_in, a_out)) return false;
    if (s.shape == Shape::Box) {
      if (t_in < t_min) return false;
      t = t_in;
      n = axis_vector(a_in, component(d, a_in) > 0.0f ? -1.0f : 1.0f);
    } else {
      if (t_out < t_min) return false;
      t = t_out;
      n = axis_vector(a_out, component(d, a_out) > 0.0f ? -1.0f : 1.0f);
    }
    return true;
  }
  const Vec3 q = o - s.center;
  if (s.shape == Shape::Sphere) {
    const float b = dot(q, d), c = dot(q, q) - s.size.x * s.size.x, a = dot(d, d);
    const float disc = b * b - a * c;
    if (disc < 0.0f) return false;
    const float ts = (-b - sqrtf(disc)) / a;
    if (ts < t_min) return false;
    t = ts;
    n = normalized(q + d * ts);
    return true;
  }
  // Vertical cylinder: the side from a quadratic in x-z, the caps as planes.
  const float r = s.size.x, h = s.size.y;
  float best = 1e30f;
  bool hit = false;
  const float A = d.x * d.x + d.z * d.z, B = 2.0f * (q.x * d.x + q.z * d.z), C = q.x * q.x + q.z * q.z - r * r;
  if (A > 1e-12f) {
    const float disc = B * B - 4.0f * A * C;
    if (disc >= 0.0f) {
      const float ts = (-B - sqrtf(disc)) / (2.0f * A);
      const float y = q.y + ts * d.y;
      if (ts >= t_min && fabsf(y) <= h) {
        best = ts;
        hit = true;
        n = normalized(Vec3{q.x + ts * d.x, 0.0f, q.z + ts * d.z});
      }
    }
  }
  if (fabsf(d.y) > 1e-12f) {
    for (int si = 0; si < 2; ++si) {
      const float side = si ? 1.0f : -1.0f;
      const float tc = (side * h - q.y) / d.y;
      const float x = q.x + tc * d.x, z = q.z + tc * d.z;
      if (tc >= t_min && tc < best && x * x + z * z <= r * r && side * d.y < 0.0f) {
        best = tc;
        hit = true;
        n = Vec3{0.0f, side, 0.0f};
      }
    }
  }
  if (hit) t = best;
  return hit;
}

// Nearest surface along a ray: distance, outward normal and material.
ARSIM_HD inline bool scene_raycast(const SceneDesc& scene, Vec3 o, Vec3 d, float t_min, float& t, Vec3& n, int& material) {
  t = 1e30f;
  bool hit = false;
  for (int gi = 0; gi < scene.group_count; ++gi) {
    const Group& g = scene.groups[gi];
    if (g.bbox_half.x > 0.0f) {
      float t_in, t_out;
      int a, b;
      if (!ray_box(o, d, g.bbox_center, g.bbox_half, t_in, t_out, a, b) || t_in > t) continue;
    }
    for (int i = g.first; i < g.first + g.count; ++i) {
      float ti;
      Vec3 ni;
      if (ray_primitive(scene.primitives[i], o, d, t_min, ti, ni) && ti < t) {
        t = ti;
        n = ni;
        material = scene.primitives[i].material;
        hit = true;
      }
    }
  }
  return hit;
}

ARSIM_HD inline Vec3 scene_normal(const SceneDesc& scene, Vec3 p) {
  const float h = 1e-4f;
  return normalized(Vec3{scene_sdf(scene, p + Vec3{h, 0, 0}) - scene_sdf(scene, p - Vec3{h, 0, 0}),
                         scene_sdf(scene, p + Vec3{0, h, 0}) - scene_sdf(scene, p - Vec3{0, h, 0}),
                         scene_sdf(scene, p + Vec3{0, 0, h}) - scene_sdf(scene, p - Vec3{0, 0, h})});
}

}  // namespace arsim::synthetic
