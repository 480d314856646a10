#pragma once
// The server's process: its memory as the OS sees it, and the allocator
// setting a long run needs.
#include <cstddef>

namespace arsim {

// The process's resident set (Linux: /proc/self/statm), 0 where unreadable.
std::size_t resident_bytes();

// Fixes glibc's threshold above which a block is mapped on its own (and
// unmapped when freed). Left dynamic, glibc raises it to the largest block
// freed so far; the frame loop's blocks of hundreds of KB (messages, encoded
// chunks, copies of timing samples) then come from the heaps, freed in an
// order that leaves them fragmented, and a session's resident set grows for
// as long as it runs.
void bound_heap_growth();

}  // namespace arsim
