// Sparse TSDF by voxel-block hashing (Niessner et al. 2013; InfiniTAM's
// design): 8^3-voxel blocks are allocated where each depth ray's truncation
// band passes, found through the spatial hash of core/voxel_hash.h, and only
// the stored blocks in view are integrated. Rays step over blocks it does not
// store, marching cubes runs over the stored blocks, and readers (physics
// among them) see the same VoxelGridView as the dense grid's, so every
// per-voxel function is the dense volume's own.
#include <algorithm>
#include <climits>
#include <cmath>
#include <stdexcept>
#include <string>

#include "core/atomic.h"
#include "core/parallel.h"
#include "core/voxel_hash.h"
#include "fusion/grid_kernels.h"
#include "fusion/raycast.h"
#include "fusion/surface_bricks.h"
#include "fusion/tsdf_update.h"
#include "fusion/volume.h"

namespace arsim::fusion {

namespace {

// What a pool slot that holds no block has for its coordinates (the byte
// pattern 0x80 fills it with): beyond every block coordinate.
constexpr int kUnusedSlot = int(0x80808080u);

struct Counters {
  int overflow_used;        // overflow entries handed out (BlockHashView::overflow_used points here)
  int blocks_taken;         // pool slots handed out
  int blocks_refused;       // this frame: blocks the pool or the overflow list could not hold
  int chunk_overflow_used;  // the chunk table's
  int chunks_incomplete;    // a chunk with a stored block could not be entered in the chunk table
};

// Chunks of 8^3 blocks (64^3 voxels, 32 cm at 5 mm). A second table holds
// every chunk with a stored block, so that a ray through space the volume
// never stored crosses it a chunk at a time: rays that meet no surface (no
// depth there, or beyond the sensor's range; a third of them on real frames)
// otherwise looked the table up block by block all the way to the range's end,
// two thirds of the raycast's time on TUM fr2/desk at 5 mm.
constexpr int kChunkShift = 3;  // blocks a chunk's edge, as a shift
ARSIM_HD inline Int3 chunk_of_block(Int3 b) { return Int3{b.x >> kChunkShift, b.y >> kChunkShift, b.z >> kChunkShift}; }

struct BlockBounds {
  Int3 lo, hi;
};
struct BlockBoundsUnion {
  ARSIM_HD BlockBounds operator()(BlockBounds a, BlockBounds b) const {
    return BlockBounds{
        Int3{a.lo.x < b.lo.x ? a.lo.x : b.lo.x, a.lo.y < b.lo.y ? a.lo.y : b.lo.y, a.lo.z < b.lo.z ? a.lo.z : b.lo.z},
        Int3{a.hi.x > b.hi.x ? a.hi.x : b.hi.x, a.hi.y > b.hi.y ? a.hi.y : b.hi.y, a.hi.z > b.hi.z ? a.hi.z : b.hi.z}};
  }
};

struct DepthMax {
  ARSIM_HD float operator()(float a, float b) const { return fmaxf(a, b); }
};

// Storage for a block entry that has none, from the pool's next free slot.
// One thread takes it (the one whose compare-and-swap moves the entry from
// kNoBlock to kClaiming); where the pool is full the entry stays without.
struct BlockClaim {
  int* blocks_taken;
  int* blocks_refused;
  Int3* block_coords;
  int capacity;
  BlockHashView chunks;
  int* chunks_incomplete;
  ARSIM_HD void operator()(HashEntry* entry, Int3 block) const {
    if (atomic_load(&entry->block) != kNoBlock) return;
    if (atomic_cas(&entry->block, kNoBlock, kClaiming) != kNoBlock) return;
    int slot = capacity;
    if (atomic_load(blocks_taken) < capacity) slot = atomic_fetch_add(blocks_taken, 1);
    if (slot >= capacity) {
      atomic_add(blocks_refused, 1);
      atomic_store(&entry->block, kNoBlock);
      return;
    }
    block_coords[slot] = block;
    if (!chunks.insert(chunk_of_block(block))) atomic_store(chunks_incomplete, 1);
    store_fence();
    atomic_store(&entry->block, slot);
  }
};

// The blocks a segment crosses (a and b in block units), in order, by a
// 3D digital differential analyser (Amanatides and Woo 1987); at most
// max_blocks of them.
template <class Visit>
ARSIM_HD void blocks_on_segment(Vec3 a, Vec3 b, int max_blocks, const Visit& visit) {
  int c[3] = {int(floorf(a.x)), int(floorf(a.y)), int(floorf(a.z))};
  const int end[3] = {int(floorf(b.x)), int(floorf(b.y)), int(floorf(b.z))};
  const float from[3] = {a.x, a.y, a.z}, d[3] = {b.x - a.x, b.y - a.y, b.z - a.z};
  int step[3];
  float next[3], delta[3];  // in units of the segment's length
  for (int axis = 0; axis < 3; ++axis) {
    step[axis] = d[axis] > 0.0f ? 1 : -1;
    if (fabsf(d[axis]) < 1e-12f) {
      next[axis] = delta[axis] = 1e30f;
      continue;
    }
    const float boundary = d[axis] > 0.0f ? float(c[axis] + 1) : float(c[axis]);
    next[axis] = (boundary - from[axis]) / d[axis];
    delta[axis] = 1.0f / fabsf(d[axis]);
  }
  for (int n = 0; n < max_blocks; ++n) {
    visit(Int3{c[0], c[1], c[2]});
    if (c[0] == end[0] && c[1] == end[1] && c[2] == end[2]) return;
    const int axis = next[0] < next[1] ? (next[0] < next[2] ? 0 : 2) : (next[1] < next[2] ? 1 : 2);
    if (next[axis] > 1.0f) return;
    c[axis] += step[axis];
    next[axis] += delta[axis];
  }
}

// The march's Skip (fusion/raycast.h): a block the table does not store is
// unobserved; a ray crosses it in one step, until its floor voxel (the base
// of every trilinear sample) leaves the block.
// Where the chunk holds no stored block, to the chunk's end.
struct UnstoredBlocks {
  VoxelGridView g;
  BlockHashView chunks;
  bool use_chunks;  // false once a chunk could not be entered: then the chunk table may miss one
  ARSIM_HD SkipRun operator()(Vec3 p, Vec3 dir, VoxelGridView::Cursor& cursor) const {
    const Vec3 q = g.to_grid(p);
    const int x = int(floorf(q.x)), y = int(floorf(q.y)), z = int(floorf(q.z));
    if (!g.contains(x, y, z, 0, 0)) return SkipRun{0.0f, false};
    if (g.stored_at(x, y, z, cursor) >= 0) return SkipRun{0.0f, false};
    if (use_chunks && !chunks.find_entry(chunk_of_block(block_of_voxel(x, y, z))))
      return SkipRun{SurfaceBricks::exit_distance(q, dir, kBlockShift + kChunkShift), false};
    return SkipRun{SurfaceBricks::exit_distance(q, dir, kBlockShift), false};
  }
};

class HashedTsdfVolume final : public TsdfVolume {
 public:
  explicit HashedTsdfVolume(const VolumeConfig& c) : config_(c) {
    const HashParams& h = c.hash;
    if (!(c.voxel_size_m > 0.0f)) throw std::invalid_argument("volume.voxel_size_m: must be positive");
    if (!(c.integration.truncation_m > 0.0f)) throw std::invalid_argument("volume.truncation_m: must be positive");
    if (h.block_capacity < 1 || h.block_capacity > (1 << 22))
      throw std::invalid_argument("volume.block_capacity: 1 to 4194304 blocks");
    if (h.bucket_count < 1 || h.bucket_count > (1 << 26) || (h.bucket_count & (h.bucket_count - 1)) != 0)
      throw std::invalid_argument("volume.hash_buckets: a power of two, 1 to 67108864");
    if (h.overflow_capacity < 0 || h.overflow_capacity > (1 << 24))
      throw std::invalid_argument("volume.hash_overflow: 0 to 16777216 entries");
    entries_.resize(std::size_t(h.bucket_count) * BlockHashView::kSlots + std::size_t(h.overflow_capacity));
    // A chunk holds up to 512 blocks; surfaces fill a few dozen of a chunk's.
    chunk_buckets_ = std::max(h.bucket_count >> 4, 1);
    chunk_overflow_ = std::max(h.overflow_capacity >> 4, 64);
    chunk_entries_.resize(std::size_t(chunk_buckets_) * BlockHashView::kSlots + std::size_t(chunk_overflow_));
    counters_.resize(1);
    voxels_.resize(std::size_t(h.block_capacity) * kBlockVoxels);
    if (c.store_colors) colors_.resize(std::size_t(h.block_capacity) * kBlockVoxels);
    block_coords_.resize(h.block_capacity);
    listed_.resize(h.block_capacity);
    reset();
  }

  std::string kind() const override { return "hashed"; }
  Box bounds() const override {
    Box b{config_.origin, config_.origin + Vec3{float(config_.dims.x), float(config_.dims.y), float(config_.dims.z)} *
                                               config_.voxel_size_m};
    if (blocks_ > 0) {
      const float side = kBlockSide * config_.voxel_size_m;
      b.min = vmin(b.min, config_.origin + Vec3{float(extent_.lo.x), float(extent_.lo.y), float(extent_.lo.z)} * side);
      b.max = vmax(b.max, config_.origin +
                              Vec3{float(extent_.hi.x + 1), float(extent_.hi.y + 1), float(extent_.hi.z + 1)} * side);
    }
    return b;
  }
  float voxel_size() const override { return config_.voxel_size_m; }
  std::size_t memory_bytes() const override {
    return entries_.bytes() + chunk_entries_.bytes() + counters_.bytes() + voxels_.bytes() + colors_.bytes() +
           block_coords_.bytes() + listed_.bytes();
  }
  VolumeUse use() const override {
    VolumeUse u;
    u.blocks = std::size_t(blocks_);
    u.block_capacity = std::size_t(config_.hash.block_capacity);
    u.overflow_entries = std::size_t(std::min(overflow_used_, config_.hash.overflow_capacity));
    u.overflow_capacity = std::size_t(config_.hash.overflow_capacity);
    u.blocks_refused = blocks_refused_;
    return u;
  }
  const IntegrationParams& params() const override { return config_.integration; }

  void reset() override {
    backend::fill_bytes(entries_.data(), 0xFF, entries_.bytes());  // empty keys, no blocks, no links
    backend::fill_bytes(chunk_entries_.data(), 0xFF, chunk_entries_.bytes());
    chunks_incomplete_ = false;
    counters_.fill_zero();
    voxels_.fill_zero();
    colors_.fill_zero();
    backend::fill_bytes(block_coords_.data(), 0x80, block_coords_.bytes());
    blocks_ = 0;
    overflow_used_ = 0;
    blocks_refused_ = 0;
    extent_ = BlockBounds{Int3{INT_MAX, INT_MAX, INT_MAX}, Int3{INT_MIN, INT_MIN, INT_MIN}};
  }

  void integrate(ImageView<const float> depth, ImageView<const Rgb8> color, const Intrinsics& k,
                 const Rigid3& cam_to_world, ImageView<const Vec3> normals) override;
  void raycast(const Intrinsics& k, const Rigid3& cam_to_world, ImageView<Vec3> vertices, ImageView<Vec3> normals,
               ImageView<Rgb8> colors, ImageView<const float> depth_hint) const override;
  Mesh extract_mesh() const override;
  std::vector<Voxel> read_voxels(const std::vector<Int3>& coords) const override {
    return read_grid_voxels(view(), coords);
  }
  void sample_sdf(const std::vector<Vec3>& points, std::vector<float>& sdf_m,
                  std::vector<uint8_t>& known) const override {
    sample_grid(view(), config_.integration.truncation_m, points, sdf_m, known);
  }
  scene::SceneSdf scene_sdf() const override {
    scene::SceneSdf s;
    s.grid = view();
    s.truncation_m = config_.integration.truncation_m;
    s.present = true;
    return s;
  }

  // Public only because nvcc refuses device lambdas in private member functions.
  void allocate(ImageView<const float> depth, const Intrinsics& k, const Rigid3& cam_to_world,
                ImageView<const Vec3> normals);
  int list_blocks_in_view(const Intrinsics& k, const Rigid3& cam_to_world, float far_m) const;
  int list_stored_blocks() const;

 private:
  VoxelGridView view() const {
    VoxelGridView g{const_cast<Voxel*>(voxels_.data()), const_cast<Rgba8*>(colors_.data()), config_.dims,
                    config_.voxel_size_m, config_.origin};
    g.hash = hash_view();
    return g;
  }
  BlockHashView chunk_view() const {
    BlockHashView h;
    h.entries = const_cast<HashEntry*>(chunk_entries_.data());
    h.overflow_used = &const_cast<Counters*>(counters_.data())->chunk_overflow_used;
    h.bucket_count = chunk_buckets_;
    h.overflow_capacity = chunk_overflow_;
    return h;
  }
  BlockHashView hash_view() const {
    BlockHashView h;
    h.entries = const_cast<HashEntry*>(entries_.data());
    h.overflow_used = &const_cast<Counters*>(counters_.data())->overflow_used;
    h.bucket_count = config_.hash.bucket_count;
    h.overflow_capacity = config_.hash.overflow_capacity;
    h.single_bucket = config_.hash.single_bucket;
    return h;
  }

  VolumeConfig config_;
  DeviceBuffer<HashEntry> entries_;
  DeviceBuffer<HashEntry> chunk_entries_;  // the chunks with a stored block
  int chunk_buckets_ = 1, chunk_overflow_ = 0;
  bool chunks_incomplete_ = false;
  DeviceBuffer<Counters> counters_;
  DeviceBuffer<Voxel> voxels_;
  DeviceBuffer<Rgba8> colors_;
  DeviceBuffer<Int3> block_coords_;   // of each pool slot (kUnusedSlot: none)
  mutable DeviceBuffer<int> listed_;  // scratch: the pool slots a pass visits
  // Host copies of the counters after each frame.
  int blocks_ = 0, overflow_used_ = 0;
  std::size_t blocks_refused_ = 0;
  BlockBounds extent_{};  // of the stored blocks, in block coordinates
  McTables mc_tables_;
};

// Every pixel's band, from mu in front of its depth to mu behind it (where a
// voxel's update leaves the free-space value, and the deepest one it
// updates), is walked block by block and each block it crosses inserted.
// With perpendicular distances, a surface seen at incidence theta keeps
// values below +1 up to mu / cos(theta) in front along the ray, so the band
// reaches that far in front (at most four bands).
void HashedTsdfVolume::allocate(ImageView<const float> depth, const Intrinsics& k, const Rigid3& cam_to_world,
                                ImageView<const Vec3> normals) {
  const FrameObservation frame = frame_observation(config_.integration, depth, {}, k, normals);
  const BlockHashView hash = hash_view();
  Counters* counters = counters_.data();
  const BlockClaim claim{&counters->blocks_taken,
                         &counters->blocks_refused,
                         block_coords_.data(),
                         config_.hash.block_capacity,
                         chunk_view(),
                         &counters->chunks_incomplete};
  const float block_m = kBlockSide * config_.voxel_size_m;
  const Vec3 origin = config_.origin;
  const Rigid3 T = cam_to_world;
  const bool widen = frame.perpendicular && normals.data != nullptr;
  // Blocks a band can cross: its length in blocks, plus the ones a diagonal
  // passes through, on each axis.
  const int max_blocks = 3 * (int(std::ceil(5.0f * frame.mu / block_m)) + 2);
  parallel_for_2d("hash_allocate", depth.width, depth.height, [=] ARSIM_DEVICE_LAMBDA(int u, int v) {
    const float d = depth(u, v);
    if (!(d >= frame.near_m && d <= frame.far_depth_m)) return;
    float front = frame.mu;
    if (widen) {
      const Vec3 n = normals(u, v);
      if (is_valid(n)) {
        const Vec3 ray = k.unproject(float(u), float(v), 1.0f);
        const float along = fabsf(dot(n, ray));  // ray_len * cos(incidence), as the update scales by
        front = frame.mu / fmaxf(along, 0.25f);
      }
    }
    const float z0 = fmaxf(d - front, frame.near_m), z1 = d + frame.mu;
    const Vec3 a = (T * k.unproject(float(u), float(v), z0) - origin) / block_m;
    const Vec3 b = (T * k.unproject(float(u), float(v), z1) - origin) / block_m;
    blocks_on_segment(a, b, max_blocks, [&](Int3 block) {
      if (block.x <= -kBlockCoordLimit || block.y <= -kBlockCoordLimit || block.z <= -kBlockCoordLimit ||
          block.x >= kBlockCoordLimit - 1 || block.y >= kBlockCoordLimit - 1 || block.z >= kBlockCoordLimit - 1)
        return;
      HashEntry* entry = hash.insert(block);
      if (!entry) {
        atomic_add(claim.blocks_refused, 1);
        return;
      }
      claim(entry, block);
    });
  });
}

// The stored blocks a frame can update: those whose bounding sphere meets
// the frustum between the near plane and far_m. Every voxel the frame
// changes lies in one of them; the update of each voxel decides the rest.
int HashedTsdfVolume::list_blocks_in_view(const Intrinsics& k, const Rigid3& cam_to_world, float far_m) const {
  const Int3* coords = block_coords_.data();
  const Rigid3 world_to_cam = inverse(cam_to_world);
  const float vs = config_.voxel_size_m, radius = 0.5f * std::sqrt(3.0f) * kBlockSide * vs;
  const Vec3 origin = config_.origin;
  const float near = std::max(config_.integration.min_depth_m, 1e-3f);
  // The four side planes through the camera centre, inward normals.
  Vec3 planes[4] = {normalized(Vec3{k.fx, 0, k.cx + 0.5f}), normalized(Vec3{-k.fx, 0, float(k.width) - 0.5f - k.cx}),
                    normalized(Vec3{0, k.fy, k.cy + 0.5f}), normalized(Vec3{0, -k.fy, float(k.height) - 0.5f - k.cy})};
  const Vec3 left = planes[0], right = planes[1], top = planes[2], bottom = planes[3];
  return select_indices(
      "hash_blocks_in_view", std::min(blocks_, config_.hash.block_capacity),
      [=] ARSIM_DEVICE_LAMBDA(int slot) {
        const Int3 c = coords[slot];
        if (c.x == kUnusedSlot) return false;
        const float half = 0.5f * kBlockSide;
        const Vec3 centre = origin + Vec3{(c.x * kBlockSide + half) * vs, (c.y * kBlockSide + half) * vs,
                                          (c.z * kBlockSide + half) * vs};
        const Vec3 p = world_to_cam * centre;
        if (p.z + radius < near || p.z - radius > far_m) return false;
        return dot(left, p) >= -radius && dot(right, p) >= -radius && dot(top, p) >= -radius &&
               dot(bottom, p) >= -radius;
      },
      listed_.data());
}

int HashedTsdfVolume::list_stored_blocks() const {
  const Int3* coords = block_coords_.data();
  return select_indices(
      "hash_stored_blocks", std::min(blocks_, config_.hash.block_capacity),
      [=] ARSIM_DEVICE_LAMBDA(int slot) { return coords[slot].x != kUnusedSlot; }, listed_.data());
}

void HashedTsdfVolume::integrate(ImageView<const float> depth, ImageView<const Rgb8> color, const Intrinsics& k,
                                 const Rigid3& cam_to_world, ImageView<const Vec3> normals) {
  const float far_depth = config_.integration.max_depth_m;
  const float deepest = transform_reduce(
      "depth_max", depth.size(), [=] ARSIM_DEVICE_LAMBDA(int i) { return depth[i] <= far_depth ? depth[i] : 0.0f; },
      0.0f, DepthMax());
  if (!(deepest > 0.0f)) return;  // nothing measured within range

  const int before = blocks_;
  allocate(depth, k, cam_to_world, normals);
  Counters c{};
  backend::copy_to_host(&c, counters_.data(), sizeof c);
  blocks_ = std::min(c.blocks_taken, config_.hash.block_capacity);
  overflow_used_ = c.overflow_used;
  chunks_incomplete_ = c.chunks_incomplete != 0;
  if (c.blocks_refused > 0) {
    blocks_refused_ += std::size_t(c.blocks_refused);
    const int zero = 0;
    backend::copy_to_device(&counters_.data()->blocks_refused, &zero, sizeof zero);
  }
  if (blocks_ > before) {
    const Int3* coords = block_coords_.data();
    const BlockBounds none{Int3{INT_MAX, INT_MAX, INT_MAX}, Int3{INT_MIN, INT_MIN, INT_MIN}};
    const BlockBounds added = transform_reduce(
        "hash_extent", blocks_ - before,
        [=] ARSIM_DEVICE_LAMBDA(int i) {
          return BlockBounds{coords[before + i], coords[before + i]};
        },
        none, BlockBoundsUnion());
    extent_ = BlockBoundsUnion()(extent_, added);
  }

  const int listed = list_blocks_in_view(k, cam_to_world, deepest + config_.integration.truncation_m);
  const VoxelGridView g = view();
  const Rigid3 world_to_cam = inverse(cam_to_world);
  const FrameObservation frame = frame_observation(config_.integration, depth, color, k, normals);
  const bool has_color = color.data != nullptr && config_.store_colors;
  const int* slots = listed_.data();
  const Int3* coords = block_coords_.data();
  // One thread a voxel, a block's voxels side by side.
  parallel_for("hash_integrate", listed * kBlockVoxels, [=] ARSIM_DEVICE_LAMBDA(int i) {
    const int slot = slots[i / kBlockVoxels], v = i % kBlockVoxels;
    const Int3 b = coords[slot];
    const int x = (b.x << kBlockShift) + (v & (kBlockSide - 1));
    const int y = (b.y << kBlockShift) + ((v >> kBlockShift) & (kBlockSide - 1));
    const int z = (b.z << kBlockShift) + (v >> (2 * kBlockShift));
    const Vec3 p = world_to_cam * g.center(x, y, z);
    const long long idx = static_cast<long long>(slot) * kBlockVoxels + v;
    const Voxel old = g.voxels[idx];
    Voxel fused = old;
    bool entered_band;
    if (!frame.fuse(p, fused, has_color ? g.colors + idx : nullptr, entered_band)) return;
    if (fused.tsdf != old.tsdf || fused.weight != old.weight) g.voxels[idx] = fused;
  });
}

void HashedTsdfVolume::raycast(const Intrinsics& k, const Rigid3& cam_to_world, ImageView<Vec3> vertices,
                               ImageView<Vec3> normals, ImageView<Rgb8> colors,
                               ImageView<const float> depth_hint) const {
  const VoxelGridView g = view();
  const float mu = config_.integration.truncation_m;
  const float near = config_.integration.min_depth_m, far = config_.integration.max_depth_m;
  const Rigid3 T = cam_to_world;
  const bool want_color = colors.data != nullptr && config_.store_colors;
  const bool have_hint = depth_hint.data != nullptr;
  const UnstoredBlocks skip{g, chunk_view(), !chunks_incomplete_};
  parallel_for_2d("hash_raycast", vertices.width, vertices.height, [=] ARSIM_DEVICE_LAMBDA(int x, int y) {
    vertices(x, y) = invalid_vec3();
    normals(x, y) = invalid_vec3();
    if (want_color) colors(x, y) = Rgb8{0, 0, 0};
    const Vec3 ray_cam = k.unproject(float(x), float(y), 1.0f);
    const float ray_len = norm(ray_cam);  // metres of ray per metre of depth
    const Vec3 dir = rotate(T, ray_cam / ray_len);
    const float t0 = near * ray_len, t1 = far * ray_len;
    float start = t0;
    if (have_hint) {
      const float d = depth_hint(x, y);
      if (d > 0.0f) start = fmaxf(t0, (d - 2.0f * mu) * ray_len);
    }
    RayHit hit;
    if (!cast_ray(g, skip, T.t, dir, t0, t1, start, mu, want_color, hit)) return;
    vertices(x, y) = hit.vertex;
    normals(x, y) = hit.normal;
    if (want_color) colors(x, y) = hit.color;
  });
}

Mesh HashedTsdfVolume::extract_mesh() const {
  const int stored = list_stored_blocks();
  DeviceBuffer<Int3> origins(std::max(stored, 1));
  Int3* origin = origins.data();
  const int* slots = listed_.data();
  const Int3* coords = block_coords_.data();
  parallel_for("mc_block_origins", stored, [=] ARSIM_DEVICE_LAMBDA(int i) {
    const Int3 b = coords[slots[i]];
    origin[i] = Int3{b.x << kBlockShift, b.y << kBlockShift, b.z << kBlockShift};
  });
  return march_blocks(view(), origins.data(), stored, Int3{INT_MAX, INT_MAX, INT_MAX}, mc_tables_);
}

}  // namespace

std::size_t blocks_for_one_frame(const VolumeConfig& c, const Intrinsics& k) {
  const double block = double(kBlockSide) * c.voxel_size_m, far = c.integration.max_depth_m;
  const double across = std::ceil(k.width * far / k.fx / block) + 1,
               down = std::ceil(k.height * far / k.fy / block) + 1;
  const double deep = std::ceil(2.0 * c.integration.truncation_m / block) + 1;
  return std::size_t(across * down * deep);
}

std::unique_ptr<TsdfVolume> make_hashed_volume(const VolumeConfig& config) {
  return std::make_unique<HashedTsdfVolume>(config);
}

}  // namespace arsim::fusion
