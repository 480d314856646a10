#pragma once
// What a viewer knows of the server's scene: the header, the fused mesh as
// the sum of its chunk updates, the latest frame's particles (with a colour
// for each object's kind) and camera pose. Pure data, no OpenGL.
#include <array>
#include <cstdint>
#include <map>
#include <string>
#include <tuple>
#include <vector>

#include "arsim.pb.h"
#include "render/compositor.h"

namespace arsim::view {

using MeshChunkData = render::MeshChunk;

// A rigid body's surface from the registry (body frame).
struct ObjectSurface {
  std::vector<float> vertices;     // x y z
  std::vector<uint32_t> triangles;  // index triples
  bool smooth = false;
  uint64_t version = 0;  // changes whenever the registry gives it anew
};

// Where the latest frame puts a rigid body with a surface, and the grid of a cloth sheet.
struct RigidPlacement {
  uint32_t object = 0;
  render::Mat4 model{};
};
struct ClothPlacement {
  uint32_t object = 0;
  uint32_t first = 0;  // into frame_positions()
  int nu = 0, nv = 0;
};

class SceneState {
 public:
  void apply(const v1::Snapshot& s);
  void apply(const v1::MeshUpdate& u);
  // Throws std::invalid_argument (naming the field) for a frame whose particle arrays do not agree.
  void apply(const v1::Frame& f);
  void apply(const v1::StreamHeader& h) { header_ = h; }
  // Throws std::invalid_argument for a surface that is not whole triples.
  void apply(const v1::ObjectRegistry& r);

  const v1::StreamHeader& header() const { return header_; }
  const render::ChunkMap& mesh() const { return mesh_; }
  std::size_t mesh_triangles() const;
  // Live particles (retired ones left out): positions and colours.
  const std::vector<float>& particle_positions() const { return positions_; }
  const std::vector<uint8_t>& particle_colors() const { return colors_; }
  // The objects as objects: every particle of the frame by index (retired
  // ones too), the fluid's live particles, the rigid bodies that have a
  // surface placed by their transforms, the cloth sheets, and the live
  // particles of everything else (drawn as spheres).
  const std::vector<float>& frame_positions() const { return frame_xyz_; }
  const std::vector<float>& fluid_positions() const { return fluid_; }
  const std::vector<RigidPlacement>& rigids() const { return rigids_; }
  const std::vector<ClothPlacement>& cloths() const { return cloths_; }
  const std::vector<float>& loose_positions() const { return loose_; }
  const std::vector<uint8_t>& loose_colors() const { return loose_colors_; }
  const std::map<uint32_t, ObjectSurface>& surfaces() const { return surfaces_; }
  const v1::Pose& camera() const { return camera_; }
  uint64_t frame_sequence() const { return frame_seq_; }

  // The colour particles of a kind are drawn in.
  static std::array<uint8_t, 3> kind_color(v1::ObjectKind k);

 private:
  v1::StreamHeader header_;
  render::ChunkMap mesh_;
  std::vector<float> positions_;
  std::vector<uint8_t> colors_;
  std::vector<float> frame_xyz_, fluid_, loose_;
  std::vector<uint8_t> loose_colors_;
  std::vector<RigidPlacement> rigids_;
  std::vector<ClothPlacement> cloths_;
  std::map<uint32_t, ObjectSurface> surfaces_;
  uint64_t surface_version_ = 0;
  v1::Pose camera_;
  uint64_t frame_seq_ = 0, mesh_version_ = 0;
};

}  // namespace arsim::view
