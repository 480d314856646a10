#include "scene/sdf_grid.h"

#include <stdexcept>

#include "core/parallel.h"

namespace arsim::scene {

// Writes the clamped, scaled distance of every voxel centre (a free function:
// nvcc does not allow a device lambda inside a constructor).
void bake_scene_sdf(const synthetic::SceneDesc& scene, VoxelGridView g, float mu, int count) {
  const synthetic::SceneDesc s = scene;
  parallel_for("sdf_grid_bake", count, [=] ARSIM_DEVICE_LAMBDA(int i) {
    const int x = i % g.dims.x, y = (i / g.dims.x) % g.dims.y, z = i / (g.dims.x * g.dims.y);
    const float d = synthetic::scene_sdf(s, g.center(x, y, z));
    Voxel v;
    v.tsdf = int16_t(lrintf(clampf(d / mu, -1.0f, 1.0f) * kTsdfScale));
    v.weight = 1;
    g.voxels[i] = v;
  });
}

SdfGrid::SdfGrid(const synthetic::SceneDesc& scene, Int3 dims, float voxel_m, Vec3 origin, float truncation_m)
    : dims_(dims), voxel_m_(voxel_m), truncation_m_(truncation_m), origin_(origin) {
  if (dims.x < 2 || dims.y < 2 || dims.z < 2) throw std::invalid_argument("SdfGrid: dims must be at least 2");
  if (!(voxel_m > 0.0f)) throw std::invalid_argument("SdfGrid: voxel size must be > 0");
  if (!(truncation_m >= voxel_m)) throw std::invalid_argument("SdfGrid: truncation must be at least one voxel");
  voxels_.resize(std::size_t(dims.x) * dims.y * dims.z);
  bake_scene_sdf(scene, VoxelGridView{voxels_.data(), nullptr, dims, voxel_m, origin}, truncation_m,
                 int(voxels_.size()));
}

SceneSdf SdfGrid::view() const {
  SceneSdf s;
  s.grid = VoxelGridView{const_cast<Voxel*>(voxels_.data()), nullptr, dims_, voxel_m_, origin_};
  s.truncation_m = truncation_m_;
  s.present = true;
  return s;
}

}  // namespace arsim::scene
