#include "synthetic/room.h"

#include <cmath>
#include <stdexcept>

namespace arsim::synthetic {

namespace {

SceneDesc build_room() {
  SceneBuilder b;
  const int wall = b.material({0.80f, 0.78f, 0.72f}, 2, 0.9f);
  const int floor = b.material({0.55f, 0.40f, 0.26f}, 1, 0.5f);
  const int desk = b.material({0.45f, 0.30f, 0.18f}, 3, 0.08f);
  const int metal = b.material({0.30f, 0.30f, 0.32f});
  const int chair = b.material({0.15f, 0.25f, 0.55f});
  const int red = b.material({0.75f, 0.10f, 0.08f});
  const int green = b.material({0.10f, 0.55f, 0.20f});
  const int white = b.material({0.85f, 0.85f, 0.80f});
  const int book = b.material({0.60f, 0.55f, 0.15f}, 2, 0.03f);
  const int shelf = b.material({0.35f, 0.22f, 0.12f}, 3, 0.1f);

  // Room interior 4 x 2.6 x 4 m; the floor gets its own material by a thin slab.
  b.begin_group();
  b.add(Shape::RoomInterior, {0.0f, 1.29f, 0.0f}, {2.0f, 1.31f, 2.0f}, wall);
  b.add(Shape::Box, {0.0f, -0.05f, 0.0f}, {2.0f, 0.05f, 2.0f}, floor);
  b.end_group(false);

  // Desk: top and four legs.
  b.begin_group();
  b.add(Shape::Box, {0.0f, 0.74f, 0.0f}, {0.70f, 0.02f, 0.40f}, desk);
  for (float sx : {-1.0f, 1.0f})
    for (float sz : {-1.0f, 1.0f}) b.add(Shape::Box, {sx * 0.65f, 0.36f, sz * 0.35f}, {0.025f, 0.36f, 0.025f}, metal);
  b.end_group(true);

  // Objects on the desk: three cups and a book.
  b.begin_group();
  b.add(Shape::CylinderY, {-0.30f, 0.81f, 0.10f}, {0.040f, 0.050f, 0.0f}, red);
  b.add(Shape::CylinderY, {0.20f, 0.815f, -0.15f}, {0.035f, 0.055f, 0.0f}, white);
  b.add(Shape::CylinderY, {0.42f, 0.80f, 0.18f}, {0.045f, 0.040f, 0.0f}, green);
  b.add(Shape::Box, {-0.05f, 0.775f, -0.20f}, {0.12f, 0.015f, 0.09f}, book);
  b.end_group(true);

  // Chair in front of the desk: seat, legs, backrest.
  b.begin_group();
  b.add(Shape::Box, {0.0f, 0.45f, 0.75f}, {0.22f, 0.02f, 0.22f}, chair);
  for (float sx : {-1.0f, 1.0f})
    for (float sz : {-1.0f, 1.0f})
      b.add(Shape::Box, {sx * 0.19f, 0.215f, 0.75f + sz * 0.19f}, {0.02f, 0.215f, 0.02f}, metal);
  b.add(Shape::Box, {0.0f, 0.74f, 0.96f}, {0.22f, 0.27f, 0.02f}, chair);
  b.end_group(true);

  // A shelf against the back wall gives the far view some structure.
  b.begin_group();
  b.add(Shape::Box, {-1.2f, 0.9f, -1.82f}, {0.5f, 0.9f, 0.18f}, shelf);
  b.add(Shape::Box, {1.3f, 0.35f, -1.75f}, {0.35f, 0.35f, 0.25f}, white);
  b.end_group(true);
  return b.scene();
}

// A slow orbit around the desk at standing height with hand-held wobble: it
// sees the desk, the chair, the floor and two walls from changing angles.
Rigid3 room_camera(double t) {
  const double a0 = 0.35, speed = 0.11;  // rad, rad/s
  const double a = a0 + speed * t;
  const double radius = 1.55 + 0.08 * std::sin(0.7 * t);
  const double height = 1.45 + 0.06 * std::sin(1.3 * t + 0.4);
  const Vec3 eye{float(radius * std::sin(a)), float(height), float(radius * std::cos(a))};
  const Vec3 target{float(0.05 * std::sin(0.9 * t)), float(0.60 + 0.05 * std::sin(1.1 * t)), float(-0.25)};
  Rigid3 T = look_at(eye, target);
  // Small roll, as a hand holds a camera.
  const float roll = float(0.03 * std::sin(1.7 * t));
  const float c = std::cos(roll), s = std::sin(roll);
  const Mat3 Rz{{c, -s, 0, s, c, 0, 0, 0, 1}};
  T.R = T.R * Rz;
  return T;
}

}  // namespace

int SceneBuilder::material(Vec3 albedo, float pattern, float scale) {
  if (s_.material_count == kMaxMaterials) throw std::logic_error("too many materials");
  s_.materials[s_.material_count] = Material{albedo, pattern, scale};
  return s_.material_count++;
}

void SceneBuilder::begin_group() {
  if (s_.group_count == kMaxGroups) throw std::logic_error("too many groups");
  s_.groups[s_.group_count] = Group{s_.primitive_count, 0, Vec3{0, 0, 0}, Vec3{0, 0, 0}};
  ++s_.group_count;
}

void SceneBuilder::add(Shape shape, Vec3 center, Vec3 size, int material) {
  if (s_.group_count == 0) throw std::logic_error("add() before begin_group()");
  if (s_.primitive_count == kMaxPrimitives) throw std::logic_error("too many primitives");
  s_.primitives[s_.primitive_count++] = Primitive{shape, center, size, material};
  ++s_.groups[s_.group_count - 1].count;
}

void SceneBuilder::end_group(bool bounded) {
  Group& g = s_.groups[s_.group_count - 1];
  if (!bounded) return;
  Vec3 lo{1e30f, 1e30f, 1e30f}, hi{-1e30f, -1e30f, -1e30f};
  for (int i = g.first; i < g.first + g.count; ++i) {
    const Primitive& p = s_.primitives[i];
    Vec3 half = p.size;
    if (p.shape == Shape::CylinderY) half = Vec3{p.size.x, p.size.y, p.size.x};
    if (p.shape == Shape::Sphere) half = Vec3{p.size.x, p.size.x, p.size.x};
    lo = vmin(lo, p.center - half);
    hi = vmax(hi, p.center + half);
  }
  g.bbox_center = (lo + hi) * 0.5f;
  g.bbox_half = (hi - lo) * 0.5f;
}

Rigid3 look_at(Vec3 eye, Vec3 target) {
  const Vec3 z = normalized(target - eye);
  const Vec3 x = normalized(cross(z, Vec3{0, 1, 0}));
  const Vec3 y = cross(z, x);
  Rigid3 T;
  T.R = Mat3{{x.x, y.x, z.x, x.y, y.y, z.y, x.z, y.z, z.z}};
  T.t = eye;
  return T;
}

const BuiltinScene& room_scene() {
  static const BuiltinScene scene{"room", build_room(), 300, 30.0, &room_camera};
  return scene;
}

std::vector<std::string> builtin_scene_names() { return {room_scene().name}; }

const BuiltinScene* find_builtin_scene(const std::string& name) {
  if (name == room_scene().name) return &room_scene();
  return nullptr;
}

}  // namespace arsim::synthetic
