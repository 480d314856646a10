#pragma once
// Helpers shared by the file-backed sources (TUM, 7-Scenes).
#include <string>
#include <vector>

#include "core/math.h"
#include "media/image_io.h"

namespace arsim::source {

// Joins a directory and a relative file name.
std::string join_path(const std::string& dir, const std::string& name);
bool is_directory(const std::string& path);
bool is_file(const std::string& path);

// Decodes a 16-bit depth PNG into metres; returns "" or why it is unusable.
std::string load_depth_png(const std::string& path, int width, int height, double units_per_metre,
                           const std::vector<uint16_t>& invalid_values, std::vector<float>& out);

// Decodes an 8-bit RGB image of the given size (resampled by nearest
// neighbour if its size differs); returns "" or why it is unusable.
std::string load_color(const std::string& path, int width, int height, std::vector<Rgb8>& out);

}  // namespace arsim::source
