#pragma once
// Which 8^3-voxel bricks of the dense grid may hold a surface, so that a ray
// crosses the rest (free space seen as such, or never seen) a brick at a time
// instead of a truncation band at a time. On real depth a third of the rays
// meet nothing inside the volume (beyond the sensor's range, or holes), and
// marching them voxel fetch by voxel fetch cost 90% of the raycast's samples.
//
// A brick is marked when any voxel within one voxel of it has left the +1
// free-space value (a band voxel or a negative one). The margin makes the test
// exact for trilinear sampling: a sample's eight corners are its floor voxel
// and the next one per axis, so every sample that touches a band voxel has its
// floor voxel in a marked brick. Marks are never cleared (a brick whose
// surface moved away only costs the ordinary march); reset clears them all.
#include <cstdint>

#include "core/hd.h"
#include "core/math.h"

namespace arsim::fusion {

struct SurfaceBricks {
  static constexpr int kShift = 3;       // bricks of 8 voxels a side: 64^3 bytes for a 512^3 grid, held in cache
  static constexpr int kChunkShift = 6;  // chunks of 8^3 bricks, so a ray crosses wide free space in a few steps
  static constexpr int kSize = 1 << kShift;

  uint8_t* flags;        // one per brick
  uint8_t* chunk_flags;  // one per chunk: any of its bricks marked
  Int3 dims;             // bricks per axis
  Int3 chunk_dims;

  static ARSIM_HD Int3 dims_for(Int3 voxels, int shift = kShift) {
    const int s = (1 << shift) - 1;
    return Int3{(voxels.x + s) >> shift, (voxels.y + s) >> shift, (voxels.z + s) >> shift};
  }

  ARSIM_HD int index(int bx, int by, int bz) const { return bx + dims.x * (by + dims.y * bz); }

  // Marks the bricks of every voxel within one of (x, y, z) along each axis.
  // Per axis those are the bricks of x - 1 and x + 1 (x's own is one of them).
  ARSIM_HD void mark_around(int x, int y, int z) const {
    const int bx[2] = {clamp_brick(x - 1, dims.x), clamp_brick(x + 1, dims.x)};
    const int by[2] = {clamp_brick(y - 1, dims.y), clamp_brick(y + 1, dims.y)};
    const int bz[2] = {clamp_brick(z - 1, dims.z), clamp_brick(z + 1, dims.z)};
    for (int k = 0; k < (bz[0] == bz[1] ? 1 : 2); ++k)
      for (int j = 0; j < (by[0] == by[1] ? 1 : 2); ++j)
        for (int i = 0; i < (bx[0] == bx[1] ? 1 : 2); ++i) mark_brick(bx[i], by[j], bz[k]);
  }

  // How far (in voxels, along dir in voxels per unit) a ray at continuous
  // voxel coordinates g (voxel centres at integers, inside the grid) can go
  // before its floor voxel may enter a brick with a surface: to the end of
  // g's chunk or brick where that holds no surface, else 0.
  ARSIM_HD float free_run(Vec3 g, Vec3 dir) const {
    const int x = int(floorf(g.x)), y = int(floorf(g.y)), z = int(floorf(g.z));
    const int c = (x >> kChunkShift) + chunk_dims.x * ((y >> kChunkShift) + chunk_dims.y * (z >> kChunkShift));
    if (!chunk_flags[c]) return exit_distance(g, dir, kChunkShift);
    if (!flags[index(x >> kShift, y >> kShift, z >> kShift)]) return exit_distance(g, dir, kShift);
    return 0.0f;
  }

  // Distance along dir from g until its floor voxel leaves the aligned box of
  // 2^shift voxels a side that holds it.
  ARSIM_HD static float exit_distance(Vec3 g, Vec3 dir, int shift) {
    const float gv[3] = {g.x, g.y, g.z}, dv[3] = {dir.x, dir.y, dir.z};
    float t = 1e30f;
    for (int a = 0; a < 3; ++a) {
      const float lo = float((int(floorf(gv[a])) >> shift) << shift);
      if (dv[a] > 1e-12f) t = fminf(t, (lo + float(1 << shift) - gv[a]) / dv[a]);
      else if (dv[a] < -1e-12f) t = fminf(t, (gv[a] - lo) / -dv[a]);
    }
    return t;
  }

 private:
  ARSIM_HD static int clamp_brick(int voxel, int n) { return clampi(voxel < 0 ? 0 : voxel >> kShift, 0, n - 1); }

  ARSIM_HD void mark_brick(int bx, int by, int bz) const {
    constexpr int up = kChunkShift - kShift;
    mark(flags + index(bx, by, bz));
    mark(chunk_flags + (bx >> up) + chunk_dims.x * ((by >> up) + chunk_dims.y * (bz >> up)));
  }

  // Many threads may mark one brick with the same value; look first, so a
  // marked brick costs a read, and store atomically on the OpenMP backend,
  // where a plain racing store is undefined behaviour.
  ARSIM_HD static void mark(uint8_t* f) {
#if defined(__CUDA_ARCH__)
    if (!*f) *f = 1;
#else
    if (!__atomic_load_n(f, __ATOMIC_RELAXED)) __atomic_store_n(f, uint8_t(1), __ATOMIC_RELAXED);
#endif
  }
};

}  // namespace arsim::fusion
