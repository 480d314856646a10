#pragma once
#include <memory>
#include <string>

#include "source/source.h"

namespace arsim::source {

// "synthetic:NAME": a built-in scene rendered with the Kinect noise model along
// its known camera path (exact ground truth).
std::unique_ptr<RgbdSource> open_synthetic(const std::string& name, const SourceOptions& options);

}  // namespace arsim::source
