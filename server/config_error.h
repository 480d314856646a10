#pragma once
// The one error a bad configuration or scene file gives: its message names
// the key and what is wrong with it ("volume.voxel_size_m: must be > 0").
#include <stdexcept>

namespace arsim {

struct ConfigError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

}  // namespace arsim
