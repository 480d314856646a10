#pragma once
// The built-in "room": floor, walls, a desk, a chair and a few cups, seen along
// a known hand-held-like camera path.
#include <string>
#include <vector>

#include "core/math.h"
#include "synthetic/scene.h"

namespace arsim::synthetic {

struct BuiltinScene {
  std::string name;
  SceneDesc scene;
  int default_frames = 300;
  double fps = 30.0;
  // Camera-to-world pose at time t (seconds); exact ground truth.
  Rigid3 (*camera_pose)(double t) = nullptr;
};

// World frame of the scenes: metres, y up, floor at y = 0.
const BuiltinScene& room_scene();

// Every built-in scene's name, for messages and --help.
std::vector<std::string> builtin_scene_names();
// Null if there is no scene of that name.
const BuiltinScene* find_builtin_scene(const std::string& name);

// Builds scenes from primitives, closing each group with its bounding box.
class SceneBuilder {
 public:
  int material(Vec3 albedo, float pattern = 0, float scale = 1);
  void begin_group();
  void add(Shape shape, Vec3 center, Vec3 size, int material);
  // bounded = false for groups that contain the camera (rooms).
  void end_group(bool bounded);
  const SceneDesc& scene() const { return s_; }

 private:
  SceneDesc s_{};
};

// Camera-to-world rotation looking from eye at target with world up +y, in
// the camera convention x right, y down, z forward.
Rigid3 look_at(Vec3 eye, Vec3 target);

}  // namespace arsim::synthetic
