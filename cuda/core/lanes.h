#pragma once
// The lanes of a group: the threads that share one item's loops (a rigid
// body's sums over its particles). Per-item math is written once against
// this interface: SerialLanes runs a loop in order on one thread (the CPU
// backend, host code and the tests), BlockLanes spreads it over a GPU thread
// block and combines the lanes' partial results in shared memory.
//
// Every lane of a group runs the same item code and reaches the same calls:
// an item's early return must depend only on what the whole group sees (the
// item's own data, or a reduce's result), never on a lane's share.
//
// ItemLanes is the small sibling: a GPU warp an item (a particle's scan of
// the 27 cells around it, a cell a lane) where the items are too few to fill
// the card one thread each, else the item's thread alone.
#include <cstring>

#include "core/hd.h"

namespace arsim {

// An associative combination for reduce().
struct SumOp {
  template <class T>
  ARSIM_HD T operator()(const T& a, const T& b) const {
    return a + b;
  }
};

// The lanes of a GPU warp: the most an item's lanes can be.
constexpr int kWarpLanes = 32;

// One lane: each loop in order, exactly as a plain loop would run it.
struct SerialLanes {
  ARSIM_HD bool leader() const { return true; }
  template <class F>
  ARSIM_HD void for_each(int first, int count, F f) const {
    for (int i = first; i < first + count; ++i) f(i);
  }
  // op over term(i) for i in [first, first + count), from identity (an
  // identity of op: each lane starts from it).
  template <class T, class Term, class Op>
  ARSIM_HD T reduce(int first, int count, T identity, Term term, Op op) const {
    T result = identity;
    for (int i = first; i < first + count; ++i) result = op(result, term(i));
    return result;
  }
  template <class T, class Term>
  ARSIM_HD T sum(int first, int count, Term term) const {
    return reduce(first, count, T{}, term, SumOp{});
  }
  // The lanes' shares combined (one lane: its own).
  template <class T, class Op>
  ARSIM_HD T combine(const T& share, Op) const {
    return share;
  }
  // Whether the item's loops run on its thread alone, in order.
  ARSIM_HD bool alone() const { return true; }
  // Every lane's writes so far seen by every lane (one lane: its own).
  ARSIM_HD void sync() const {}
};

#if defined(ARSIM_BACKEND_CUDA)
// An item's lanes: a group of `width` consecutive lanes of one warp (a
// power of two, up to the whole warp), or the item's thread alone (width 1).
// The lanes combine their shares by exchanging them in registers, among the
// group alone (the warp's other groups, other items, may have left);
// op is commutative (its terms are sums), so every lane ends with the same
// bits.
struct ItemLanes {
  int lane = 0, width = 1;

  ARSIM_HD bool leader() const { return lane == 0; }
  ARSIM_HD bool alone() const { return width == 1; }
  template <class F>
  ARSIM_HD void for_each(int first, int count, F f) const {
    for (int i = first + lane; i < first + count; i += width) f(i);
  }
  template <class T, class Op>
  ARSIM_HD T combine(const T& share, Op op) const {
#if defined(__CUDA_ARCH__)
    static_assert(sizeof(T) % sizeof(int) == 0, "ItemLanes::combine: a value of whole words");
    constexpr int kWords = int(sizeof(T) / sizeof(int));
    T result = share;
    if (width == 1) return result;
    const unsigned first_lane = (threadIdx.x % kWarpLanes) - unsigned(lane);
    const unsigned group = width == kWarpLanes ? 0xffffffffu : ((1u << width) - 1u) << first_lane;
    for (int mask = width / 2; mask > 0; mask /= 2) {
      int words[kWords];
      std::memcpy(words, &result, sizeof(T));
      for (int w = 0; w < kWords; ++w) words[w] = __shfl_xor_sync(group, words[w], mask, width);
      T other;
      std::memcpy(&other, words, sizeof(T));
      result = op(result, other);
    }
    return result;
#else
    (void)op;
    return share;
#endif
  }
};

constexpr int kGroupLanes = 128;        // threads of a group's block
constexpr int kGroupScratchBytes = 80;  // the largest value a group reduces
constexpr int kGroupWarps = kGroupLanes / kWarpLanes;

struct BlockLanes {
  unsigned char* scratch;  // kGroupScratchBytes a warp of the block's shared memory

  ARSIM_HD bool leader() const {
#if defined(__CUDA_ARCH__)
    return threadIdx.x == 0;
#else
    return true;
#endif
  }
  template <class F>
  ARSIM_HD void for_each(int first, int count, F f) const {
#if defined(__CUDA_ARCH__)
    for (int i = first + int(threadIdx.x); i < first + count; i += int(blockDim.x)) f(i);
#else
    SerialLanes{}.for_each(first, count, f);
#endif
  }
  // Each lane combines its share (i = first + lane, then every blockDim.x),
  // each warp its lanes' shares in registers (ItemLanes::combine), then
  // every lane the warps' results from shared memory in warp order: two
  // barriers a reduce, where combining pairwise in shared memory took one a
  // level, eight for a block of 128. Every lane gets the result.
  template <class T, class Term, class Op>
  ARSIM_HD T reduce(int first, int count, T identity, Term term, Op op) const {
#if defined(__CUDA_ARCH__)
    static_assert(sizeof(T) <= kGroupScratchBytes, "BlockLanes::reduce: a value larger than the scratch holds");
    T share = identity;
    for (int i = first + int(threadIdx.x); i < first + count; i += int(blockDim.x)) share = op(share, term(i));
    const int lane = int(threadIdx.x);
    share = ItemLanes{lane % kWarpLanes, kWarpLanes}.combine(share, op);
    T* slots = reinterpret_cast<T*>(scratch);
    if (lane % kWarpLanes == 0) slots[lane / kWarpLanes] = share;
    __syncthreads();
    T result = slots[0];
    for (int warp = 1; warp < kGroupWarps; ++warp) result = op(result, slots[warp]);
    __syncthreads();  // the scratch is free for the next reduce
    return result;
#else
    return SerialLanes{}.reduce(first, count, identity, term, op);
#endif
  }
  template <class T, class Term>
  ARSIM_HD T sum(int first, int count, Term term) const {
    return reduce(first, count, T{}, term, SumOp{});
  }
  ARSIM_HD void sync() const {
#if defined(__CUDA_ARCH__)
    __syncthreads();
#endif
  }
};
using GroupLanes = BlockLanes;
#else
using GroupLanes = SerialLanes;
using ItemLanes = SerialLanes;
#endif

}  // namespace arsim
