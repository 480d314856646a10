#include "process.h"

#include <malloc.h>
#include <unistd.h>

#include <fstream>

namespace arsim {

std::size_t resident_bytes() {
  std::ifstream statm("/proc/self/statm");
  std::size_t pages_total = 0, pages_resident = 0;
  if (!(statm >> pages_total >> pages_resident)) return 0;
  return pages_resident * std::size_t(sysconf(_SC_PAGESIZE));
}

void bound_heap_growth() {
  // glibc's own starting value; setting it turns the adjustment off.
  mallopt(M_MMAP_THRESHOLD, 128 * 1024);
}

}  // namespace arsim
