#pragma once
// Host-side view of the kernel backend: memory, copies, synchronisation and a
// description of where kernels run. Nothing here needs nvcc or Thrust, so any
// host translation unit may include it.
#include <cstddef>
#include <string>
#include <vector>

namespace arsim::backend {

// "cuda" or "cpu-openmp".
const char* name();
// Human-readable device description, e.g. "NVIDIA H100 80GB HBM3 (sm_90)" or
// "CPU, OpenMP, 2 threads".
std::string device_description();
// True when kernels can actually run (always on the CPU backend; on the CUDA
// backend only when a device is present).
bool device_available();

void* allocate(std::size_t bytes);
void release(void* p) noexcept;
void copy_to_device(void* dst, const void* src, std::size_t bytes);
void copy_to_host(void* dst, const void* src, std::size_t bytes);
void copy_device_to_device(void* dst, const void* src, std::size_t bytes);
void fill_bytes(void* dst, int value, std::size_t bytes);
// Waits until every launched kernel has finished (a no-op on the CPU, where
// launches are synchronous). Stage timers call it before reading the clock.
void synchronize();

// Timestamps taken in launch order without waiting for the work before them:
// on the GPU events on the stream the kernels run on (a stage's time is then
// the device's, and the host keeps launching ahead), on the CPU the clock
// (launches there return when done). Read elapsed times after wait().
class Timeline {
 public:
  Timeline() = default;
  ~Timeline();
  Timeline(const Timeline&) = delete;
  Timeline& operator=(const Timeline&) = delete;

  // Marks the point after everything launched so far; returns its id.
  int mark();
  // Waits until the last mark has passed.
  void wait();
  // Milliseconds between marks a and b (b after a), once waited for.
  double ms(int a, int b) const;
  // Forgets the marks (their storage is kept for the next round).
  void clear() { used_ = 0; }

 private:
  std::vector<void*> events_;  // cudaEvent_t on the GPU
  std::vector<double> host_ms_;
  int used_ = 0;
};

}  // namespace arsim::backend
