#pragma once
// Host-side view of the kernel backend: memory, copies, synchronisation and a
// description of where kernels run. Nothing here needs nvcc or Thrust, so any
// host translation unit may include it.
#include <cstddef>
#include <functional>
#include <memory>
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

// Device memory for DeviceBuffer. release takes the size allocate was given,
// so that memory_use() can count what the buffers hold.
void* allocate(std::size_t bytes);
void release(void* p, std::size_t bytes) noexcept;

// The memory a process holds on its device: the bytes in backend buffers (on
// the CPU backend host memory, part of the resident set), and on the GPU the
// device's memory in use as the driver reports it (every process's, with the
// CUDA context and Thrust's temporary storage).
struct MemoryUse {
  std::size_t buffer_bytes = 0;
  std::size_t device_used_bytes = 0;   // 0 on the CPU backend
  std::size_t device_total_bytes = 0;  // 0 on the CPU backend
};
MemoryUse memory_use();
void copy_to_device(void* dst, const void* src, std::size_t bytes);
void copy_to_host(void* dst, const void* src, std::size_t bytes);
void copy_device_to_device(void* dst, const void* src, std::size_t bytes);
// Asynchronous on the GPU (in order with the launches), and recorded while a
// LaunchGraph captures.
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

// A sequence of launches recorded once and replayed as one: on the GPU a CUDA
// graph captured from the stream the launches go to, on the CPU the list of
// the launches themselves. What capture(work) records are the launches, fills
// and loops that work makes through the launch helpers (core/parallel.h); the
// host code of work runs once, at capture, and the replay runs none of it, so
// work must not read the device's results (a loop reads its flag on the
// device instead) and every pointer it hands a kernel must stay valid while
// the graph is kept.
class LaunchGraph {
 public:
  LaunchGraph();
  ~LaunchGraph();
  LaunchGraph(const LaunchGraph&) = delete;
  LaunchGraph& operator=(const LaunchGraph&) = delete;

  // Records what work launches, in place of running it (a graph captured
  // before is dropped). Throws if work does what a capture cannot hold.
  void capture(const std::function<void()>& work);
  // Runs what was captured: one launch from the host.
  void launch();
  void clear();
  bool empty() const;

  // Runs body, then again while *flag (device memory, written by body's
  // launches) is non-zero, at most max_runs times in all. Inside a capture
  // it is recorded as a loop the device decides (a CUDA conditional node);
  // outside one, the host reads the flag after each run.
  static void loop(int max_runs, const int* flag, const std::function<void()>& body);
  // True while a capture is recording (the launches are not running).
  static bool capturing();

  struct State;

 private:
  std::unique_ptr<State> state_;
};

// Results the host reads a frame late: copies from device memory queued
// behind the launches into host memory (pinned on the GPU, so the copies run
// without the host), waited for only when read.
class Readback {
 public:
  Readback() = default;
  ~Readback();
  Readback(const Readback&) = delete;
  Readback& operator=(const Readback&) = delete;

  // Queues a copy of bytes from device memory src to offset in the host
  // memory (grown as needed, which waits for the copies queued before).
  void queue(std::size_t offset, const void* src, std::size_t bytes);
  // Marks the end of what was queued: what wait() waits for.
  void finish();
  bool pending() const { return pending_; }
  // Waits for the queued copies and returns the host memory.
  const unsigned char* wait();

 private:
  void reserve(std::size_t bytes);
  unsigned char* host_ = nullptr;
  std::size_t size_ = 0;
  void* event_ = nullptr;  // cudaEvent_t on the GPU
  bool pending_ = false;
};

// For the launch helpers: where a launch goes now. On the GPU the stream
// (a cudaStream_t; null is the default stream), on the CPU the list a
// capture records into (null outside a capture: run at once).
void* launch_stream();
std::vector<std::function<void()>>* launch_recording();

}  // namespace arsim::backend
