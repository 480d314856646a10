// Memory and synchronisation for the two backends.
#include "core/backend.h"
#include "core/hd.h"

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <memory>
#include <stdexcept>
#include <string>

#if defined(ARSIM_BACKEND_CUDA)
#include <cuda_runtime.h>
#else
#include <omp.h>
#endif

namespace arsim::backend {

namespace {
std::atomic<std::size_t> g_buffer_bytes{0};  // held by allocate(), not yet released
}  // namespace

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
  g_buffer_bytes += bytes;
  return p;
}
void release(void* p, std::size_t bytes) noexcept {
  if (!p) return;
  cudaFree(p);
  g_buffer_bytes -= bytes;
}
MemoryUse memory_use() {
  MemoryUse use;
  use.buffer_bytes = g_buffer_bytes;
  std::size_t free_bytes = 0, total_bytes = 0;
  if (cudaMemGetInfo(&free_bytes, &total_bytes) == cudaSuccess) {
    use.device_used_bytes = total_bytes - free_bytes;
    use.device_total_bytes = total_bytes;
  }
  return use;
}
namespace {
thread_local cudaStream_t g_stream = nullptr;  // where launches go: the default stream, or a capture's
thread_local LaunchGraph::State* g_capture = nullptr;
// A copy between host and device inside a capture would run once, at
// capture, not at each replay (and would break the capture).
void refuse_in_capture(const char* what) {
  if (g_capture) throw std::logic_error(std::string(what) + ": not allowed while a LaunchGraph captures");
}
}  // namespace

void copy_to_device(void* dst, const void* src, std::size_t bytes) {
  refuse_in_capture("copy to device");
  check(cudaMemcpy(dst, src, bytes, cudaMemcpyHostToDevice), "copy to device");
}
void copy_to_host(void* dst, const void* src, std::size_t bytes) {
  refuse_in_capture("copy to host");
  check(cudaMemcpy(dst, src, bytes, cudaMemcpyDeviceToHost), "copy to host");
}
void copy_device_to_device(void* dst, const void* src, std::size_t bytes) {
  refuse_in_capture("device copy");
  check(cudaMemcpy(dst, src, bytes, cudaMemcpyDeviceToDevice), "device copy");
}

void* launch_stream() { return g_stream; }
std::vector<std::function<void()>>* launch_recording() { return nullptr; }

void fill_bytes(void* dst, int value, std::size_t bytes) {
  check(cudaMemsetAsync(dst, value, bytes, g_stream), "memset");
}
void synchronize() { check(cudaDeviceSynchronize(), "synchronize"); }

struct LaunchGraph::State {
  // Created blocking: the default stream's copies before and after a replay
  // wait for it, and it for them, as for any launch on the default stream.
  cudaStream_t stream = nullptr;
  std::vector<cudaStream_t> body_streams;  // one per loop, for capturing its body
  std::vector<int*> loop_runs;             // per loop, on the device: the runs so far
  cudaGraph_t graph = nullptr;
  cudaGraphExec_t exec = nullptr;
  void drop_graph() {
    if (exec) cudaGraphExecDestroy(exec);
    if (graph) cudaGraphDestroy(graph);
    exec = nullptr, graph = nullptr;
    for (int* r : loop_runs) cudaFree(r);
    loop_runs.clear();
  }
  ~State() {
    drop_graph();
    for (cudaStream_t s : body_streams) cudaStreamDestroy(s);
    if (stream) cudaStreamDestroy(stream);
  }
};

Readback::~Readback() {
  if (event_) cudaEventDestroy(static_cast<cudaEvent_t>(event_));
  if (host_) cudaFreeHost(host_);
}
void Readback::reserve(std::size_t bytes) {
  if (bytes <= size_) return;
  wait();
  unsigned char* grown = nullptr;
  check(cudaMallocHost(reinterpret_cast<void**>(&grown), bytes), "cudaMallocHost");
  if (host_) {
    std::memcpy(grown, host_, size_);
    cudaFreeHost(host_);
  }
  host_ = grown;
  size_ = bytes;
}
void Readback::queue(std::size_t offset, const void* src, std::size_t bytes) {
  if (bytes == 0) return;
  reserve(offset + bytes);
  check(cudaMemcpyAsync(host_ + offset, src, bytes, cudaMemcpyDeviceToHost, g_stream), "copy to host");
}
void Readback::finish() {
  if (!event_) {
    cudaEvent_t e;
    check(cudaEventCreateWithFlags(&e, cudaEventDisableTiming), "event create");
    event_ = e;
  }
  check(cudaEventRecord(static_cast<cudaEvent_t>(event_), g_stream), "event record");
  pending_ = true;
}
const unsigned char* Readback::wait() {
  if (pending_) check(cudaEventSynchronize(static_cast<cudaEvent_t>(event_)), "event wait");
  pending_ = false;
  return host_;
}

LaunchGraph::LaunchGraph() : state_(std::make_unique<State>()) {}
LaunchGraph::~LaunchGraph() = default;

void LaunchGraph::capture(const std::function<void()>& work) {
  if (g_capture) throw std::logic_error("LaunchGraph::capture: already capturing");
  clear();
  if (!state_->stream) check(cudaStreamCreate(&state_->stream), "stream create");
  // Relaxed: a buffer the work sizes for the first time may allocate.
  check(cudaStreamBeginCapture(state_->stream, cudaStreamCaptureModeRelaxed), "begin capture");
  g_stream = state_->stream;
  g_capture = state_.get();
  try {
    work();
  } catch (...) {
    g_stream = nullptr;
    g_capture = nullptr;
    cudaGraph_t broken = nullptr;
    cudaStreamEndCapture(state_->stream, &broken);
    if (broken) cudaGraphDestroy(broken);
    cudaGetLastError();
    state_->drop_graph();
    throw;
  }
  g_stream = nullptr;
  g_capture = nullptr;
  check(cudaStreamEndCapture(state_->stream, &state_->graph), "end capture");
  check(cudaGraphInstantiate(&state_->exec, state_->graph, 0), "graph instantiate");
}

void LaunchGraph::launch() {
  if (!state_->exec) throw std::logic_error("LaunchGraph::launch: nothing captured");
  check(cudaGraphLaunch(state_->exec, state_->stream), "graph launch");
}
void LaunchGraph::clear() { state_->drop_graph(); }
bool LaunchGraph::empty() const { return state_->exec == nullptr; }
bool LaunchGraph::capturing() { return g_capture != nullptr; }

namespace {
// The last node of a loop's body: runs again while the flag is set, up to
// the limit.
__global__ void loop_again(cudaGraphConditionalHandle handle, const int* flag, int* runs, int max_runs) {
  const int done = ++*runs;
  cudaGraphSetConditional(handle, (*flag != 0 && done < max_runs) ? 1u : 0u);
}
}  // namespace

void LaunchGraph::loop(int max_runs, const int* flag, const std::function<void()>& body) {
  if (max_runs <= 0) return;
  if (!g_capture) {
    for (int run = 0; run < max_runs; ++run) {
      body();
      int again = 0;
      copy_to_host(&again, flag, sizeof again);
      if (!again) break;
    }
    return;
  }
  State& st = *g_capture;
  const cudaStream_t outer = g_stream;
  int* runs = nullptr;
  check(cudaMalloc(&runs, sizeof(int)), "cudaMalloc");
  st.loop_runs.push_back(runs);
  check(cudaMemsetAsync(runs, 0, sizeof(int), outer), "memset");
  // A while node after what the stream has captured so far; its condition
  // starts at 1 on every replay, so the body runs at least once.
  cudaStreamCaptureStatus status;
  cudaGraph_t graph = nullptr;
  const cudaGraphNode_t* deps = nullptr;
  std::size_t deps_count = 0;
  check(cudaStreamGetCaptureInfo(outer, &status, nullptr, &graph, &deps, nullptr, &deps_count), "capture info");
  cudaGraphConditionalHandle handle;
  check(cudaGraphConditionalHandleCreate(&handle, graph, 1, cudaGraphCondAssignDefault), "conditional handle");
  cudaGraphNodeParams params{};
  params.type = cudaGraphNodeTypeConditional;
  params.conditional.handle = handle;
  params.conditional.type = cudaGraphCondTypeWhile;
  params.conditional.size = 1;
  cudaGraphNode_t node;
  check(cudaGraphAddNode(&node, graph, deps, nullptr, deps_count, &params), "conditional node");
  check(cudaStreamUpdateCaptureDependencies(outer, &node, nullptr, 1, cudaStreamSetCaptureDependencies), "capture dependencies");
  const std::size_t loop_index = st.loop_runs.size() - 1;
  if (st.body_streams.size() <= loop_index) {
    cudaStream_t s;
    check(cudaStreamCreateWithFlags(&s, cudaStreamNonBlocking), "stream create");
    st.body_streams.push_back(s);
  }
  const cudaStream_t body_stream = st.body_streams[loop_index];
  check(cudaStreamBeginCaptureToGraph(body_stream, params.conditional.phGraph_out[0], nullptr, nullptr, 0,
                                      cudaStreamCaptureModeRelaxed),
        "begin body capture");
  g_stream = body_stream;
  try {
    body();
  } catch (...) {
    g_stream = outer;
    cudaGraph_t body_graph = nullptr;
    cudaStreamEndCapture(body_stream, &body_graph);
    throw;
  }
  loop_again<<<1, 1, 0, body_stream>>>(handle, flag, runs, max_runs);
  g_stream = outer;
  cudaGraph_t body_graph = nullptr;
  check(cudaStreamEndCapture(body_stream, &body_graph), "end body capture");
}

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
  g_buffer_bytes += bytes;
  return p;
}
void release(void* p, std::size_t bytes) noexcept {
  if (!p) return;
  std::free(p);
  g_buffer_bytes -= bytes;
}
MemoryUse memory_use() {
  MemoryUse use;
  use.buffer_bytes = g_buffer_bytes;
  return use;
}
namespace {
thread_local std::vector<std::function<void()>>* g_recording = nullptr;  // a capture's launches
// A copy between host and device inside a capture would run once, at
// capture, not at each replay: refused, as a CUDA capture refuses it.
void refuse_in_capture(const char* what) {
  if (g_recording) throw std::logic_error(std::string(what) + ": not allowed while a LaunchGraph captures");
}
}  // namespace

void* launch_stream() { return nullptr; }
std::vector<std::function<void()>>* launch_recording() { return g_recording; }

void copy_to_device(void* dst, const void* src, std::size_t bytes) {
  refuse_in_capture("copy to device");
  std::memcpy(dst, src, bytes);
}
void copy_to_host(void* dst, const void* src, std::size_t bytes) {
  refuse_in_capture("copy to host");
  std::memcpy(dst, src, bytes);
}
void copy_device_to_device(void* dst, const void* src, std::size_t bytes) {
  refuse_in_capture("device copy");
  std::memcpy(dst, src, bytes);
}
void fill_bytes(void* dst, int value, std::size_t bytes) {
  if (g_recording) {
    g_recording->push_back([dst, value, bytes] { std::memset(dst, value, bytes); });
    return;
  }
  std::memset(dst, value, bytes);
}
void synchronize() {}

Readback::~Readback() { std::free(host_); }
void Readback::reserve(std::size_t bytes) {
  if (bytes <= size_) return;
  auto* grown = static_cast<unsigned char*>(std::realloc(host_, bytes));
  if (!grown) throw std::runtime_error("out of memory allocating " + std::to_string(bytes) + " bytes");
  host_ = grown;
  size_ = bytes;
}
void Readback::queue(std::size_t offset, const void* src, std::size_t bytes) {
  if (bytes == 0) return;
  reserve(offset + bytes);
  copy_to_host(host_ + offset, src, bytes);
}
void Readback::finish() { pending_ = true; }
const unsigned char* Readback::wait() {
  pending_ = false;
  return host_;
}

struct LaunchGraph::State {
  std::vector<std::function<void()>> launches;
  bool captured = false;
};

LaunchGraph::LaunchGraph() : state_(std::make_unique<State>()) {}
LaunchGraph::~LaunchGraph() = default;

void LaunchGraph::capture(const std::function<void()>& work) {
  if (g_recording) throw std::logic_error("LaunchGraph::capture: already capturing");
  clear();
  g_recording = &state_->launches;
  try {
    work();
  } catch (...) {
    g_recording = nullptr;
    clear();
    throw;
  }
  g_recording = nullptr;
  state_->captured = true;
}
void LaunchGraph::launch() {
  if (!state_->captured) throw std::logic_error("LaunchGraph::launch: nothing captured");
  for (const auto& f : state_->launches) f();
}
void LaunchGraph::clear() {
  state_->launches.clear();
  state_->captured = false;
}
bool LaunchGraph::empty() const { return !state_->captured; }
bool LaunchGraph::capturing() { return g_recording != nullptr; }

void LaunchGraph::loop(int max_runs, const int* flag, const std::function<void()>& body) {
  if (max_runs <= 0) return;
  if (!g_recording) {
    for (int run = 0; run < max_runs; ++run) {
      body();
      if (*flag == 0) break;
    }
    return;
  }
  auto recorded = std::make_shared<std::vector<std::function<void()>>>();
  std::vector<std::function<void()>>* outer = g_recording;
  g_recording = recorded.get();
  try {
    body();
  } catch (...) {
    g_recording = outer;
    throw;
  }
  g_recording = outer;
  outer->push_back([recorded, flag, max_runs] {
    for (int run = 0; run < max_runs; ++run) {
      for (const auto& f : *recorded) f();
      if (*flag == 0) break;
    }
  });
}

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
