#include "source/file_source_util.h"

#include <sys/stat.h>

#include <algorithm>

namespace arsim::source {

std::string join_path(const std::string& dir, const std::string& name) {
  if (dir.empty() || dir.back() == '/') return dir + name;
  return dir + "/" + name;
}

bool is_directory(const std::string& path) {
  struct stat st {};
  return ::stat(path.c_str(), &st) == 0 && S_ISDIR(st.st_mode);
}

bool is_file(const std::string& path) {
  struct stat st {};
  return ::stat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode);
}

std::string load_depth_png(const std::string& path, int width, int height, double units_per_metre,
                           const std::vector<uint16_t>& invalid_values, std::vector<float>& out) {
  io::Image img;
  try {
    img = io::read_png(path);
  } catch (const io::ImageError& e) {
    return e.what();
  }
  if (img.channels != 1 || img.bit_depth != 16)
    return path + ": wrong depth format: " + std::to_string(img.bit_depth) + "-bit, " + std::to_string(img.channels) +
           " channel(s); depth must be a 16-bit single-channel PNG";
  if (img.width != width || img.height != height)
    return path + ": depth is " + std::to_string(img.width) + "x" + std::to_string(img.height) + ", expected " +
           std::to_string(width) + "x" + std::to_string(height);
  out.resize(img.data16.size());
  const float scale = float(1.0 / units_per_metre);
  for (std::size_t i = 0; i < out.size(); ++i) {
    const uint16_t v = img.data16[i];
    const bool invalid = v == 0 || std::find(invalid_values.begin(), invalid_values.end(), v) != invalid_values.end();
    out[i] = invalid ? 0.0f : float(v) * scale;
  }
  return {};
}

std::string load_color(const std::string& path, int width, int height, std::vector<Rgb8>& out) {
  io::Image img;
  try {
    img = io::read_image(path);
  } catch (const io::ImageError& e) {
    return e.what();
  }
  if (img.bit_depth != 8 || (img.channels != 3 && img.channels != 1))
    return path + ": colour must be 8-bit RGB or grey";
  out.resize(std::size_t(width) * height);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const int sx = x * img.width / width, sy = y * img.height / height;
      const uint8_t* p = img.data8.data() + (std::size_t(sy) * img.width + sx) * img.channels;
      out[std::size_t(y) * width + x] = img.channels == 3 ? Rgb8{p[0], p[1], p[2]} : Rgb8{p[0], p[0], p[0]};
    }
  return {};
}

std::string DatasetSource::read_depth(const std::string& file, const std::vector<uint16_t>& invalid_values,
                                      RgbdFrame& f) const {
  const std::string err =
      load_depth_png(file, intrinsics_.width, intrinsics_.height, units_per_metre_, invalid_values, f.depth);
  return err.empty() ? check_depth(f.depth, file, units_per_metre_) : err;
}

std::string DatasetSource::read_color(const std::string& file, RgbdFrame& f) const {
  return load_color(file, intrinsics_.width, intrinsics_.height, f.color);
}

}  // namespace arsim::source
