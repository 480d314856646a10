// Memory and synchronisation for the two backends.
#include "core/backend.h"
#include "core/hd.h"

#include <chrono>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <string>

#if defined(ARSIM_BACKEND_CUDA)
#include <cuda_runtime.h>
#else
#include <omp.h>
#endif

namespace arsim::backend {

#if defined(ARSIM_BACKEND_CUDA)

namespace {
void check(cudaError_t e, const char* what) {
  if (e != cudaSuccess) throw std::runtime_error(std::string("CUDA ") + what + ": " + cudaGetErrorString(e));
}
}  // namespace

const char* name() { return "cuda"; }

bool device_available() {
  int n = 0;
  return cudaGetDeviceCount(&n) == cudaSuccess && n > 0;
}

std::string device_description() {
  int dev = 0;
  cudaDeviceProp p{};
  if (cudaGetDevice(&dev) != cudaSuccess || cudaGetDeviceProperties(&p, dev) != cudaSuccess)
    return "CUDA (no device)";
  return std::string(p.name) + " (sm_" + std::to_string(p.major) + std::to_string(p.minor) + ", " +
         std::to_string(p.multiProcessorCount) + " SMs, " + std::to_string(p.totalGlobalMem >> 20) + " MiB)";
}

void* allocate(std::size_t bytes) {
  void* p = nullptr;
  check(cudaMalloc(&p, bytes), "cudaMalloc");
  return p;
}
void release(void* p) noexcept {
  if (p) cudaFree(p);
}
void copy_to_device(void* dst, const void* src, std::size_t bytes) {
  check(cudaMemcpy(dst, src, bytes, cudaMemcpyHostToDevice), "copy to device");
}
void copy_to_host(void* dst, const void* src, std::size_t bytes) {
  check(cudaMemcpy(dst, src, bytes, cudaMemcpyDeviceToHost), "copy to host");
}
void copy_device_to_device(void* dst, const void* src, std::size_t bytes) {
  check(cudaMemcpy(dst, src, bytes, cudaMemcpyDeviceToDevice), "device copy");
}
void fill_bytes(void* dst, int value, std::size_t bytes) { check(cudaMemset(dst, value, bytes), "memset"); }
void synchronize() { check(cudaDeviceSynchronize(), "synchronize"); }

Timeline::~Timeline() {
  for (void* e : events_) cudaEventDestroy(static_cast<cudaEvent_t>(e));
}
int Timeline::mark() {
  if (used_ == int(events_.size())) {
    cudaEvent_t e;
    check(cudaEventCreate(&e), "event create");
    events_.push_back(e);
  }
  check(cudaEventRecord(static_cast<cudaEvent_t>(events_[std::size_t(used_)]), 0), "event record");
  return used_++;
}
void Timeline::wait() {
  if (used_ > 0) check(cudaEventSynchronize(static_cast<cudaEvent_t>(events_[std::size_t(used_ - 1)])), "event wait");
}
double Timeline::ms(int a, int b) const {
  float ms = 0.0f;
  check(cudaEventElapsedTime(&ms, static_cast<cudaEvent_t>(events_[std::size_t(a)]),
                             static_cast<cudaEvent_t>(events_[std::size_t(b)])),
        "event elapsed time");
  return double(ms);
}

#else

const char* name() { return "cpu-openmp"; }
bool device_available() { return true; }
std::string device_description() {
  return "CPU, OpenMP, " + std::to_string(omp_get_max_threads()) + " threads";
}

void* allocate(std::size_t bytes) {
  // 64-byte alignment keeps vector loads and cache lines aligned like cudaMalloc's.
  std::size_t rounded = (bytes + 63) / 64 * 64;
  void* p = std::aligned_alloc(64, rounded);
  if (!p) throw std::runtime_error("out of memory allocating " + std::to_string(bytes) + " bytes");
  return p;
}
void release(void* p) noexcept { std::free(p); }
void copy_to_device(void* dst, const void* src, std::size_t bytes) { std::memcpy(dst, src, bytes); }
void copy_to_host(void* dst, const void* src, std::size_t bytes) { std::memcpy(dst, src, bytes); }
void copy_device_to_device(void* dst, const void* src, std::size_t bytes) { std::memcpy(dst, src, bytes); }
void fill_bytes(void* dst, int value, std::size_t bytes) { std::memset(dst, value, bytes); }
void synchronize() {}

Timeline::~Timeline() = default;
int Timeline::mark() {
  const double now =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now().time_since_epoch()).count();
  if (used_ == int(host_ms_.size())) host_ms_.push_back(now);
  else host_ms_[std::size_t(used_)] = now;
  return used_++;
}
void Timeline::wait() {}
double Timeline::ms(int a, int b) const { return host_ms_[std::size_t(b)] - host_ms_[std::size_t(a)]; }

#endif

}  // namespace arsim::backend
