#pragma once
// Kernels over a TSDF grid, dense or hashed, that both volumes share: point
// samples of the distance, and marching cubes over a list of 8^3-voxel blocks
// (the dense grid's bricks that may hold a surface, the blocks a hashed one
// stores). A cell is based at a voxel of a listed block and reaches one voxel
// beyond it, into the neighbouring block where it lies at a block's far side,
// so the mesh has no seams between blocks. Included by the volumes' .cu
// files: it launches kernels.
#include <thrust/binary_search.h>
#include <thrust/sort.h>
#include <thrust/unique.h>

#include <cstdint>
#include <vector>

#include "core/buffer.h"
#include "core/parallel.h"
#include "core/voxel_grid.h"
#include "fusion/marching_cubes_table.h"
#include "fusion/mesh.h"

namespace arsim::fusion {

// Case index of a marching-cubes cell (corner voxel at x, y, z), or -1 where a
// corner is unobserved or a sign change jumps across the whole truncation band
// (the back of a surface next to free space seen from elsewhere), which is not
// a surface.
struct CellClassifier {
  VoxelGridView g;
  ARSIM_HD int operator()(int x, int y, int z) const {
    if (!g.contains(x, y, z, 0, 1)) return -1;
    float f[8];
    int cube = 0;
    VoxelGridView::Cursor cursor;
    for (int c = 0; c < 8; ++c) {
      const Voxel v = g.voxel(x + (c & 1), y + ((c >> 1) & 1), z + ((c >> 2) & 1), cursor);
      if (v.weight == 0) return -1;
      f[c] = VoxelGridView::tsdf_of(v);
      if (f[c] < 0.0f) cube |= 1 << c;
    }
    if (cube == 0 || cube == 255) return cube;
    for (int e = 0; e < 12; ++e) {
      const int c0 = mc_edge_base_corner(e), c1 = c0 | (1 << mc_edge_axis(e));
      if ((f[c0] < 0.0f) != (f[c1] < 0.0f) && fabsf(f[c0] - f[c1]) > 1.0f) return -1;
    }
    return cube;
  }
};

// A grid edge's name: its base voxel's coordinates (offset to be
// non-negative, z highest) and its axis, so that the cells sharing an edge
// share its vertex, and vertices come out in the order of their voxels.
struct EdgeId {
  static constexpr long long kOffset = kVoxelCoordLimit;
  ARSIM_HD static long long of(int x, int y, int z, int axis) {
    return ((static_cast<long long>(z) + kOffset) << 42) | ((static_cast<long long>(y) + kOffset) << 22) |
           ((static_cast<long long>(x) + kOffset) << 2) | axis;
  }
  ARSIM_HD static void decode(long long id, int& x, int& y, int& z, int& axis) {
    constexpr long long mask = (1ll << 20) - 1;
    axis = int(id & 3);
    x = int((id >> 2) & mask) - int(kOffset);
    y = int((id >> 22) & mask) - int(kOffset);
    z = int((id >> 42) & mask) - int(kOffset);
  }
};

// The cells of a list of blocks, block by block: cell i is voxel i %
// kBlockVoxels (x fastest) of block i / kBlockVoxels; false where that voxel
// bases no cell.
struct BlockCells {
  const Int3* block_origins;
  Int3 cell_limit;
  ARSIM_HD bool operator()(int i, int& x, int& y, int& z) const {
    const Int3 o = block_origins[i / kBlockVoxels];
    const int v = i % kBlockVoxels;
    x = o.x + (v & (kBlockSide - 1));
    y = o.y + ((v >> kBlockShift) & (kBlockSide - 1));
    z = o.z + (v >> (2 * kBlockShift));
    return x < cell_limit.x && y < cell_limit.y && z < cell_limit.z;
  }
};

// The tables marching cubes reads, in the backend's memory.
struct McTables {
  DeviceBuffer<int8_t> triangles;
  DeviceBuffer<uint8_t> counts;
  McTables() {
    const McTable& t = marching_cubes_table();
    std::vector<int8_t> tri(256 * 3 * kMcMaxTriangles);
    std::vector<uint8_t> count(256);
    for (int i = 0; i < 256; ++i) {
      std::copy(t.triangles[i].begin(), t.triangles[i].end(), tri.begin() + i * 3 * kMcMaxTriangles);
      count[i] = t.triangle_count[i];
    }
    triangles.upload(tri);
    counts.upload(count);
  }
};

// The mesh of the cells based in the listed blocks (block_origins: each
// block's first voxel), leaving out cells based at or beyond cell_limit on
// any axis (a dense grid's last voxel layer bases none).
inline Mesh march_blocks(const VoxelGridView& g, const Int3* block_origins, int blocks, Int3 cell_limit,
                         const McTables& tables) {
  const int8_t* tri = tables.triangles.data();
  const uint8_t* tri_count = tables.counts.data();
  const CellClassifier cell_case{g};
  const BlockCells cell_of{block_origins, cell_limit};
  const int cells = blocks * kBlockVoxels;
  Mesh mesh;
  if (cells <= 0) return mesh;

  DeviceBuffer<int> offsets(cells);
  int* off = offsets.data();
  parallel_for("mc_count", cells, [=] ARSIM_DEVICE_LAMBDA(int i) {
    int x, y, z;
    const int cube = cell_of(i, x, y, z) ? cell_case(x, y, z) : -1;
    off[i] = cube < 0 ? 0 : tri_count[cube];
  });
  const int triangles = exclusive_scan_total("mc_scan", off, cells);
  if (triangles == 0) return mesh;

  DeviceBuffer<long long> corner_edges(std::size_t(triangles) * 3);
  long long* ce = corner_edges.data();
  parallel_for("mc_emit", cells, [=] ARSIM_DEVICE_LAMBDA(int i) {
    int x, y, z;
    if (!cell_of(i, x, y, z)) return;
    const int cube = cell_case(x, y, z);
    if (cube <= 0 || cube == 255) return;
    const int n = tri_count[cube];
    const int8_t* tr = tri + cube * 3 * kMcMaxTriangles;
    for (int j = 0; j < 3 * n; ++j) {
      const int e = tr[j];
      const int axis = mc_edge_axis(e), c0 = mc_edge_base_corner(e);
      ce[3ll * off[i] + j] = EdgeId::of(x + (c0 & 1), y + ((c0 >> 1) & 1), z + ((c0 >> 2) & 1), axis);
    }
  });

  DeviceBuffer<long long> unique_edges(corner_edges.size());
  backend::copy_device_to_device(unique_edges.data(), ce, corner_edges.bytes());
  long long* ue = unique_edges.data();
  thrust::sort(thrust::device, ue, ue + corner_edges.size());
  const int vertices = int(thrust::unique(thrust::device, ue, ue + corner_edges.size()) - ue);
  check_launch("mc_unique");

  DeviceBuffer<uint32_t> indices(corner_edges.size());
  thrust::lower_bound(thrust::device, ue, ue + vertices, ce, ce + corner_edges.size(), indices.data());
  check_launch("mc_index");

  DeviceBuffer<Vec3> positions(vertices);
  DeviceBuffer<Rgb8> colors(vertices);
  Vec3* pos = positions.data();
  Rgb8* col = colors.data();
  parallel_for("mc_vertices", vertices, [=] ARSIM_DEVICE_LAMBDA(int i) {
    int x, y, z, axis;
    EdgeId::decode(ue[i], x, y, z, axis);
    const int x1 = x + (axis == 0), y1 = y + (axis == 1), z1 = z + (axis == 2);
    VoxelGridView::Cursor cursor;
    const float fa = VoxelGridView::tsdf_of(g.voxel(x, y, z, cursor));
    const float fb = VoxelGridView::tsdf_of(g.voxel(x1, y1, z1, cursor));
    const float s = fa / (fa - fb);
    Vec3 step{0, 0, 0};
    if (axis == 0) step.x = g.voxel_size;
    if (axis == 1) step.y = g.voxel_size;
    if (axis == 2) step.z = g.voxel_size;
    pos[i] = g.center(x, y, z) + step * s;
    if (!g.colors) {
      col[i] = Rgb8{0, 0, 0};
      return;
    }
    const Rgba8 qa = g.color(x, y, z, cursor), qb = g.color(x1, y1, z1, cursor);
    col[i] = Rgb8{uint8_t(lrintf(qa.r + (qb.r - qa.r) * s)), uint8_t(lrintf(qa.g + (qb.g - qa.g) * s)),
                  uint8_t(lrintf(qa.b + (qb.b - qa.b) * s))};
  });

  mesh.positions = positions.download();
  mesh.colors = colors.download();
  mesh.indices = indices.download();
  // Area-weighted vertex normals from the faces (cheap on the host, and well
  // defined even where the TSDF gradient is not).
  mesh.normals.assign(mesh.positions.size(), Vec3{0, 0, 0});
  for (std::size_t t = 0; t + 2 < mesh.indices.size(); t += 3) {
    const uint32_t i0 = mesh.indices[t], i1 = mesh.indices[t + 1], i2 = mesh.indices[t + 2];
    const Vec3 n = cross(mesh.positions[i1] - mesh.positions[i0], mesh.positions[i2] - mesh.positions[i0]);
    mesh.normals[i0] += n;
    mesh.normals[i1] += n;
    mesh.normals[i2] += n;
  }
  for (auto& n : mesh.normals) n = normalized(n);
  return mesh;
}

// Trilinear signed distance (metres) at world points; known[i] is 0 where
// the grid has not observed the point.
inline void sample_grid(const VoxelGridView& g, float mu, const std::vector<Vec3>& points, std::vector<float>& sdf_m,
                        std::vector<uint8_t>& known) {
  DeviceBuffer<Vec3> p;
  p.upload(points);
  DeviceBuffer<float> d(points.size());
  DeviceBuffer<uint8_t> k(points.size());
  const Vec3* pp = p.data();
  float* dp = d.data();
  uint8_t* kp = k.data();
  parallel_for("tsdf_sample", int(points.size()), [=] ARSIM_DEVICE_LAMBDA(int i) {
    float f = 0.0f;
    const bool ok = g.trilinear(pp[i], f);
    dp[i] = ok ? f * mu : 0.0f;
    kp[i] = ok ? 1 : 0;
  });
  sdf_m = d.download();
  known = k.download();
}

// The voxels at integer coordinates (weight 0 where none is stored).
inline std::vector<Voxel> read_grid_voxels(const VoxelGridView& g, const std::vector<Int3>& coords) {
  DeviceBuffer<Int3> at;
  at.upload(coords);
  DeviceBuffer<Voxel> out(coords.size());
  const Int3* c = at.data();
  Voxel* o = out.data();
  parallel_for("tsdf_read_voxels", int(coords.size()), [=] ARSIM_DEVICE_LAMBDA(int i) {
    const Int3 p = c[i];
    o[i] = g.contains(p.x, p.y, p.z, 0, 0) ? g.voxel(p.x, p.y, p.z) : Voxel{0, 0};
  });
  return out.download();
}

}  // namespace arsim::fusion
