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
#include "core/hd.h"

namespace arsim {

// An associative combination for reduce().
struct SumOp {
  template <class T>
  ARSIM_HD T operator()(const T& a, const T& b) const {
    return a + b;
  }
};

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
};

#if defined(ARSIM_BACKEND_CUDA)
constexpr int kGroupLanes = 128;        // threads of a group's block
constexpr int kGroupScratchBytes = 80;  // the largest value a group reduces

struct BlockLanes {
  unsigned char* scratch;  // kGroupLanes * kGroupScratchBytes bytes of the block's shared memory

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
  // then the lanes' results combine pairwise in shared memory; every lane
  // gets the result.
  template <class T, class Term, class Op>
  ARSIM_HD T reduce(int first, int count, T identity, Term term, Op op) const {
#if defined(__CUDA_ARCH__)
    static_assert(sizeof(T) <= kGroupScratchBytes, "BlockLanes::reduce: a value larger than the scratch holds");
    T share = identity;
    for (int i = first + int(threadIdx.x); i < first + count; i += int(blockDim.x)) share = op(share, term(i));
    T* slots = reinterpret_cast<T*>(scratch);
    const int lane = int(threadIdx.x);
    slots[lane] = share;
    __syncthreads();
    for (int stride = int(blockDim.x) / 2; stride > 0; stride /= 2) {
      if (lane < stride) slots[lane] = op(slots[lane], slots[lane + stride]);
      __syncthreads();
    }
    const T result = slots[0];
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
};
using GroupLanes = BlockLanes;
#else
using GroupLanes = SerialLanes;
#endif

}  // namespace arsim
