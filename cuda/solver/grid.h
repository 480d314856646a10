#pragma once
// The neighbour grid of the particle solver: a uniform grid of cells one
// particle diameter wide, stored as a hash table over the sorted particles
// (Green 2008, "Particle Simulation using CUDA"): hash every particle's cell,
// sort particles by hash, record where each hash's run starts and ends. The
// table has no bounds, so particles anywhere are found; two cells that share
// a hash only add candidates that the distance test rejects.
#include <cstdint>

#include "core/hd.h"
#include "core/math.h"

namespace arsim::solver {

struct GridView {
  const int* cell_start = nullptr;  // first sorted index of a hash's run, -1 if empty
  const int* cell_end = nullptr;    // one past its last
  uint32_t table_mask = 0;          // table size - 1 (a power of two)
  float inv_cell = 0.0f;

  ARSIM_HD Int3 cell_of(Vec3 p) const {
    return Int3{int(floorf(p.x * inv_cell)), int(floorf(p.y * inv_cell)), int(floorf(p.z * inv_cell))};
  }
  ARSIM_HD uint32_t hash(Int3 c) const {
    return ((uint32_t(c.x) * 73856093u) ^ (uint32_t(c.y) * 19349663u) ^ (uint32_t(c.z) * 83492791u)) & table_mask;
  }

  // Calls f(k) for every sorted index k in the 27 cells around p: each
  // candidate once, even where two of the cells share a hash.
  template <class F>
  ARSIM_HD void for_each_candidate(Vec3 p, F&& f) const {
    const Int3 c = cell_of(p);
    uint32_t seen[27];
    int n_seen = 0;
    for (int dz = -1; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const uint32_t h = hash(Int3{c.x + dx, c.y + dy, c.z + dz});
          bool dup = false;
          for (int s = 0; s < n_seen; ++s) dup = dup || seen[s] == h;
          if (dup) continue;
          seen[n_seen++] = h;
          const int start = cell_start[h];
          if (start < 0) continue;
          const int end = cell_end[h];
          for (int k = start; k < end; ++k) f(k);
        }
  }
};

}  // namespace arsim::solver
