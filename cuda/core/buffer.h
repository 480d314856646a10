#pragma once
// DeviceBuffer<T>: an owning array in the backend's memory (GPU memory under
// CUDA, host memory under the OpenMP backend). Host code moves data in and out
// with upload()/download(); kernels take the raw pointer.
#include <cstddef>
#include <stdexcept>
#include <utility>
#include <vector>

#include "core/backend.h"

namespace arsim {

template <class T>
class DeviceBuffer {
 public:
  DeviceBuffer() = default;
  explicit DeviceBuffer(std::size_t n) { resize(n); }
  ~DeviceBuffer() { backend::release(ptr_, bytes()); }
  DeviceBuffer(const DeviceBuffer&) = delete;
  DeviceBuffer& operator=(const DeviceBuffer&) = delete;
  DeviceBuffer(DeviceBuffer&& o) noexcept : ptr_(std::exchange(o.ptr_, nullptr)), size_(std::exchange(o.size_, 0)) {}
  DeviceBuffer& operator=(DeviceBuffer&& o) noexcept {
    if (this != &o) {
      backend::release(ptr_, bytes());
      ptr_ = std::exchange(o.ptr_, nullptr);
      size_ = std::exchange(o.size_, 0);
    }
    return *this;
  }

  // Contents are undefined after a resize that changes the size.
  void resize(std::size_t n) {
    if (n == size_) return;
    // A captured launch may hold the old pointer.
    if (backend::LaunchGraph::capturing()) throw std::logic_error("DeviceBuffer: resized while a LaunchGraph captures");
    backend::release(ptr_, bytes());
    ptr_ = n ? static_cast<T*>(backend::allocate(n * sizeof(T))) : nullptr;
    size_ = n;
  }
  void upload(const T* src, std::size_t n) {
    resize(n);
    if (n) backend::copy_to_device(ptr_, src, n * sizeof(T));
  }
  void upload(const std::vector<T>& v) { upload(v.data(), v.size()); }
  void download(T* dst) const {
    if (size_) backend::copy_to_host(dst, ptr_, size_ * sizeof(T));
  }
  std::vector<T> download() const {
    std::vector<T> v(size_);
    download(v.data());
    return v;
  }
  void fill_zero() {
    if (size_) backend::fill_bytes(ptr_, 0, size_ * sizeof(T));
  }

  T* data() { return ptr_; }
  const T* data() const { return ptr_; }
  std::size_t size() const { return size_; }
  std::size_t bytes() const { return size_ * sizeof(T); }
  bool empty() const { return size_ == 0; }

 private:
  T* ptr_ = nullptr;
  std::size_t size_ = 0;
};

}  // namespace arsim
