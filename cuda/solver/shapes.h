#pragma once
// Rigid shapes as particle centres (body frame, metres): the solid is sampled
// on a cubic lattice of one particle diameter, so neighbouring particles just
// touch and the surface is covered without gaps.
#include <array>
#include <vector>

#include "core/math.h"

namespace arsim::solver {

// Every lattice point inside the box of these half extents (at least one
// particle per axis, centred).
std::vector<Vec3> box_points(Vec3 half_extents, float spacing);
// Lattice points inside the sphere.
std::vector<Vec3> sphere_points(float radius, float spacing);
// Lattice points inside a closed triangle mesh (inside = an odd number of
// crossings along +x). Throws std::invalid_argument if the mesh is empty,
// non-finite or encloses no lattice point.
std::vector<Vec3> mesh_points(const std::vector<Vec3>& vertices, const std::vector<std::array<int, 3>>& triangles,
                              float spacing);

}  // namespace arsim::solver
