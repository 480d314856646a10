#include "view/scene_state.h"

#include <cstring>
#include <stdexcept>

#include "wire/particle_codec.h"

namespace arsim::view {
namespace {

template <class T>
std::vector<T> unpack(const std::string& bytes, const char* field) {
  if (bytes.size() % (3 * sizeof(T)))
    throw std::invalid_argument(std::string("mesh chunk ") + field + ": " + std::to_string(bytes.size()) +
                                " bytes is not a whole number of triples");
  std::vector<T> out(bytes.size() / sizeof(T));
  std::memcpy(out.data(), bytes.data(), bytes.size());
  return out;
}

}  // namespace

std::array<uint8_t, 3> SceneState::kind_color(v1::ObjectKind k) {
  switch (k) {
    case v1::OBJECT_KIND_RIGID: return {235, 140, 40};
    case v1::OBJECT_KIND_CLOTH: return {200, 60, 90};
    case v1::OBJECT_KIND_FLUID: return {40, 120, 230};
    default: return {180, 180, 180};
  }
}

void SceneState::apply(const v1::Snapshot& s) {
  header_ = s.header();
  mesh_.clear();
  v1::MeshUpdate all;
  *all.mutable_chunks() = s.mesh();
  apply(all);
  if (s.has_last_frame()) apply(s.last_frame());
}

void SceneState::apply(const v1::MeshUpdate& u) {
  for (const auto& c : u.chunks()) {
    const auto key = std::make_tuple(c.x(), c.y(), c.z());
    if (c.indices().empty()) {
      mesh_.erase(key);
      continue;
    }
    MeshChunkData d;
    d.vertices = unpack<float>(c.vertices(), "vertices");
    d.colors.assign(c.colors().begin(), c.colors().end());
    d.indices = unpack<uint32_t>(c.indices(), "indices");
    const std::size_t nv = d.vertices.size() / 3;
    if (d.colors.size() != 3 * nv) d.colors.assign(3 * nv, 200);  // a chunk without colours is drawn grey
    for (uint32_t i : d.indices)
      if (i >= nv) throw std::invalid_argument("mesh chunk indices: " + std::to_string(i) + " is not one of its vertices");
    d.version = ++mesh_version_;
    mesh_[key] = std::move(d);
  }
}

void SceneState::apply(const v1::Frame& f) {
  const std::vector<float> xyz = wire::decode_positions(f.particles());
  positions_.clear();
  colors_.clear();
  positions_.reserve(xyz.size());
  colors_.reserve(xyz.size());
  std::size_t i = 0;
  for (const auto& run : f.particles().runs()) {
    const auto rgb = kind_color(run.kind());
    for (uint32_t k = 0; k < run.count(); ++k, ++i) {
      if (run.retired()) continue;
      positions_.insert(positions_.end(), &xyz[3 * i], &xyz[3 * i] + 3);
      colors_.insert(colors_.end(), rgb.begin(), rgb.end());
    }
  }
  if (f.particles().runs().empty() && !xyz.empty()) {  // no labels: every particle in one colour
    positions_ = xyz;
    colors_.assign(xyz.size(), 180);
  }
  camera_ = f.camera();
  frame_seq_ = f.sequence();
}

std::size_t SceneState::mesh_triangles() const {
  std::size_t n = 0;
  for (const auto& [k, c] : mesh_) n += c.indices.size() / 3;
  return n;
}

}  // namespace arsim::view
