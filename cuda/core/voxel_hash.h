#pragma once
// The spatial hash of a sparse TSDF (Niessner et al. 2013; InfiniTAM's
// design): the volume is stored as 8^3-voxel blocks in a preallocated pool,
// found from their block coordinates through a table of buckets, each a few
// slots and then a list of overflow entries. Fusion inserts the blocks each
// frame's truncation band crosses (fusion/hashed_volume.cu) and every reader
// of the TSDF (core/voxel_grid.h, physics among them) finds them here.
//
// Insertion is lock-free and may race with itself: many depth rays cross one
// block in the same launch. A slot is taken by a compare-and-swap of its key,
// so exactly one thread creates an entry and the rest find it; an overflow
// entry is written whole and then linked to the end of its bucket's list by a
// compare-and-swap of the last link, and a thread that loses that race walks
// on and finds the winner's entry if it holds the same key. Entries are never
// removed, so a free slot ends a bucket's search.
#include <cstdint>

#include "core/atomic.h"
#include "core/hd.h"
#include "core/math.h"

namespace arsim {

constexpr int kBlockShift = 3;
constexpr int kBlockSide = 1 << kBlockShift;  // voxels along a block's edge
constexpr int kBlockVoxels = kBlockSide * kBlockSide * kBlockSide;

// Voxel coordinates stay within +-2^19 of the volume's origin (2.6 km at
// 5 mm): block coordinates then fit 17 bits an axis, and a voxel's
// coordinates 20 bits an axis, in the 64-bit keys below.
constexpr int kVoxelCoordLimit = 1 << 19;
constexpr int kBlockCoordLimit = kVoxelCoordLimit >> kBlockShift;

// A block's key: its coordinates offset to be non-negative, z highest.
ARSIM_HD inline long long block_key(Int3 block) {
  constexpr long long offset = kBlockCoordLimit;
  return ((static_cast<long long>(block.z) + offset) << 34) | ((static_cast<long long>(block.y) + offset) << 17) |
         (static_cast<long long>(block.x) + offset);
}

// The block holding a voxel, and the voxel's place in it (x fastest).
ARSIM_HD inline Int3 block_of_voxel(int x, int y, int z) {
  return Int3{x >> kBlockShift, y >> kBlockShift, z >> kBlockShift};  // arithmetic shifts floor
}
ARSIM_HD inline int index_in_block(int x, int y, int z) {
  constexpr int m = kBlockSide - 1;
  return (x & m) + kBlockSide * ((y & m) + kBlockSide * (z & m));
}

struct HashEntry {
  long long key;  // kEmptyKey: a free slot
  int block;      // its voxels' place in the pool, or one of the states below
  int next;       // in a bucket's last slot and the overflow entries: the next overflow entry (-1: none)
};

constexpr long long kEmptyKey = -1;
constexpr int kNoBlock = -1;      // a known key without storage (the pool was full when it was seen)
constexpr int kClaiming = -2;     // a thread is taking storage for it

struct BlockHashView {
  static constexpr int kSlots = 4;  // per bucket, before its overflow list

  HashEntry* entries = nullptr;  // bucket_count * kSlots, then overflow_capacity overflow entries
  int* overflow_used = nullptr;  // overflow entries handed out
  int bucket_count = 0;
  int overflow_capacity = 0;
  // Every block into bucket 0: the table then holds everything in one
  // bucket's slots and overflow list (for tests of its collision handling).
  bool single_bucket = false;

  // bucket_count is a power of two: the hash's low bits pick the bucket
  // (a mask, where a modulo would be an integer division a lookup).
  ARSIM_HD int bucket_of(Int3 b) const {
    if (single_bucket) return 0;
    const unsigned h = (unsigned(b.x) * 73856093u) ^ (unsigned(b.y) * 19349669u) ^ (unsigned(b.z) * 83492791u);
    return int(h & unsigned(bucket_count - 1));
  }
  ARSIM_HD HashEntry* overflow() const { return entries + std::size_t(bucket_count) * kSlots; }

  // The entry of block b, or null where the table has none.
  ARSIM_HD const HashEntry* find_entry(Int3 b) const {
    const long long key = block_key(b);
    const HashEntry* bucket = entries + std::size_t(bucket_of(b)) * kSlots;
    for (int s = 0; s < kSlots; ++s) {
      if (bucket[s].key == key) return bucket + s;
      // Slots fill in order and are never emptied: a free one ends the search.
      if (bucket[s].key == kEmptyKey) return nullptr;
    }
    const HashEntry* list = overflow();
    for (int i = bucket[kSlots - 1].next; i >= 0; i = list[i].next)
      if (list[i].key == key) return list + i;
    return nullptr;
  }

  // Where block b's voxels are in the pool; negative (kNoBlock, kClaiming)
  // where they are not there.
  ARSIM_HD int find(Int3 b) const {
    const HashEntry* e = find_entry(b);
    return e ? e->block : kNoBlock;
  }

  // The entry of block b, inserted if the table has none (its block then
  // kNoBlock); null only when the overflow list is full. Safe against other
  // threads inserting the same or other blocks in the same launch.
  ARSIM_HD HashEntry* insert(Int3 b) const {
    const long long key = block_key(b);
    HashEntry* bucket = entries + std::size_t(bucket_of(b)) * kSlots;
    for (int s = 0; s < kSlots; ++s) {
      long long seen = atomic_load(&bucket[s].key);
      if (seen == kEmptyKey) seen = atomic_cas(&bucket[s].key, kEmptyKey, key);
      if (seen == kEmptyKey || seen == key) return bucket + s;  // taken by this thread, or found
    }
    HashEntry* list = overflow();
    int* link = &bucket[kSlots - 1].next;
    int mine = -1;  // an overflow entry this thread wrote, not yet linked
    for (;;) {
      int next = atomic_load(link);
      if (next < 0) {
        if (mine < 0) {
          if (atomic_load(overflow_used) >= overflow_capacity) return nullptr;
          mine = atomic_fetch_add(overflow_used, 1);
          if (mine >= overflow_capacity) return nullptr;
          list[mine].block = kNoBlock;
          list[mine].next = -1;
          list[mine].key = key;
          store_fence();
        }
        next = atomic_cas(link, -1, mine);
        if (next < 0) return list + mine;
      }
      // Another entry is linked here: ours if it holds our key (then the
      // entry this thread wrote stays unlinked, never found), else walk on.
      if (atomic_load(&list[next].key) == key) return list + next;
      link = &list[next].next;
    }
  }
};

}  // namespace arsim
