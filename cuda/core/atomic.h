#pragma once
// Atomic sums for kernels that scatter into shared accumulators (counters,
// a cloth triangle's force on its corners, the particles' push back on a
// ball), and an atomic maximum of non-negative floats (the fastest particle
// of each object). CUDA has them in hardware; on the OpenMP backend the
// compiler's builtins give the same result without a lock.
#include <cmath>
#include <cstdint>
#include <cstring>

#include "core/hd.h"
#include "core/math.h"

namespace arsim {

ARSIM_HD inline void atomic_add(int* address, int value) {
#if defined(__CUDA_ARCH__)
  atomicAdd(address, value);
#else
  __atomic_fetch_add(address, value, __ATOMIC_RELAXED);
#endif
}

// The value before the add: a slot taken from a shared counter.
ARSIM_HD inline int atomic_fetch_add(int* address, int value) {
#if defined(__CUDA_ARCH__)
  return atomicAdd(address, value);
#else
  return __atomic_fetch_add(address, value, __ATOMIC_RELAXED);
#endif
}

// Compare-and-swap: stores desired where *address equals expected; returns
// what *address held before (expected when the swap happened). The voxel
// hash inserts its keys with these, so that threads racing for one slot
// agree on who took it.
ARSIM_HD inline int atomic_cas(int* address, int expected, int desired) {
#if defined(__CUDA_ARCH__)
  return atomicCAS(address, expected, desired);
#else
  __atomic_compare_exchange_n(address, &expected, desired, false, __ATOMIC_ACQ_REL, __ATOMIC_ACQUIRE);
  return expected;
#endif
}

ARSIM_HD inline long long atomic_cas(long long* address, long long expected, long long desired) {
#if defined(__CUDA_ARCH__)
  return static_cast<long long>(atomicCAS(reinterpret_cast<unsigned long long*>(address),
                                          static_cast<unsigned long long>(expected),
                                          static_cast<unsigned long long>(desired)));
#else
  __atomic_compare_exchange_n(address, &expected, desired, false, __ATOMIC_ACQ_REL, __ATOMIC_ACQUIRE);
  return expected;
#endif
}

// Orders this thread's earlier stores before its later ones as other
// threads see them: an entry is written whole before a link publishes it.
ARSIM_HD inline void store_fence() {
#if defined(__CUDA_ARCH__)
  __threadfence();
#else
  __atomic_thread_fence(__ATOMIC_RELEASE);
#endif
}

// A read of a word other threads may be storing to in the same launch.
template <class T>
ARSIM_HD inline T atomic_load(const T* address) {
#if defined(__CUDA_ARCH__)
  return *static_cast<const volatile T*>(address);
#else
  return __atomic_load_n(address, __ATOMIC_ACQUIRE);
#endif
}

template <class T>
ARSIM_HD inline void atomic_store(T* address, T value) {
#if defined(__CUDA_ARCH__)
  *static_cast<volatile T*>(address) = value;
#else
  __atomic_store_n(address, value, __ATOMIC_RELEASE);
#endif
}

// A vector summed in fixed point, in units of 2^-40 (about 1e-12 of a metre
// or a newton). Float atomics round in the order the threads arrive, which
// differs from run to run, so a frame run twice would not give the same
// state; integer addition does not depend on the order, so the sum is the
// same to the bit however the threads are scheduled. A sum holds up to 2^23
// (8e6) in magnitude, far beyond a force on a cloth vertex or a ball's push
// in metres; a term beyond kFixedLimit is clamped there, so that its
// conversion cannot overflow.
struct FixedVec3 {
  long long x, y, z;
};

constexpr float kFixedUnitsPerOne = 1099511627776.0f;  // 2^40
constexpr float kFixedLimit = 4194304.0f;              // 2^22

ARSIM_HD inline long long to_fixed(float value) {
  // Clamped by comparisons, which also send NaN to the low end (as fixed16.h).
  float clamped = value > -kFixedLimit ? value : -kFixedLimit;
  clamped = clamped < kFixedLimit ? clamped : kFixedLimit;
  const float scaled = clamped * kFixedUnitsPerOne;
#if defined(__CUDA_ARCH__)
  return __float2ll_rn(scaled);
#else
  return std::llrint(scaled);
#endif
}

ARSIM_HD inline void atomic_add(long long* address, long long value) {
#if defined(__CUDA_ARCH__)
  // Two's complement: an unsigned add is the signed sum.
  atomicAdd(reinterpret_cast<unsigned long long*>(address), static_cast<unsigned long long>(value));
#else
  __atomic_fetch_add(address, value, __ATOMIC_RELAXED);
#endif
}

ARSIM_HD inline void atomic_add(FixedVec3* address, Vec3 value) {
  atomic_add(&address->x, to_fixed(value.x));
  atomic_add(&address->y, to_fixed(value.y));
  atomic_add(&address->z, to_fixed(value.z));
}

ARSIM_HD inline bool is_zero(const FixedVec3& sum) { return (sum.x | sum.y | sum.z) == 0; }

ARSIM_HD inline Vec3 to_vec3(const FixedVec3& sum) {
  constexpr float kOnePerUnit = 1.0f / kFixedUnitsPerOne;
  return Vec3{float(sum.x) * kOnePerUnit, float(sum.y) * kOnePerUnit, float(sum.z) * kOnePerUnit};
}

// Atomic max of a non-negative float through its bit pattern (the order of
// non-negative IEEE floats is the order of their bits as integers).
ARSIM_HD inline void atomic_max_nonneg(int* address, float value) {
  int bits;
  memcpy(&bits, &value, sizeof bits);
#if defined(__CUDA_ARCH__)
  // Most particles of a large object are slower than the maximum found so
  // far: a plain read first spares their atomic on one shared word, where a
  // large fluid's atomics would otherwise serialise. A stale read only costs
  // the atomic; the maximum only grows, so none is missed.
  if (bits <= *static_cast<volatile int*>(address)) return;
  atomicMax(address, bits);
#else
  int cur = __atomic_load_n(address, __ATOMIC_RELAXED);
  while (bits > cur && !__atomic_compare_exchange_n(address, &cur, bits, true, __ATOMIC_RELAXED, __ATOMIC_RELAXED)) {
  }
#endif
}

}  // namespace arsim
