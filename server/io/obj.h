#pragma once
// Wavefront OBJ geometry: vertices and faces (polygons are fanned into
// triangles; texture and normal indices are ignored).
#include <array>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/math.h"

namespace arsim::io {

struct ObjError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct TriangleMesh {
  std::vector<Vec3> vertices;
  std::vector<std::array<int, 3>> triangles;
};

// Throws ObjError naming the file and line of anything it cannot read.
TriangleMesh read_obj(const std::string& path);

}  // namespace arsim::io
