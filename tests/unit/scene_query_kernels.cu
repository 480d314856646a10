#include "core/parallel.h"
#include "scene_query_kernels.h"

namespace arsim::test {

std::vector<SceneAnswer> query_scene(const scene::SceneSdf& sdf, const std::vector<Vec3>& points, float reach) {
  DeviceBuffer<Vec3> at;
  at.upload(points);
  DeviceBuffer<SceneAnswer> out(points.size());
  const Vec3* p = at.data();
  SceneAnswer* o = out.data();
  parallel_for("test_scene_query", int(points.size()), [=] ARSIM_DEVICE_LAMBDA(int i) {
    SceneAnswer a{0, 0.0f, Vec3{0, 0, 0}};
    a.found = sdf.query_within(p[i], reach, a.distance, a.normal) ? 1 : 0;
    o[i] = a;
  });
  return out.download();
}

DenseGridCopy::DenseGridCopy(const std::vector<Voxel>& voxels, Int3 dims, float voxel_size, Vec3 origin)
    : dims_(dims), voxel_size_(voxel_size), origin_(origin) {
  voxels_.upload(voxels);
}

scene::SceneSdf DenseGridCopy::sdf(float truncation_m) const {
  scene::SceneSdf s;
  s.grid = VoxelGridView{const_cast<Voxel*>(voxels_.data()), nullptr, dims_, voxel_size_, origin_};
  s.truncation_m = truncation_m;
  s.present = true;
  return s;
}

}  // namespace arsim::test
