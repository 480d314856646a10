#pragma once
// The built-in synthetic room as fusion makes it: its noisy depth (the Kinect
// noise model) along its camera path, tracked by ICP from the true first pose
// and fused into a dense TSDF with the defaults of
// deploy/configs/synthetic_room.json (1 cm voxels, 3 cm truncation), as
// `arsim-server --source synthetic:room --initial-pose groundtruth` makes it.
// The world frame is the room's: metres, y up, the floor at y = 0. The
// solver's cases against it test physics where users meet it; the analytic
// scenes of the other cases stay the exact reference.
#include <memory>

#include "core/math.h"
#include "fusion/volume.h"
#include "scene/scene_sdf.h"

namespace arsim::validate {

struct FusedRoomSettings {
  int frames = 150;                 // of the room's camera path, at 30 Hz: 5 s, floor seen on both sides of the desk
  float voxel_m = 0.01f;
  Int3 dims{320, 320, 320};
  Vec3 center_in_first_camera{0.0f, 0.0f, 1.6f};
  fusion::IntegrationParams integration;  // the volume's defaults unless a case asks otherwise
};

class FusedRoom {
 public:
  explicit FusedRoom(const FusedRoomSettings& settings = {});
  ~FusedRoom();
  FusedRoom(const FusedRoom&) = delete;
  FusedRoom& operator=(const FusedRoom&) = delete;

  scene::SceneSdf sdf() const;
  const fusion::TsdfVolume& volume() const;
  const FusedRoomSettings& settings() const { return settings_; }
  double fuse_seconds() const { return fuse_seconds_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  FusedRoomSettings settings_;
  double fuse_seconds_ = 0;
};

// The room fused once per process with the default settings (fusing takes
// tens of seconds on a CPU; every case reads the same TSDF).
const FusedRoom& fused_room();

}  // namespace arsim::validate
