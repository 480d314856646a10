#pragma once
// Atomic float addition for kernels that scatter into shared accumulators
// (constraint corrections of cloth edges, triangle forces), and an atomic
// maximum of non-negative floats (the fastest particle of each object). CUDA has it in
// hardware; on the OpenMP backend a compare-and-swap loop on the bit pattern
// gives the same result without a lock.
#include <cstdint>
#include <cstring>

#include "core/hd.h"
#include "core/math.h"

namespace arsim {

ARSIM_HD inline void atomic_add(float* address, float value) {
#if defined(__CUDA_ARCH__)
  atomicAdd(address, value);
#else
  uint32_t* bits = reinterpret_cast<uint32_t*>(address);
  uint32_t expected = __atomic_load_n(bits, __ATOMIC_RELAXED);
  for (;;) {
    float current;
    std::memcpy(&current, &expected, sizeof current);
    const float next = current + value;
    uint32_t desired;
    std::memcpy(&desired, &next, sizeof desired);
    if (__atomic_compare_exchange_n(bits, &expected, desired, true, __ATOMIC_RELAXED, __ATOMIC_RELAXED)) return;
  }
#endif
}

ARSIM_HD inline void atomic_add(int* address, int value) {
#if defined(__CUDA_ARCH__)
  atomicAdd(address, value);
#else
  __atomic_fetch_add(address, value, __ATOMIC_RELAXED);
#endif
}

ARSIM_HD inline void atomic_add(Vec3* address, Vec3 value) {
  atomic_add(&address->x, value.x);
  atomic_add(&address->y, value.y);
  atomic_add(&address->z, value.z);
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
