#include "media/image_io.h"

#include <png.h>
#include <turbojpeg.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <memory>

namespace arsim::io {

namespace {

std::vector<uint8_t> read_file(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw ImageError(path + ": cannot open (" + std::strerror(errno) + ")");
  std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  if (bytes.empty()) throw ImageError(path + ": file is empty");
  return bytes;
}

struct FileCloser {
  void operator()(FILE* f) const {
    if (f) std::fclose(f);
  }
};

[[noreturn]] void png_fail(png_structp png, png_const_charp msg) {
  auto* what = static_cast<std::string*>(png_get_error_ptr(png));
  *what = msg;
  png_longjmp(png, 1);
}
void png_warn(png_structp, png_const_charp) {}

}  // namespace

Image read_png(const std::string& path) {
  std::unique_ptr<FILE, FileCloser> fp(std::fopen(path.c_str(), "rb"));
  if (!fp) throw ImageError(path + ": cannot open (" + std::strerror(errno) + ")");
  uint8_t sig[8] = {};
  if (std::fread(sig, 1, 8, fp.get()) != 8 || png_sig_cmp(sig, 0, 8))
    throw ImageError(path + ": not a PNG file (bad signature)");
  std::string error;
  png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, &error, png_fail, png_warn);
  png_infop info = png ? png_create_info_struct(png) : nullptr;
  if (!png || !info) throw ImageError(path + ": libpng could not start");
  Image img;
  std::vector<png_bytep> rows;
  // libpng reports errors by longjmp; nothing with a destructor may be
  // created between here and the end of decoding except what is above.
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_read_struct(&png, &info, nullptr);
    throw ImageError(path + ": corrupt PNG (" + error + ")");
  }
  png_init_io(png, fp.get());
  png_set_sig_bytes(png, 8);
  png_read_info(png, info);
  const int color = png_get_color_type(png, info);
  const int depth = png_get_bit_depth(png, info);
  if (color == PNG_COLOR_TYPE_PALETTE) png_set_palette_to_rgb(png);
  if (color == PNG_COLOR_TYPE_GRAY && depth < 8) png_set_expand_gray_1_2_4_to_8(png);
  if (png_get_valid(png, info, PNG_INFO_tRNS)) png_set_strip_alpha(png);
  if (color & PNG_COLOR_MASK_ALPHA) png_set_strip_alpha(png);
  if (depth == 16) png_set_swap(png);  // PNG is big-endian; we want host order
  png_read_update_info(png, info);
  img.width = int(png_get_image_width(png, info));
  img.height = int(png_get_image_height(png, info));
  img.channels = int(png_get_channels(png, info));
  img.bit_depth = png_get_bit_depth(png, info);
  const std::size_t rowbytes = png_get_rowbytes(png, info);
  rows.resize(img.height);
  if (img.bit_depth == 16) {
    img.data16.resize(std::size_t(img.width) * img.height * img.channels);
    for (int y = 0; y < img.height; ++y)
      rows[y] = reinterpret_cast<png_bytep>(img.data16.data() + std::size_t(y) * img.width * img.channels);
  } else {
    img.data8.resize(std::size_t(img.height) * rowbytes);
    for (int y = 0; y < img.height; ++y) rows[y] = img.data8.data() + std::size_t(y) * rowbytes;
  }
  png_read_image(png, rows.data());
  png_read_end(png, nullptr);
  png_destroy_read_struct(&png, &info, nullptr);
  return img;
}

Image read_jpeg(const std::string& path) {
  const std::vector<uint8_t> bytes = read_file(path);
  tjhandle tj = tjInitDecompress();
  if (!tj) throw ImageError(path + ": libturbojpeg could not start");
  int w = 0, h = 0, subsamp = 0, colorspace = 0;
  if (tjDecompressHeader3(tj, bytes.data(), bytes.size(), &w, &h, &subsamp, &colorspace) != 0) {
    std::string msg = tjGetErrorStr2(tj);
    tjDestroy(tj);
    throw ImageError(path + ": corrupt JPEG header (" + msg + ")");
  }
  Image img;
  img.width = w;
  img.height = h;
  img.channels = 3;
  img.bit_depth = 8;
  img.data8.resize(std::size_t(w) * h * 3);
  const int rc = tjDecompress2(tj, bytes.data(), bytes.size(), img.data8.data(), w, 0, h, TJPF_RGB, 0);
  const int severity = rc != 0 ? tjGetErrorCode(tj) : 0;
  std::string msg = rc != 0 ? tjGetErrorStr2(tj) : "";
  tjDestroy(tj);
  // A warning (e.g. premature end of data) still yields a picture, but a
  // truncated frame is a corrupt frame: refuse it.
  if (rc != 0) throw ImageError(path + ": corrupt JPEG (" + msg + (severity == TJERR_WARNING ? ", truncated" : "") + ")");
  return img;
}

Image read_image(const std::string& path) {
  std::unique_ptr<FILE, FileCloser> fp(std::fopen(path.c_str(), "rb"));
  if (!fp) throw ImageError(path + ": cannot open (" + std::strerror(errno) + ")");
  uint8_t sig[8] = {};
  const std::size_t n = std::fread(sig, 1, 8, fp.get());
  fp.reset();
  if (n >= 8 && !png_sig_cmp(sig, 0, 8)) return read_png(path);
  if (n >= 3 && sig[0] == 0xFF && sig[1] == 0xD8 && sig[2] == 0xFF) return read_jpeg(path);
  if (n == 0) throw ImageError(path + ": file is empty");
  throw ImageError(path + ": neither PNG nor JPEG (unrecognised signature)");
}

namespace {

void write_png(const std::string& path, int width, int height, int color_type, int bit_depth, const uint8_t* data,
               std::size_t row_bytes) {
  std::unique_ptr<FILE, FileCloser> fp(std::fopen(path.c_str(), "wb"));
  if (!fp) throw ImageError(path + ": cannot write (" + std::strerror(errno) + ")");
  std::string error;
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &error, png_fail, png_warn);
  png_infop info = png ? png_create_info_struct(png) : nullptr;
  if (!png || !info) throw ImageError(path + ": libpng could not start");
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    throw ImageError(path + ": PNG write failed (" + error + ")");
  }
  png_init_io(png, fp.get());
  png_set_IHDR(png, info, width, height, bit_depth, color_type, PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT,
               PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  if (bit_depth == 16) png_set_swap(png);
  for (int y = 0; y < height; ++y) png_write_row(png, const_cast<png_bytep>(data + std::size_t(y) * row_bytes));
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  if (std::fclose(fp.release()) != 0) throw ImageError(path + ": write failed (" + std::strerror(errno) + ")");
}

}  // namespace

void write_png_rgb8(const std::string& path, int width, int height, const uint8_t* rgb) {
  write_png(path, width, height, PNG_COLOR_TYPE_RGB, 8, rgb, std::size_t(width) * 3);
}

void write_png_gray16(const std::string& path, int width, int height, const uint16_t* gray) {
  write_png(path, width, height, PNG_COLOR_TYPE_GRAY, 16, reinterpret_cast<const uint8_t*>(gray),
            std::size_t(width) * 2);
}

}  // namespace arsim::io
