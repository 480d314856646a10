#include "solver/validate/fused_scenes.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/image.h"
#include "fusion/kinfu.h"
#include "synthetic/render.h"
#include "synthetic/room.h"

namespace arsim::validate {

struct FusedScene::Impl {
  std::unique_ptr<fusion::KinectFusion> fusion;
};

FusedScene::FusedScene(const synthetic::SceneDesc& scene, std::function<Rigid3(double)> camera,
                       const FusedSceneSettings& s)
    : impl_(std::make_unique<Impl>()), settings_(s) {
  const auto t0 = std::chrono::steady_clock::now();
  const Intrinsics k{525.0f, 525.0f, 319.5f, 239.5f, 640, 480};
  fusion::KinfuConfig config;
  config.volume.dims = s.dims;
  config.volume.voxel_size_m = s.voxel_m;
  config.volume.integration = s.integration;
  config.place_volume_from_first_camera = s.place_from_first_camera;
  config.volume_center_in_first_camera = s.center_in_first_camera;
  config.volume.origin = s.world_origin;
  impl_->fusion = std::make_unique<fusion::KinectFusion>(config, k, camera(0.0));
  synthetic::KinectNoise noise;
  DeviceImage<float> clean(k.width, k.height), depth(k.width, k.height);
  DeviceImage<Vec3> normals(k.width, k.height);
  DeviceImage<Rgb8> color(k.width, k.height);
  int lost = 0;
  double squared_error = 0;
  for (int i = 0; i < s.frames; ++i) {
    synthetic::render_kinect_frame(scene, k, camera(i / s.fps), noise, 1, uint32_t(i),
                                   {clean.view(), normals.view(), depth.view(), color.view()});
    const std::vector<float> d = depth.buffer().download();
    const std::vector<Rgb8> c = color.buffer().download();
    const fusion::FrameReport r = impl_->fusion->process(d.data(), c.data());
    if (r.state == fusion::TrackState::Lost || r.state == fusion::TrackState::Reset) ++lost;
    const double error = norm(r.pose.t - camera(i / s.fps).t);
    max_pose_error_m_ = std::max(max_pose_error_m_, error);
    squared_error += error * error;
  }
  if (lost > 0) throw std::runtime_error("fused scene: tracking lost " + std::to_string(lost) + " frames");
  rms_pose_error_m_ = s.frames > 0 ? std::sqrt(squared_error / s.frames) : 0.0;
  fuse_seconds_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::fprintf(stderr, "fused scene: %d frames in %.1f s, camera position error %.2f mm rms, %.2f mm at most\n",
               s.frames, fuse_seconds_, 1e3 * rms_pose_error_m_, 1e3 * max_pose_error_m_);
}

FusedScene::~FusedScene() = default;

scene::SceneSdf FusedScene::sdf() const { return impl_->fusion->volume().scene_sdf(); }

const fusion::TsdfVolume& FusedScene::volume() const { return impl_->fusion->volume(); }

const FusedScene& fused_room() {
  static const FusedScene room(synthetic::room_scene().scene, synthetic::room_scene().camera_pose, FusedSceneSettings{});
  return room;
}

namespace {

// The vessels' wall thickness: more than the TSDF's truncation (3 cm), so a
// wall seen from outside does not move its inner face in (a thinner one is
// fused as thinner still).
constexpr float kWall = 0.04f;

void add_vessel(synthetic::SceneBuilder& b, const Vessel& v, int material) {
  const Vec3 c = v.floor_center, h = v.inner_half;
  const float y = h.y, cy = c.y + h.y;
  for (float side : {-1.0f, 1.0f}) {
    b.add(synthetic::Shape::Box, Vec3{c.x + side * (h.x + 0.5f * kWall), cy, c.z}, Vec3{0.5f * kWall, y, h.z + kWall},
          material);
    b.add(synthetic::Shape::Box, Vec3{c.x, cy, c.z + side * (h.z + 0.5f * kWall)}, Vec3{h.x, y, 0.5f * kWall}, material);
  }
}

// A circle above the bench, the camera 0.95 m up and 0.55 m out, looking down
// at its middle (30 degrees off the vertical, so the vessels' floors are seen
// past their walls and no inner wall only at a grazing angle): one turn in
// the fused frames, so every inner wall is seen from across its vessel.
constexpr Vec3 kBenchMiddle{0.0f, 0.0f, 0.0f};
constexpr int kBenchFrames = 160;
Rigid3 bench_camera(double t) {
  const double turn = 2.0 * 3.14159265358979 / (kBenchFrames / 30.0);
  const double a = 0.3 + turn * t;
  const double height = 0.95 + 0.03 * std::sin(1.9 * t);
  const Vec3 eye = kBenchMiddle + Vec3{float(0.55 * std::sin(a)), float(height), float(0.55 * std::cos(a))};
  return synthetic::look_at(eye, kBenchMiddle + Vec3{0.0f, 0.05f, 0.0f});
}

}  // namespace

Vessel bench_tank() { return Vessel{Vec3{-0.2f, 0.0f, 0.17f}, Vec3{0.1f, 0.11f, 0.1f}}; }
Vessel bench_buoyancy_tank() { return Vessel{Vec3{0.2f, 0.0f, 0.17f}, Vec3{0.08f, 0.09f, 0.08f}}; }
Vessel bench_channel() { return Vessel{Vec3{0.0f, 0.0f, -0.17f}, Vec3{0.4f, 0.11f, 0.1f}}; }

synthetic::SceneDesc bench_scene() {
  synthetic::SceneBuilder b;
  const int floor = b.material({0.55f, 0.40f, 0.26f}, 1, 0.5f);
  const int glass = b.material({0.75f, 0.78f, 0.80f});
  b.begin_group();
  b.add(synthetic::Shape::Box, Vec3{0.0f, -0.05f, 0.0f}, Vec3{2.0f, 0.05f, 2.0f}, floor);
  b.end_group(false);
  b.begin_group();
  for (const Vessel& v : {bench_tank(), bench_buoyancy_tank(), bench_channel()}) add_vessel(b, v, glass);
  b.end_group(true);
  return b.scene();
}

// 5 mm voxels over 1.2 x 0.4 x 1.0 m around the bench (its floor 10 cm into
// the volume), the truncation at 3 voxels as the synthetic room's.
const FusedScene& fused_bench() {
  static const FusedScene bench(bench_scene(), bench_camera, [] {
    FusedSceneSettings s;
    s.frames = kBenchFrames;
    s.voxel_m = 0.005f;
    s.dims = Int3{240, 80, 200};
    s.place_from_first_camera = false;
    s.world_origin = Vec3{-0.6f, -0.1f, -0.5f};
    return s;
  }());
  return bench;
}

}  // namespace arsim::validate
