// The derived marching-cubes tables: every case yields closed, consistently
// oriented patches that cut exactly the edges whose ends differ in sign.
#include <gtest/gtest.h>

#include <map>
#include <set>

#include "fusion/marching_cubes_table.h"

using namespace arsim::fusion;

namespace {
bool inside(int cube, int corner) { return (cube >> corner) & 1; }
int corner_a(int e) { return mc_edge_base_corner(e); }
int corner_b(int e) { return mc_edge_base_corner(e) | (1 << mc_edge_axis(e)); }
// The faces (axis, side) an edge lies on.
std::set<std::pair<int, int>> faces_of(int e) {
  std::set<std::pair<int, int>> f;
  const int c = corner_a(e), axis = mc_edge_axis(e);
  for (int a = 0; a < 3; ++a)
    if (a != axis) f.insert({a, (c >> a) & 1});
  return f;
}
}  // namespace

TEST(MarchingCubesTable, EdgesJoinTheRightCorners) {
  std::set<std::pair<int, int>> seen;
  for (int e = 0; e < 12; ++e) {
    const int a = corner_a(e), b = corner_b(e);
    EXPECT_EQ(__builtin_popcount(a ^ b), 1);
    EXPECT_EQ(a ^ b, 1 << mc_edge_axis(e));
    seen.insert({a, b});
  }
  EXPECT_EQ(seen.size(), 12u);
}

TEST(MarchingCubesTable, EveryCaseCutsExactlyTheSignChangingEdges) {
  const McTable& t = marching_cubes_table();
  EXPECT_EQ(t.triangle_count[0], 0);
  EXPECT_EQ(t.triangle_count[255], 0);
  int max_triangles = 0;
  for (int cube = 1; cube < 255; ++cube) {
    std::set<int> cut, used;
    for (int e = 0; e < 12; ++e)
      if (inside(cube, corner_a(e)) != inside(cube, corner_b(e))) cut.insert(e);
    const int n = t.triangle_count[cube];
    max_triangles = std::max(max_triangles, n);
    ASSERT_GT(n, 0) << "case " << cube;
    for (int i = 0; i < 3 * n; ++i) used.insert(t.triangles[cube][i]);
    if (n < kMcMaxTriangles) EXPECT_EQ(t.triangles[cube][3 * n], -1) << "case " << cube << " not terminated";
    EXPECT_EQ(used, cut) << "case " << cube;
  }
  EXPECT_LE(max_triangles, kMcMaxTriangles);
}

TEST(MarchingCubesTable, PatchesAreClosedInsideTheCellAndOpenOnlyOnFaces) {
  const McTable& t = marching_cubes_table();
  for (int cube = 1; cube < 255; ++cube) {
    std::map<std::pair<int, int>, int> directed;
    for (int i = 0; i < t.triangle_count[cube]; ++i)
      for (int k = 0; k < 3; ++k) ++directed[{t.triangles[cube][3 * i + k], t.triangles[cube][3 * i + (k + 1) % 3]}];
    for (const auto& [edge, count] : directed) {
      EXPECT_EQ(count, 1) << "case " << cube;
      const bool reverse = directed.count({edge.second, edge.first}) > 0;
      // A segment without its reverse is a boundary of the patch: both of its
      // points must lie on one face of the cell, where the neighbour continues it.
      std::set<std::pair<int, int>> common;
      const auto fa = faces_of(edge.first), fb = faces_of(edge.second);
      for (const auto& f : fa)
        if (fb.count(f)) common.insert(f);
      if (!reverse) EXPECT_FALSE(common.empty()) << "case " << cube << " open inside the cell";
    }
  }
}

TEST(MarchingCubesTable, SingleCornerCasesFaceAwayFromTheInsideCorner) {
  const McTable& t = marching_cubes_table();
  for (int c = 0; c < 8; ++c) {
    const int cube = 1 << c;
    ASSERT_EQ(t.triangle_count[cube], 1);
    // Positions of the three edge midpoints; the normal must point away from corner c.
    float p[3][3];
    for (int k = 0; k < 3; ++k) {
      const int e = t.triangles[cube][k];
      const int a = corner_a(e), b = corner_b(e);
      for (int d = 0; d < 3; ++d) p[k][d] = 0.5f * (((a >> d) & 1) + ((b >> d) & 1));
    }
    const float u[3] = {p[1][0] - p[0][0], p[1][1] - p[0][1], p[1][2] - p[0][2]};
    const float v[3] = {p[2][0] - p[0][0], p[2][1] - p[0][1], p[2][2] - p[0][2]};
    const float n[3] = {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
    const float to_corner[3] = {float(c & 1) - p[0][0], float((c >> 1) & 1) - p[0][1], float((c >> 2) & 1) - p[0][2]};
    EXPECT_LT(n[0] * to_corner[0] + n[1] * to_corner[1] + n[2] * to_corner[2], 0.0f) << "corner " << c;
  }
}
