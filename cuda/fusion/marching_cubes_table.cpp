// Derivation of the marching-cubes tables.
//
// Every face of a cell is cut by the iso-surface into segments joining the
// crossing points on its edges. A face with two crossings has one segment; a
// face with four (diagonally opposite corners inside) is ambiguous, and we
// always cut off each inside corner on its own. That rule depends only on the
// four corner signs of the face, so two cells sharing a face agree and the
// mesh is watertight. Each crossing lies on exactly two faces of the cell, so
// the segments close into loops; each loop becomes a triangle fan oriented so
// that its normal points from the inside corners to the outside ones.
#include "fusion/marching_cubes_table.h"

#include <algorithm>
#include <stdexcept>
#include <vector>

namespace arsim::fusion {

namespace {

struct P3 {
  double x, y, z;
};

P3 corner_pos(int c) { return {double(c & 1), double((c >> 1) & 1), double((c >> 2) & 1)}; }

int edge_between(int c0, int c1) {
  int diff = c0 ^ c1;
  int axis = diff == 1 ? 0 : (diff == 2 ? 1 : 2);
  int base = c0 & c1;
  int k = ((base >> mc_low_other_axis(axis)) & 1) | (((base >> mc_high_other_axis(axis)) & 1) << 1);
  return 4 * axis + k;
}

McTable build() {
  McTable t{};
  for (int cube = 0; cube < 256; ++cube) {
    auto inside = [&](int c) { return (cube >> c) & 1; };
    std::vector<std::vector<int>> adj(12);
    for (int axis = 0; axis < 3; ++axis) {
      const int u = (axis + 1) % 3, v = (axis + 2) % 3;
      for (int side = 0; side < 2; ++side) {
        int cyc[4];
        const int uv[4][2] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
        for (int i = 0; i < 4; ++i) cyc[i] = (side << axis) | (uv[i][0] << u) | (uv[i][1] << v);
        int crossings[4], n = 0;
        for (int i = 0; i < 4; ++i)
          if (inside(cyc[i]) != inside(cyc[(i + 1) % 4])) crossings[n++] = i;
        auto edge_at = [&](int i) { return edge_between(cyc[i], cyc[(i + 1) % 4]); };
        auto link = [&](int e0, int e1) {
          adj[e0].push_back(e1);
          adj[e1].push_back(e0);
        };
        if (n == 2) {
          link(edge_at(crossings[0]), edge_at(crossings[1]));
        } else if (n == 4) {
          for (int i = 0; i < 4; ++i)
            if (inside(cyc[i])) link(edge_at((i + 3) % 4), edge_at(i));
        }
      }
    }
    std::vector<bool> used(12, false);
    int written = 0;
    for (int start = 0; start < 12; ++start) {
      if (adj[start].empty() || used[start]) continue;
      if (adj[start].size() != 2) throw std::logic_error("marching cubes: open loop");
      std::vector<int> loop{start};
      used[start] = true;
      int prev = start, cur = adj[start][0];
      while (cur != start) {
        loop.push_back(cur);
        used[cur] = true;
        int next = adj[cur][0] == prev ? adj[cur][1] : adj[cur][0];
        prev = cur;
        cur = next;
      }
      // Newell normal of the loop through edge midpoints, and the outward
      // direction (inside corner to outside corner) summed over its edges.
      std::vector<P3> pts;
      P3 out{0, 0, 0};
      for (int e : loop) {
        const int axis = mc_edge_axis(e), c0 = mc_edge_base_corner(e), c1 = c0 | (1 << axis);
        P3 a = corner_pos(c0), b = corner_pos(c1);
        pts.push_back({(a.x + b.x) / 2, (a.y + b.y) / 2, (a.z + b.z) / 2});
        const double s = inside(c0) ? 1.0 : -1.0;  // from inside to outside
        out.x += s * (b.x - a.x);
        out.y += s * (b.y - a.y);
        out.z += s * (b.z - a.z);
      }
      P3 nrm{0, 0, 0};
      for (std::size_t i = 0; i < pts.size(); ++i) {
        const P3& p = pts[i];
        const P3& q = pts[(i + 1) % pts.size()];
        nrm.x += (p.y - q.y) * (p.z + q.z);
        nrm.y += (p.z - q.z) * (p.x + q.x);
        nrm.z += (p.x - q.x) * (p.y + q.y);
      }
      if (nrm.x * out.x + nrm.y * out.y + nrm.z * out.z < 0) std::reverse(loop.begin() + 1, loop.end());
      for (std::size_t i = 1; i + 1 < loop.size(); ++i) {
        if (written == kMcMaxTriangles) throw std::logic_error("marching cubes: too many triangles");
        t.triangles[cube][3 * written + 0] = int8_t(loop[0]);
        t.triangles[cube][3 * written + 1] = int8_t(loop[i]);
        t.triangles[cube][3 * written + 2] = int8_t(loop[i + 1]);
        ++written;
      }
    }
    t.triangle_count[cube] = uint8_t(written);
    for (int i = 3 * written; i < 3 * kMcMaxTriangles; ++i) t.triangles[cube][i] = -1;
  }
  return t;
}

}  // namespace

const McTable& marching_cubes_table() {
  static const McTable table = build();
  return table;
}

}  // namespace arsim::fusion
