#pragma once
// Marching-cubes case tables, derived at start-up from the cube's geometry
// rather than typed in: see marching_cubes_table.cpp for the rules.
//
// Corner c of a cell sits at offset (c & 1, (c >> 1) & 1, (c >> 2) & 1).
// Edge e = 4 * axis + k runs along `axis` from corner edge_base_corner(e).
// A corner is inside (bit set in the case index) where the TSDF is negative.
#include <array>
#include <cstdint>

#include "core/hd.h"

namespace arsim::fusion {

constexpr int kMcMaxTriangles = 8;

struct McTable {
  // For each of the 256 cases: edge indices, three per triangle, counter-
  // clockwise seen from the outside (positive side); -1 after the last.
  std::array<std::array<int8_t, 3 * kMcMaxTriangles>, 256> triangles;
  std::array<uint8_t, 256> triangle_count;
};

ARSIM_HD inline int mc_edge_axis(int edge) { return edge / 4; }

// The two axes other than `axis`, lower first.
ARSIM_HD inline int mc_low_other_axis(int axis) { return axis == 0 ? 1 : 0; }
ARSIM_HD inline int mc_high_other_axis(int axis) { return axis == 2 ? 1 : 2; }

ARSIM_HD inline int mc_edge_base_corner(int edge) {
  const int axis = edge / 4, k = edge % 4;
  return ((k & 1) << mc_low_other_axis(axis)) | (((k >> 1) & 1) << mc_high_other_axis(axis));
}

const McTable& marching_cubes_table();

}  // namespace arsim::fusion
