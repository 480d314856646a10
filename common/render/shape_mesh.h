#pragma once
// A rigid body's triangles made ready for the compositor: a normal for each
// vertex, averaged over the triangles around it (smooth), or each triangle
// flat with its own three vertices.
#include <cstddef>
#include <cstdint>

#include "render/compositor.h"

namespace arsim::render {

// vertices: x y z triples; triangles: index triples. Throws
// std::invalid_argument for an index beyond the vertices.
ShapeMesh shape_mesh(const float* vertices, std::size_t vertex_count, const uint32_t* triangles,
                     std::size_t triangle_count, bool smooth);

}  // namespace arsim::render
