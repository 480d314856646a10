#pragma once
// A TSDF grid as kernels see it: its voxels, their colours, and trilinear
// reads of the TSDF. Dense (a regular array) or hashed (8^3-voxel blocks found
// through core/voxel_hash.h); fusion writes it (fusion/dense_volume.cu,
// fusion/hashed_volume.cu) and the physics' scene view reads it
// (scene/scene_sdf.h), so it lives below both.
#include <cstdint>

#include "core/hd.h"
#include "core/math.h"
#include "core/voxel_hash.h"

namespace arsim {

// 16-bit TSDF in [-1, 1] and an integer observation weight: 4 bytes a voxel,
// as in KinectFusion, so a 512^3 grid is 512 MiB (plus 4 bytes of colour).
struct Voxel {
  int16_t tsdf;
  uint16_t weight;
};

struct Rgba8 {
  uint8_t r, g, b, a;
};

constexpr float kTsdfScale = 32767.0f;

struct VoxelGridView {
  // Dense: dims.x * dims.y * dims.z voxels, x fastest. Hashed: the block
  // pool, kBlockVoxels a block in index_in_block order.
  Voxel* voxels;
  Rgba8* colors;  // beside the voxels, or null
  Int3 dims;      // dense: voxels per axis (hashed: unused)
  float voxel_size;
  // Voxel (i,j,k) has its centre at origin + (i+0.5, j+0.5, k+0.5) *
  // voxel_size; a dense grid's minimum corner.
  Vec3 origin;
  BlockHashView hash{};  // entries null: dense

  ARSIM_HD bool hashed() const { return hash.entries != nullptr; }
  ARSIM_HD int index(int x, int y, int z) const { return x + dims.x * (y + dims.y * z); }

  // Whether the voxels from (x - below, y - below, z - below) to (x + above,
  // y + above, z + above) can be stored: inside a dense grid, within the
  // coordinate range of a hashed one.
  ARSIM_HD ARSIM_INLINE bool contains(int x, int y, int z, int below, int above) const {
    if (hashed()) {
      constexpr int l = kVoxelCoordLimit;
      return x - below > -l && y - below > -l && z - below > -l && x + above < l && y + above < l && z + above < l;
    }
    return x - below >= 0 && y - below >= 0 && z - below >= 0 && x + above < dims.x && y + above < dims.y &&
           z + above < dims.z;
  }

  // The last block a hashed read found, so that reads of neighbouring
  // voxels (a cell's corners) look the table up once a block.
  struct Cursor {
    Int3 block{-2 * kBlockCoordLimit, 0, 0};  // none
    int pool = kNoBlock;
  };
  ARSIM_HD ARSIM_INLINE long long stored_at(int x, int y, int z, Cursor& cursor) const {
    if (!hashed()) return index(x, y, z);
    const Int3 b = block_of_voxel(x, y, z);
    if (b.x != cursor.block.x || b.y != cursor.block.y || b.z != cursor.block.z) {
      cursor.block = b;
      cursor.pool = hash.find(b);
    }
    return cursor.pool >= 0 ? static_cast<long long>(cursor.pool) * kBlockVoxels + index_in_block(x, y, z) : -1;
  }

  // The voxel at (x, y, z), which contains() must allow; unobserved (weight
  // 0) where a hashed grid stores none.
  ARSIM_HD ARSIM_INLINE Voxel voxel(int x, int y, int z, Cursor& cursor) const {
    const long long i = stored_at(x, y, z, cursor);
    return i >= 0 ? voxels[i] : Voxel{0, 0};
  }
  ARSIM_HD Voxel voxel(int x, int y, int z) const {
    Cursor cursor;
    return voxel(x, y, z, cursor);
  }
  ARSIM_HD Rgba8 color(int x, int y, int z, Cursor& cursor) const {
    const long long i = stored_at(x, y, z, cursor);
    return i >= 0 ? colors[i] : Rgba8{0, 0, 0, 0};
  }
  ARSIM_HD Vec3 center(int x, int y, int z) const {
    return origin + Vec3{(x + 0.5f) * voxel_size, (y + 0.5f) * voxel_size, (z + 0.5f) * voxel_size};
  }
  ARSIM_HD static float tsdf_of(Voxel v) { return float(v.tsdf) / kTsdfScale; }

  // The TSDF at the eight corners of the cell from voxel (x0, y0, z0), which
  // must lie inside the grid; false if any was never observed. All eight
  // are read before any is tested: a test between two reads would make each
  // read wait for the one before it (a GPU does not issue a load ahead of
  // the branch that guards it), eight memory latencies in a row.
  ARSIM_HD ARSIM_INLINE bool corners(int x0, int y0, int z0, float c[8], Cursor& cursor) const {
    Voxel v[8];
    for (int i = 0; i < 8; ++i) v[i] = voxel(x0 + (i & 1), y0 + ((i >> 1) & 1), z0 + ((i >> 2) & 1), cursor);
    bool observed = true;
    for (int i = 0; i < 8; ++i) {
      observed = observed && v[i].weight != 0;
      c[i] = tsdf_of(v[i]);
    }
    return observed;
  }

  // Continuous voxel coordinates of a world point (voxel centres at integers).
  ARSIM_HD Vec3 to_grid(Vec3 p) const { return (p - origin) / voxel_size - Vec3{0.5f, 0.5f, 0.5f}; }

  // Trilinear TSDF at a world point; false where any of the eight voxels
  // around it is outside the grid or was never observed.
  ARSIM_HD ARSIM_INLINE bool trilinear(Vec3 p, float& tsdf, Cursor& cursor) const {
    const Vec3 g = to_grid(p);
    const int x0 = int(floorf(g.x)), y0 = int(floorf(g.y)), z0 = int(floorf(g.z));
    if (!contains(x0, y0, z0, 0, 1)) return false;
    const float fx = g.x - x0, fy = g.y - y0, fz = g.z - z0;
    float c[8];
    if (!corners(x0, y0, z0, c, cursor)) return false;
    tsdf = blend(c, fx, fy, fz);
    return true;
  }

  // Trilinear colour at a world point from the corners that have seen colour
  // (a > 0), renormalised over them; false where none has. A surface's
  // texture then varies smoothly across voxels, as the photometric term's
  // image gradients need.
  ARSIM_HD bool trilinear_color(Vec3 p, float rgb[3], Cursor& cursor) const {
    const Vec3 g = to_grid(p);
    const int x0 = int(floorf(g.x)), y0 = int(floorf(g.y)), z0 = int(floorf(g.z));
    if (!contains(x0, y0, z0, 0, 1)) return false;
    const float f[3] = {g.x - x0, g.y - y0, g.z - z0};
    float sum[3] = {0, 0, 0}, total = 0;
    for (int i = 0; i < 8; ++i) {
      const Rgba8 c = color(x0 + (i & 1), y0 + ((i >> 1) & 1), z0 + ((i >> 2) & 1), cursor);
      if (c.a == 0) continue;
      float w = 1.0f;
      for (int axis = 0; axis < 3; ++axis) w *= (i >> axis) & 1 ? f[axis] : 1.0f - f[axis];
      sum[0] += w * c.r, sum[1] += w * c.g, sum[2] += w * c.b;
      total += w;
    }
    if (!(total > 1e-6f)) return false;
    for (int k = 0; k < 3; ++k) rgb[k] = sum[k] / total;
    return true;
  }

  // Nearest voxel's TSDF; false if outside or unobserved.
  ARSIM_HD ARSIM_INLINE bool nearest(Vec3 p, float& tsdf, Cursor& cursor) const {
    const Vec3 g = to_grid(p);
    const int x = int(floorf(g.x + 0.5f)), y = int(floorf(g.y + 0.5f)), z = int(floorf(g.z + 0.5f));
    if (!contains(x, y, z, 0, 0)) return false;
    const Voxel v = voxel(x, y, z, cursor);
    if (v.weight == 0) return false;
    tsdf = tsdf_of(v);
    return true;
  }

  // The trilinear blend of a cell's corners, c[i] at corner (i & 1, (i >> 1)
  // & 1, i >> 2), at the fractions f: along x, then y, then z.
  ARSIM_HD static float blend(const float c[8], float fx, float fy, float fz) {
    const float c00 = c[0] + (c[1] - c[0]) * fx, c10 = c[2] + (c[3] - c[2]) * fx;
    const float c01 = c[4] + (c[5] - c[4]) * fx, c11 = c[6] + (c[7] - c[6]) * fx;
    const float c0 = c00 + (c10 - c00) * fy, c1 = c01 + (c11 - c01) * fy;
    return c0 + (c1 - c0) * fz;
  }

  // TSDF gradient in TSDF units (the truncation distance) per metre, by
  // central differences of trilinear samples one voxel apart; where the
  // observed band is too thin for that stencil, the analytic gradient of the
  // trilinear cell containing p. Times the truncation distance it is the
  // gradient of the distance itself: 1 for a metric distance field.
  // The samples at p +- one voxel along an axis blend p's own fractions over
  // the cells beside p's, so the six of them read the 32 voxels of p's cell
  // and the layers either side of it along each axis once each (48 reads as
  // six separate lookups): most of a scene query's cost.
  ARSIM_HD bool gradient(Vec3 p, Vec3& g, Cursor& cursor) const {
    const Vec3 q = to_grid(p);
    const int x0 = int(floorf(q.x)), y0 = int(floorf(q.y)), z0 = int(floorf(q.z));
    if (contains(x0, y0, z0, 1, 2)) {
      const float fx = q.x - x0, fy = q.y - y0, fz = q.z - z0;
      // Corner (a, b, c) of the 4 x 4 x 4 block from (x0 - 1, y0 - 1, z0 - 1);
      // only the cross through the middle 2 x 2 x 2 is read.
      bool observed = true;
      auto at = [&](int a, int b, int c) {
        const Voxel v = voxel(x0 - 1 + a, y0 - 1 + b, z0 - 1 + c, cursor);
        observed = observed && v.weight != 0;
        return tsdf_of(v);
      };
      float centre[8];
      for (int i = 0; i < 8; ++i) centre[i] = at(1 + (i & 1), 1 + ((i >> 1) & 1), 1 + ((i >> 2) & 1));
      float xp[8], xm[8], yp[8], ym[8], zp[8], zm[8];
      for (int i = 0; i < 8; ++i) {
        const int a = i & 1, b = (i >> 1) & 1, c = (i >> 2) & 1;
        // The cell one voxel up along x has p's cell's upper x corners as its
        // lower ones, and so on.
        xp[i] = a ? at(3, 1 + b, 1 + c) : centre[i | 1];
        xm[i] = a ? centre[i & ~1] : at(0, 1 + b, 1 + c);
        yp[i] = b ? at(1 + a, 3, 1 + c) : centre[i | 2];
        ym[i] = b ? centre[i & ~2] : at(1 + a, 0, 1 + c);
        zp[i] = c ? at(1 + a, 1 + b, 3) : centre[i | 4];
        zm[i] = c ? centre[i & ~4] : at(1 + a, 1 + b, 0);
      }
      if (observed) {
        g = Vec3{blend(xp, fx, fy, fz) - blend(xm, fx, fy, fz), blend(yp, fx, fy, fz) - blend(ym, fx, fy, fz),
                 blend(zp, fx, fy, fz) - blend(zm, fx, fy, fz)} /
            (2.0f * voxel_size);
        return true;
      }
    }
    if (!cell_gradient(p, g, cursor)) return false;
    g = g / voxel_size;
    return true;
  }

  // Per voxel (the blend's derivatives along its cell's unit axes).
  ARSIM_HD bool cell_gradient(Vec3 p, Vec3& g, Cursor& cursor) const {
    const Vec3 q = to_grid(p);
    const int x0 = int(floorf(q.x)), y0 = int(floorf(q.y)), z0 = int(floorf(q.z));
    if (!contains(x0, y0, z0, 0, 1)) return false;
    const float fx = q.x - x0, fy = q.y - y0, fz = q.z - z0;
    float c[8];
    if (!corners(x0, y0, z0, c, cursor)) return false;
    // Partial derivatives of the trilinear blend of the eight corners.
    const float dx = (1 - fy) * (1 - fz) * (c[1] - c[0]) + fy * (1 - fz) * (c[3] - c[2]) +
                     (1 - fy) * fz * (c[5] - c[4]) + fy * fz * (c[7] - c[6]);
    const float dy = (1 - fx) * (1 - fz) * (c[2] - c[0]) + fx * (1 - fz) * (c[3] - c[1]) +
                     (1 - fx) * fz * (c[6] - c[4]) + fx * fz * (c[7] - c[5]);
    const float dz = (1 - fx) * (1 - fy) * (c[4] - c[0]) + fx * (1 - fy) * (c[5] - c[1]) +
                     (1 - fx) * fy * (c[6] - c[2]) + fx * fy * (c[7] - c[3]);
    g = Vec3{dx, dy, dz};
    return true;
  }

  // The reads above with a cursor of their own, for a single read; a walk
  // through neighbouring points (a ray, a query's stencils) passes one
  // cursor to them all and looks a block up once.
  ARSIM_HD bool corners(int x0, int y0, int z0, float c[8]) const {
    Cursor cursor;
    return corners(x0, y0, z0, c, cursor);
  }
  ARSIM_HD bool trilinear(Vec3 p, float& tsdf) const {
    Cursor cursor;
    return trilinear(p, tsdf, cursor);
  }
  ARSIM_HD bool trilinear_color(Vec3 p, float rgb[3]) const {
    Cursor cursor;
    return trilinear_color(p, rgb, cursor);
  }
  ARSIM_HD bool nearest(Vec3 p, float& tsdf) const {
    Cursor cursor;
    return nearest(p, tsdf, cursor);
  }
  ARSIM_HD bool gradient(Vec3 p, Vec3& g) const {
    Cursor cursor;
    return gradient(p, g, cursor);
  }
  ARSIM_HD bool cell_gradient(Vec3 p, Vec3& g) const {
    Cursor cursor;
    return cell_gradient(p, g, cursor);
  }
};

}  // namespace arsim
