#pragma once
// Image files: PNG through libpng (8/16-bit grey, RGB, RGBA), JPEG through
// libturbojpeg. Every failure throws ImageError naming the file and the fault.
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

namespace arsim::io {

struct ImageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct Image {
  int width = 0, height = 0;
  int channels = 0;  // 1 grey, 3 RGB
  int bit_depth = 0; // 8 or 16
  std::vector<uint8_t> data8;    // when bit_depth == 8, row-major, interleaved
  std::vector<uint16_t> data16;  // when bit_depth == 16
};

// Reads a PNG as stored (16-bit stays 16-bit; palette and grey+alpha are expanded).
Image read_png(const std::string& path);
// Reads a JPEG as 8-bit RGB.
Image read_jpeg(const std::string& path);
// Picks the reader by the file's signature, not its name.
Image read_image(const std::string& path);

void write_png_rgb8(const std::string& path, int width, int height, const uint8_t* rgb);
void write_png_gray16(const std::string& path, int width, int height, const uint16_t* gray);

}  // namespace arsim::io
