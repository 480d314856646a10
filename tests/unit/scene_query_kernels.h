#pragma once
// Scene queries run where the scene's voxels live (the GPU's memory under
// CUDA), for tests of the view physics collides with.
#include <cstdint>
#include <vector>

#include "core/buffer.h"
#include "core/math.h"
#include "core/voxel_grid.h"
#include "scene/scene_sdf.h"

namespace arsim::test {

struct SceneAnswer {
  uint8_t found;  // query_within's result
  float distance;
  Vec3 normal;
};

std::vector<SceneAnswer> query_scene(const scene::SceneSdf& sdf, const std::vector<Vec3>& points, float reach);

// A dense grid in the backend's memory holding the given voxels (x fastest).
class DenseGridCopy {
 public:
  DenseGridCopy(const std::vector<Voxel>& voxels, Int3 dims, float voxel_size, Vec3 origin);
  scene::SceneSdf sdf(float truncation_m) const;

 private:
  DeviceBuffer<Voxel> voxels_;
  Int3 dims_;
  float voxel_size_;
  Vec3 origin_;
};

}  // namespace arsim::test
