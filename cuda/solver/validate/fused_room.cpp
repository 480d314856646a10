#include "solver/validate/fused_room.h"

#include <chrono>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/image.h"
#include "fusion/kinfu.h"
#include "synthetic/render.h"
#include "synthetic/room.h"

namespace arsim::validate {

struct FusedRoom::Impl {
  std::unique_ptr<fusion::KinectFusion> fusion;
};

FusedRoom::FusedRoom(const FusedRoomSettings& s) : impl_(std::make_unique<Impl>()), settings_(s) {
  const auto t0 = std::chrono::steady_clock::now();
  const synthetic::BuiltinScene& room = synthetic::room_scene();
  const Intrinsics k{525.0f, 525.0f, 319.5f, 239.5f, 640, 480};
  fusion::KinfuConfig config;
  config.volume.dims = s.dims;
  config.volume.voxel_size_m = s.voxel_m;
  config.volume.integration = s.integration;
  config.volume_center_in_first_camera = s.center_in_first_camera;
  impl_->fusion = std::make_unique<fusion::KinectFusion>(config, k, room.camera_pose(0.0));
  synthetic::KinectNoise noise;
  DeviceImage<float> clean(k.width, k.height), depth(k.width, k.height);
  DeviceImage<Vec3> normals(k.width, k.height);
  DeviceImage<Rgb8> color(k.width, k.height);
  int lost = 0;
  for (int i = 0; i < s.frames; ++i) {
    synthetic::render_kinect_frame(room.scene, k, room.camera_pose(i / room.fps), noise, 1, uint32_t(i),
                                   {clean.view(), normals.view(), depth.view(), color.view()});
    const std::vector<float> d = depth.buffer().download();
    const std::vector<Rgb8> c = color.buffer().download();
    const fusion::FrameReport r = impl_->fusion->process(d.data(), c.data());
    if (r.state == fusion::TrackState::Lost || r.state == fusion::TrackState::Reset) ++lost;
  }
  if (lost > 0) throw std::runtime_error("fused room: tracking lost " + std::to_string(lost) + " frames");
  fuse_seconds_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

FusedRoom::~FusedRoom() = default;

scene::SceneSdf FusedRoom::sdf() const { return impl_->fusion->volume().scene_sdf(); }

const fusion::TsdfVolume& FusedRoom::volume() const { return impl_->fusion->volume(); }

const FusedRoom& fused_room() {
  static const FusedRoom room;
  return room;
}

}  // namespace arsim::validate
