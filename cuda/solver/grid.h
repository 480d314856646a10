#pragma once
// The neighbour grid of the particle solver: a uniform grid of cells one
// particle diameter wide, stored as a hash table over the sorted particles
// (Green 2008, "Particle Simulation using CUDA"): key every particle's cell,
// sort particles by key, record where each key's run starts and ends. The
// table has no bounds, so particles anywhere are found; two cells that share
// a key only add candidates that the distance test rejects.
//
// The key is the cell's Morton code (its coordinates' bits interleaved) cut
// to the table's size, not a scrambling hash: particles of neighbouring cells
// then sit near each other in the sorted arrays, so a neighbour loop reads
// memory the loops of nearby threads have just brought into cache. With a
// scrambling hash the 27 cells' runs were scattered over the arrays: the
// density kernel of a 1M-particle tank read 540 bytes per particle from an
// H100's DRAM (Nsight Compute), ten times the particle's own data; keyed by
// Morton code it reads 32. The code repeats every 2^(bits / 3) cells along
// each axis; the table has at least 2^9 entries, so the 27 cells around any
// cell have 27 different keys.
#include <cstdint>

#include "core/hd.h"
#include "core/math.h"
#include "core/read_only.h"

namespace arsim::solver {

struct GridView {
  const int* cell_start = nullptr;  // first sorted index of a hash's run, -1 if empty
  const int* cell_end = nullptr;    // one past its last
  uint32_t table_mask = 0;          // table size - 1 (a power of two)
  float inv_cell = 0.0f;

  ARSIM_HD Int3 cell_of(Vec3 p) const {
    return Int3{int(floorf(p.x * inv_cell)), int(floorf(p.y * inv_cell)), int(floorf(p.z * inv_cell))};
  }
  // Spreads the low 10 bits of v to every third bit.
  ARSIM_HD static uint32_t spread3(uint32_t v) {
    v &= 0x3ffu;
    v = (v | (v << 16)) & 0x030000ffu;
    v = (v | (v << 8)) & 0x0300f00fu;
    v = (v | (v << 4)) & 0x030c30c3u;
    v = (v | (v << 2)) & 0x09249249u;
    return v;
  }
  ARSIM_HD uint32_t hash(Int3 c) const {
    // Two's complement wraps negative coordinates the same way as positive ones.
    return (spread3(uint32_t(c.x)) | (spread3(uint32_t(c.y)) << 1) | (spread3(uint32_t(c.z)) << 2)) & table_mask;
  }

  // Calls f(k) for every sorted index k in the 27 cells around p, each once
  // (their keys differ: see above), the cells shared out over lanes
  // (core/lanes.h): a cell a lane on a warp; a thread alone runs the nested
  // loops below, in the same order (through the lane loop the CPU's contact
  // passes cost up to 40% more).
  template <class Lanes, class F>
  ARSIM_HD void for_each_candidate(const Lanes& lanes, Vec3 p, F&& f) const {
    if (lanes.alone()) {
      for_each_candidate(p, f);
      return;
    }
    const Int3 c = cell_of(p);
    lanes.for_each(0, 27, [&](int cell) {
      const uint32_t h = hash(Int3{c.x + cell % 3 - 1, c.y + (cell / 3) % 3 - 1, c.z + cell / 9 - 1});
      // An empty cell's end is stale: its start (-1) ends it.
      const int start = read_only(cell_start + h), stored_end = read_only(cell_end + h);
      const int end = start < 0 ? start : stored_end;
      for (int k = start; k < end; ++k) f(k);
    });
  }
  // The same on the item's thread alone, the cells' loops nested as the
  // fluid passes' scans compile best.
  template <class F>
  ARSIM_HD void for_each_candidate(Vec3 p, F&& f) const {
    const Int3 c = cell_of(p);
    for (int dz = -1; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const uint32_t h = hash(Int3{c.x + dx, c.y + dy, c.z + dz});
          const int start = read_only(cell_start + h), stored_end = read_only(cell_end + h);
          const int end = start < 0 ? start : stored_end;
          for (int k = start; k < end; ++k) f(k);
        }
  }
};

}  // namespace arsim::solver
