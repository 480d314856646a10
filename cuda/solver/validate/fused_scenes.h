#pragma once
// Synthetic scenes as fusion makes them: their noisy depth (the Kinect noise
// model) along a camera path, tracked by ICP from the true first pose and
// fused into a dense TSDF, as `arsim-server --source synthetic:NAME
// --initial-pose groundtruth` makes it. The solver's cases against them test
// physics where users meet it; the analytic scenes of the other cases stay
// the exact reference. World frame: metres, y up, the floor at y = 0.
//
// - The room (synthetic:room with the defaults of
//   deploy/configs/synthetic_room.json: 1 cm voxels, 3 cm truncation), for
//   resting, sliding, rolling, ramps (its floor under tilted gravity),
//   stacking, draping and a puddle.
// - The bench: two open tanks and a channel on a floor, seen from a camera
//   circling above them and fused at 5 mm (the exact tank cases' voxel), for
//   water at rest, floating and sinking, and the dam break.
#include <functional>
#include <memory>

#include "core/math.h"
#include "fusion/volume.h"
#include "scene/scene_sdf.h"
#include "synthetic/scene.h"

namespace arsim::validate {

struct FusedSceneSettings {
  int frames = 150;  // of the camera path, at 30 Hz
  double fps = 30.0;
  float voxel_m = 0.01f;
  Int3 dims{320, 320, 320};
  // The volume either centred at a point of the first camera's frame (as
  // the server places it) or with its minimum corner at a world point.
  bool place_from_first_camera = true;
  Vec3 center_in_first_camera{0.0f, 0.0f, 1.6f};
  Vec3 world_origin{0.0f, 0.0f, 0.0f};
  fusion::IntegrationParams integration;  // the volume's defaults unless a scene asks otherwise
};

class FusedScene {
 public:
  // camera: camera-to-world pose at time t (seconds), the exact ground truth.
  FusedScene(const synthetic::SceneDesc& scene, std::function<Rigid3(double)> camera,
             const FusedSceneSettings& settings);
  ~FusedScene();
  FusedScene(const FusedScene&) = delete;
  FusedScene& operator=(const FusedScene&) = delete;

  scene::SceneSdf sdf() const;
  const fusion::TsdfVolume& volume() const;
  const FusedSceneSettings& settings() const { return settings_; }
  double fuse_seconds() const { return fuse_seconds_; }
  // The tracked camera's distance from the true one over the path.
  double rms_pose_error_m() const { return rms_pose_error_m_; }
  double max_pose_error_m() const { return max_pose_error_m_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  FusedSceneSettings settings_;
  double fuse_seconds_ = 0;
  double rms_pose_error_m_ = 0, max_pose_error_m_ = 0;
};

// Each fused once per process on first use (fusing takes tens of seconds on
// a CPU; every case against it reads the same TSDF).
const FusedScene& fused_room();
const FusedScene& fused_bench();

// The bench's vessels (inner sizes; walls 4 cm thick, floors at y = 0): the
// tank of the exact fluid_tank case, the tank of the exact buoyancy cases,
// and a channel for the dam break (as long as the exact case's, 20 cm wide
// where that one is 5 cm, so that a camera above can see its floor).
struct Vessel {
  Vec3 floor_center;  // the middle of its inner floor
  Vec3 inner_half;    // half its inner extents: x, the walls' height, z
};
Vessel bench_tank();
Vessel bench_buoyancy_tank();
Vessel bench_channel();
// The bench as exact primitives (a floor and the vessels' walls).
synthetic::SceneDesc bench_scene();

}  // namespace arsim::validate
