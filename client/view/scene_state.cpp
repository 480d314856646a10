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
  v1::ObjectRegistry reg;
  *reg.mutable_objects() = s.objects();
  apply(reg);
  if (s.has_last_frame()) apply(s.last_frame());
}

void SceneState::apply(const v1::ObjectRegistry& r) {
  std::map<uint32_t, ObjectSurface> next;
  for (const auto& o : r.objects()) {
    if (o.removed() || !o.has_surface() || o.surface().triangles().empty()) continue;
    ObjectSurface sf;
    sf.vertices = unpack<float>(o.surface().vertices(), "vertices");
    sf.triangles = unpack<uint32_t>(o.surface().triangles(), "triangles");
    sf.smooth = o.surface().smooth();
    for (uint32_t i : sf.triangles)
      if (i >= sf.vertices.size() / 3)
        throw std::invalid_argument("object " + std::to_string(o.id()) + " surface: triangle index " +
                                    std::to_string(i) + " is not one of its vertices");
    // The same surface keeps its version (its GPU copy stays).
    const auto old = surfaces_.find(o.id());
    const bool same = old != surfaces_.end() && old->second.vertices == sf.vertices &&
                      old->second.triangles == sf.triangles && old->second.smooth == sf.smooth;
    sf.version = same ? old->second.version : ++surface_version_;
    next[o.id()] = std::move(sf);
  }
  surfaces_ = std::move(next);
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
  std::vector<float> xyz = wire::decode_positions(f.particles());
  const std::size_t n = xyz.size() / 3;
  for (const auto& c : f.cloths())
    if (c.nu() < 2 || c.nv() < 2 || std::size_t(c.first_particle()) + std::size_t(c.nu()) * c.nv() > n)
      throw std::invalid_argument("frame cloths: object " + std::to_string(c.object_id()) +
                                  "'s grid lies outside the frame's particles");
  positions_.clear();
  colors_.clear();
  fluid_.clear();
  loose_.clear();
  loose_colors_.clear();
  rigids_.clear();
  cloths_.clear();
  positions_.reserve(xyz.size());
  colors_.reserve(xyz.size());
  // Rigid bodies with a surface are drawn as it, cloth sheets as meshes: their particles are not drawn loose.
  std::map<uint32_t, bool> meshed;
  for (const auto& t : f.rigids()) {
    if (!surfaces_.count(t.object_id())) continue;
    const auto& q = t.pose().rotation();
    const auto& p = t.pose().translation();
    rigids_.push_back({t.object_id(), render::model_matrix(render::quaternion_rotation(q.x(), q.y(), q.z(), q.w()),
                                                            {p.x(), p.y(), p.z()})});
    meshed[t.object_id()] = true;
  }
  for (const auto& c : f.cloths()) {
    cloths_.push_back({c.object_id(), c.first_particle(), int(c.nu()), int(c.nv())});
    meshed[c.object_id()] = true;
  }
  std::size_t i = 0;
  for (const auto& run : f.particles().runs()) {
    const auto rgb = kind_color(run.kind());
    const bool is_fluid = run.kind() == v1::OBJECT_KIND_FLUID, in_mesh = meshed.count(run.object_id()) > 0;
    for (uint32_t k = 0; k < run.count(); ++k, ++i) {
      if (run.retired()) continue;
      const float* x = &xyz[3 * i];
      positions_.insert(positions_.end(), x, x + 3);
      colors_.insert(colors_.end(), rgb.begin(), rgb.end());
      if (is_fluid) {
        fluid_.insert(fluid_.end(), x, x + 3);
      } else if (!in_mesh) {
        loose_.insert(loose_.end(), x, x + 3);
        loose_colors_.insert(loose_colors_.end(), rgb.begin(), rgb.end());
      }
    }
  }
  if (f.particles().runs().empty() && !xyz.empty()) {  // no labels: every particle in one colour
    positions_ = xyz;
    colors_.assign(xyz.size(), 180);
    loose_ = xyz;
    loose_colors_ = colors_;
  }
  frame_xyz_ = std::move(xyz);
  camera_ = f.camera();
  frame_seq_ = f.sequence();
}

std::size_t SceneState::mesh_triangles() const {
  std::size_t n = 0;
  for (const auto& [k, c] : mesh_) n += c.indices.size() / 3;
  return n;
}

}  // namespace arsim::view
