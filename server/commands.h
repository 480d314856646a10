#pragma once
// Carries out the commands clients send (spawn, remove, reset, solver
// parameters) on the running simulation. A spawn is described by the same
// keys as a scene file's objects and goes through the same parser, so the
// network and the file refuse the same things with the same field names.
#include <functional>
#include <string>

#include "arsim.pb.h"
#include "core/math.h"
#include "fusion/volume.h"
#include "sim_runner.h"

namespace arsim {

class CommandExecutor {
 public:
  // scene_bounds: where spawned objects must lie (the fused volume's box).
  CommandExecutor(SimRunner& sim, fusion::Box scene_bounds) : sim_(sim), bounds_(scene_bounds) {}

  // camera_to_world places spawns given in camera coordinates. The reply
  // names the offending field when it refuses.
  v1::Reply execute(const v1::Command& command, const Rigid3& camera_to_world);
  // What request_keyframe does; without one (no video on the stream) it is refused.
  void set_keyframe_handler(std::function<void()> handler) { keyframe_ = std::move(handler); }

 private:
  v1::Reply spawn(const google::protobuf::Message& spawn, const std::string& field, const std::string& type,
                  bool camera, const Rigid3& camera_to_world, const v1::Command& command);
  void check_inside(Vec3 p, const std::string& field) const;

  SimRunner& sim_;
  fusion::Box bounds_;
  std::function<void()> keyframe_;
};

// The registry of objects as the stream carries it; with_surfaces adds each
// rigid body's surface (the stream's registry; replies leave them out).
v1::ObjectRegistry object_registry(const SimRunner& sim, uint64_t sequence, bool with_surfaces = false);

}  // namespace arsim
