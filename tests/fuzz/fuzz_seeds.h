#pragma once
// What every fuzz target's LLVMFuzzerInitialize does first: with
// ARSIM_FUZZ_WRITE_SEEDS=DIR in the environment, write the target's seed
// inputs (valid ones of each kind) into DIR and exit instead of fuzzing.
#include <cstdlib>
#include <string>

namespace arsim::fuzz {

inline void write_seeds_if_asked(void (*write_seeds)(const std::string& dir)) {
  if (const char* dir = std::getenv("ARSIM_FUZZ_WRITE_SEEDS")) {
    write_seeds(dir);
    std::exit(0);
  }
}

}  // namespace arsim::fuzz
