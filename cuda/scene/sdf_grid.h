#pragma once
// A scene SDF grid that owns its voxels, filled from an exactly known scene
// (a built-in synthetic scene). Tests and validation cases collide against it
// through the same SceneSdf view, and the same trilinear code, as against a
// fused volume.
#include "core/buffer.h"
#include "core/voxel_grid.h"
#include "scene/scene_sdf.h"
#include "synthetic/scene.h"

namespace arsim::scene {

void bake_scene_sdf(const synthetic::SceneDesc& scene, VoxelGridView grid, float truncation_m, int voxels);

class SdfGrid {
 public:
  // dims voxels of voxel_m from origin (minimum corner); every voxel is
  // marked observed and holds the scene's distance clamped to +-truncation_m.
  SdfGrid(const synthetic::SceneDesc& scene, Int3 dims, float voxel_m, Vec3 origin, float truncation_m);
  SceneSdf view() const;

 private:
  Int3 dims_;
  float voxel_m_, truncation_m_;
  Vec3 origin_;
  DeviceBuffer<Voxel> voxels_;
};

}  // namespace arsim::scene
