#pragma once
// Atomic float addition for kernels that scatter into shared accumulators
// (constraint corrections of cloth edges, triangle forces). CUDA has it in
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

}  // namespace arsim
