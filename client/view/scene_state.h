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

class SceneState {
 public:
  void apply(const v1::Snapshot& s);
  void apply(const v1::MeshUpdate& u);
  // Throws std::invalid_argument (naming the field) for a frame whose particle arrays do not agree.
  void apply(const v1::Frame& f);
  void apply(const v1::StreamHeader& h) { header_ = h; }

  const v1::StreamHeader& header() const { return header_; }
  const render::ChunkMap& mesh() const { return mesh_; }
  std::size_t mesh_triangles() const;
  // Live particles (retired ones left out): positions and colours.
  const std::vector<float>& particle_positions() const { return positions_; }
  const std::vector<uint8_t>& particle_colors() const { return colors_; }
  const v1::Pose& camera() const { return camera_; }
  uint64_t frame_sequence() const { return frame_seq_; }
  bool has_frame() const { return frame_seq_ > 0; }

  // The colour particles of a kind are drawn in.
  static std::array<uint8_t, 3> kind_color(v1::ObjectKind k);

 private:
  v1::StreamHeader header_;
  render::ChunkMap mesh_;
  std::vector<float> positions_;
  std::vector<uint8_t> colors_;
  v1::Pose camera_;
  uint64_t frame_seq_ = 0, mesh_version_ = 0;
};

}  // namespace arsim::view
