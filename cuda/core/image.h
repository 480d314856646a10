#pragma once
// Images in backend memory and the plain views kernels index.
#include <type_traits>

#include "core/buffer.h"
#include "core/hd.h"

namespace arsim {

template <class T>
struct ImageView {
  T* data = nullptr;
  int width = 0;
  int height = 0;
  ARSIM_HD T& operator()(int x, int y) const { return data[y * width + x]; }
  ARSIM_HD T& operator[](int i) const { return data[i]; }
  ARSIM_HD bool inside(int x, int y) const { return x >= 0 && y >= 0 && x < width && y < height; }
  ARSIM_HD int size() const { return width * height; }
  // Read-only view of the same pixels.
  template <class U = T, std::enable_if_t<!std::is_const_v<U>, int> = 0>
  ARSIM_HD operator ImageView<const U>() const {
    return ImageView<const U>{data, width, height};
  }
};

template <class T>
class DeviceImage {
 public:
  DeviceImage() = default;
  DeviceImage(int width, int height) { resize(width, height); }
  void resize(int width, int height) {
    buffer_.resize(static_cast<std::size_t>(width) * height);
    width_ = width;
    height_ = height;
  }
  ImageView<T> view() { return {buffer_.data(), width_, height_}; }
  ImageView<const T> view() const { return {buffer_.data(), width_, height_}; }
  int width() const { return width_; }
  int height() const { return height_; }
  DeviceBuffer<T>& buffer() { return buffer_; }
  const DeviceBuffer<T>& buffer() const { return buffer_; }

 private:
  DeviceBuffer<T> buffer_;
  int width_ = 0;
  int height_ = 0;
};

}  // namespace arsim
