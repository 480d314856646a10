#pragma once
// Loads from arrays that no thread writes while the kernel reading them
// runs (a pass's neighbours' positions and phases, the grid's table). On the
// GPU they go through the read-only data path (ld.global.nc), which also
// tells the compiler that the kernel's stores do not change them: a scan
// that stores as it goes (a neighbour list written while its candidates are
// read) may then issue the next candidates' loads before this one's store,
// where a store through an int* might otherwise have changed what a
// uint32_t* reads next.
#include <cstdint>

#include "core/hd.h"
#include "core/math.h"

namespace arsim {

// T: a type __ldg loads (float, int, uint32_t, ...).
template <class T>
ARSIM_HD inline T read_only(const T* p) {
#if defined(__CUDA_ARCH__)
  return __ldg(p);
#else
  return *p;
#endif
}
ARSIM_HD inline Vec3 read_only(const Vec3* p) { return Vec3{read_only(&p->x), read_only(&p->y), read_only(&p->z)}; }

}  // namespace arsim
