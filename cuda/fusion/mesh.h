#pragma once
// A triangle mesh with per-vertex colour and normal, as extracted from a volume.
#include <cstdint>
#include <vector>

#include "core/math.h"

namespace arsim {

struct Mesh {
  std::vector<Vec3> positions;
  std::vector<Vec3> normals;
  std::vector<Rgb8> colors;
  std::vector<uint32_t> indices;  // three per triangle, counter-clockwise seen from outside

  std::size_t vertex_count() const { return positions.size(); }
  std::size_t triangle_count() const { return indices.size() / 3; }
};

}  // namespace arsim
