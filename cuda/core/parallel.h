#pragma once
// The launch helpers every kernel goes through. Include only from .cu files:
// they are compiled by nvcc for the GPU, or by the host compiler with Thrust's
// OpenMP backend for the CPU, and the code below is the same for both.
#include <thrust/copy.h>
#include <thrust/execution_policy.h>
#include <thrust/for_each.h>
#include <thrust/iterator/counting_iterator.h>
#include <thrust/reduce.h>
#include <thrust/scan.h>
#include <thrust/sort.h>
#include <thrust/transform_reduce.h>

#include <algorithm>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "core/backend.h"
#include "core/buffer.h"
#include "core/hd.h"
#include "core/lanes.h"

#if defined(ARSIM_BACKEND_CUDA)
#include <cub/device/device_radix_sort.cuh>
#include <cuda_runtime.h>
#include <nvtx3/nvToolsExt.h>
#endif

namespace arsim {

inline void check_launch(const char* kernel) {
#if defined(ARSIM_BACKEND_CUDA)
  cudaError_t e = cudaGetLastError();
  if (e != cudaSuccess) throw std::runtime_error(std::string("kernel ") + kernel + ": " + cudaGetErrorString(e));
#else
  (void)kernel;
#endif
}

// On the GPU every launch sits in an NVTX range of its name: the kernels
// themselves are anonymous Thrust instantiations, and profilers (ncu --nvtx,
// nsys) find them by these names. Without a profiler attached a range costs
// a null check.
struct LaunchRange {
#if defined(ARSIM_BACKEND_CUDA)
  explicit LaunchRange(const char* name) { nvtxRangePushA(name); }
  ~LaunchRange() { nvtxRangePop(); }
#else
  explicit LaunchRange(const char*) {}
#endif
  LaunchRange(const LaunchRange&) = delete;
  LaunchRange& operator=(const LaunchRange&) = delete;
};

// The policy of launches whose results the host does not read at once. On
// the GPU Thrust would otherwise wait for every for_each to finish; launches
// on the one stream stay in order, and copies to the host wait for them.
// The stream is the default one, or a LaunchGraph's while it captures.
inline auto launch_policy() {
#if defined(ARSIM_BACKEND_CUDA)
  return thrust::cuda::par_nosync.on(static_cast<cudaStream_t>(backend::launch_stream()));
#else
  return thrust::device;
#endif
}

// A result the host reads at once cannot be part of a captured graph.
inline void refuse_in_capture(const char* kernel) {
  if (backend::LaunchGraph::capturing())
    throw std::logic_error(std::string(kernel) + ": the host reads its result, so it cannot be captured");
}

#if defined(ARSIM_BACKEND_CUDA)
// An element a thread. Thrust's for_each (CUB's DeviceFor) runs two
// elements a thread, one after the other, on half as many threads.
constexpr int kForEachThreads = 256;
template <class F>
__global__ void __launch_bounds__(kForEachThreads) for_each_index(int n, F f) {
  const int i = int(blockIdx.x) * kForEachThreads + int(threadIdx.x);
  if (i < n) f(i);
}
#endif

// Runs f(i) for i in [0, n).
template <class F>
void parallel_for(const char* kernel, int n, F f) {
  if (n <= 0) return;
#if !defined(ARSIM_BACKEND_CUDA)
  if (auto* recording = backend::launch_recording()) {
    recording->push_back([n, f] {
      thrust::for_each(thrust::device, thrust::counting_iterator<int>(0), thrust::counting_iterator<int>(n), f);
    });
    return;
  }
#endif
  LaunchRange range(kernel);
#if defined(ARSIM_BACKEND_CUDA)
  for_each_index<<<(n + kForEachThreads - 1) / kForEachThreads, kForEachThreads, 0,
                   static_cast<cudaStream_t>(backend::launch_stream())>>>(n, f);
#else
  thrust::for_each(launch_policy(), thrust::counting_iterator<int>(0), thrust::counting_iterator<int>(n), f);
#endif
  check_launch(kernel);
}

// Phases of one kernel run in order, each seeing what the phases before it
// wrote: phase p runs f(e) for e in [first, first + count). Gauss-Seidel by
// colour is this shape: the constraints of a colour share no particle and
// run side by side, the colours one after another.
struct PhaseSpan {
  int first = 0, count = 0;
};

// The phases on both sides: the host's list decides how to launch them, the
// device's copy is what a launch reads.
class PhaseTable {
 public:
  void assign(std::vector<PhaseSpan> phases) {
    host_ = std::move(phases);
    largest_ = 0;
    items_ = 0;
    for (const PhaseSpan& phase : host_) {
      largest_ = std::max(largest_, phase.count);
      items_ += phase.count;
    }
    device_.upload(host_);
  }
  const std::vector<PhaseSpan>& host() const { return host_; }
  const PhaseSpan* device() const { return device_.data(); }
  int largest() const { return largest_; }
  long long items() const { return items_; }
  bool empty() const { return host_.empty(); }

 private:
  std::vector<PhaseSpan> host_;
  DeviceBuffer<PhaseSpan> device_;
  int largest_ = 0;
  long long items_ = 0;
};

// On the GPU a run of phases of up to eight rounds of one thread block each
// is one launch, one block with a barrier between phases: a small phase
// costs the block less than a launch of its own costs the card (measured in
// docs/performance.md; a block of 1024 threads was slower than one of 512).
// A longer phase is a launch of its own across the card.
constexpr int kPhaseBlockThreads = 512;
constexpr int kPhaseBlockItems = 8 * kPhaseBlockThreads;
constexpr int kPhasesPerBlockLaunch = 256;

#if defined(ARSIM_BACKEND_CUDA)
template <class F>
__global__ void __launch_bounds__(kPhaseBlockThreads) phases_in_one_block(const PhaseSpan* phases, int count, F f) {
  __shared__ PhaseSpan local[kPhasesPerBlockLaunch];
  for (int p = int(threadIdx.x); p < count; p += int(blockDim.x)) local[p] = phases[p];
  __syncthreads();
  for (int p = 0; p < count; ++p) {
    const PhaseSpan phase = local[p];
    for (int e = int(threadIdx.x); e < phase.count; e += int(blockDim.x)) f(phase.first + e);
    // Global memory written before the barrier is seen by the whole block after it.
    __syncthreads();
  }
}
#else
// On the CPU: one parallel region, the phases' loops shared out in it with
// the barrier at the end of each (a region per phase costs more than a
// small phase's work).
template <class F>
void run_phases_on_host(const std::vector<PhaseSpan>& phases, const F& f) {
#pragma omp parallel
  for (const PhaseSpan& phase : phases) {
#pragma omp for schedule(static)
    for (int e = 0; e < phase.count; ++e) f(phase.first + e);
  }
}
#endif

// Runs the table's phases; returns the launches it took.
template <class F>
int parallel_phases(const char* kernel, const PhaseTable& table, F f) {
  if (table.empty()) return 0;
#if defined(ARSIM_BACKEND_CUDA)
  LaunchRange range(kernel);
  const std::vector<PhaseSpan>& phases = table.host();
  const int count = int(phases.size());
  const cudaStream_t stream = static_cast<cudaStream_t>(backend::launch_stream());
  int launches = 0;
  for (int p = 0; p < count;) {
    if (phases[std::size_t(p)].count > kPhaseBlockItems) {
      const int first = phases[std::size_t(p)].first;
      parallel_for(kernel, phases[std::size_t(p)].count, [=] ARSIM_DEVICE_LAMBDA(int e) { f(first + e); });
      ++launches, ++p;
      continue;
    }
    int end = p + 1;
    while (end < count && end - p < kPhasesPerBlockLaunch && phases[std::size_t(end)].count <= kPhaseBlockItems) ++end;
    phases_in_one_block<<<1, kPhaseBlockThreads, 0, stream>>>(table.device() + p, end - p, f);
    check_launch(kernel);
    ++launches, p = end;
  }
  return launches;
#else
  if (auto* recording = backend::launch_recording()) {
    recording->push_back([phases = table.host(), f] { run_phases_on_host(phases, f); });
    return 1;
  }
  run_phases_on_host(table.host(), f);
  return 1;
#endif
}

// Phases over a staged span: as parallel_phases, for a kernel whose phases
// read and write only the elements [span.first, span.first + span.count) of
// some state (a cloth's particles). f provides
//   using Item = ...;                          what one element stages
//   ARSIM_HD Item load(int i) const;           element i from memory
//   ARSIM_HD void store(int i, const Item&) const;
//   template <class Stage> ARSIM_HD void operator()(int e, const Stage& stage) const;
// where the phase element e reads stage.get(i) and writes stage.set(i, item).
// On the GPU a span that fits a block's shared memory is loaded there once,
// every phase reads and writes it there (each phase waited on its reads from
// L2 before), and it is stored back after the last phase; otherwise, and on
// the CPU, get and set are load and store.
struct StagedSpan {
  int first = 0, count = 0;
};

template <class F>
struct MemoryStage {
  const F* f;
  ARSIM_HD typename F::Item get(int i) const { return f->load(i); }
  ARSIM_HD void set(int i, const typename F::Item& item) const { f->store(i, item); }
};
template <class Item>
struct SharedStage {
  Item* items;
  int first;
  ARSIM_HD Item get(int i) const { return items[i - first]; }
  ARSIM_HD void set(int i, const Item& item) const { items[i - first] = item; }
};

// A span staged in one block holds at most this many bytes: with the phase
// list beside it, within the 48 KB of shared memory a block has without
// opting in to more.
constexpr std::size_t kStagedSpanBytes = 40 * 1024;

#if defined(ARSIM_BACKEND_CUDA)
template <class F>
__global__ void __launch_bounds__(kPhaseBlockThreads)
    staged_phases_in_one_block(const PhaseSpan* phases, int count, StagedSpan span, F f) {
  using Item = typename F::Item;
  extern __shared__ __align__(16) unsigned char staged_bytes[];
  Item* items = reinterpret_cast<Item*>(staged_bytes);
  __shared__ PhaseSpan local[kPhasesPerBlockLaunch];
  for (int p = int(threadIdx.x); p < count; p += int(blockDim.x)) local[p] = phases[p];
  for (int i = int(threadIdx.x); i < span.count; i += int(blockDim.x)) items[i] = f.load(span.first + i);
  __syncthreads();
  const SharedStage<Item> stage{items, span.first};
  for (int p = 0; p < count; ++p) {
    const PhaseSpan phase = local[p];
    for (int e = int(threadIdx.x); e < phase.count; e += int(blockDim.x)) f(phase.first + e, stage);
    __syncthreads();
  }
  for (int i = int(threadIdx.x); i < span.count; i += int(blockDim.x)) f.store(span.first + i, items[i]);
}
#endif

// Runs the table's phases with the span staged; returns the launches it took.
template <class F>
int parallel_staged_phases(const char* kernel, const PhaseTable& table, StagedSpan span, F f) {
  if (table.empty()) return 0;
#if defined(ARSIM_BACKEND_CUDA)
  const std::size_t bytes = std::size_t(span.count) * sizeof(typename F::Item);
  if (table.largest() <= kPhaseBlockItems && bytes <= kStagedSpanBytes) {
    LaunchRange range(kernel);
    const int count = int(table.host().size());
    const cudaStream_t stream = static_cast<cudaStream_t>(backend::launch_stream());
    int launches = 0;
    for (int p = 0; p < count; p += kPhasesPerBlockLaunch, ++launches)
      staged_phases_in_one_block<<<1, kPhaseBlockThreads, bytes, stream>>>(
          table.device() + p, std::min(kPhasesPerBlockLaunch, count - p), span, f);
    check_launch(kernel);
    return launches;
  }
#endif
  (void)span;
  return parallel_phases(kernel, table, [=] ARSIM_DEVICE_LAMBDA(int e) { f(e, MemoryStage<F>{&f}); });
}

// Runs f(g, lanes) for each group g in [0, groups), the group's loops
// through lanes (core/lanes.h): on the GPU a block of kGroupLanes threads a
// group (a rigid body's sums over its particles, which one thread a body ran
// one particle after another), on the CPU one thread a group.
#if defined(ARSIM_BACKEND_CUDA)
template <class F>
__global__ void __launch_bounds__(kGroupLanes) groups_in_blocks(F f) {
  __shared__ __align__(16) unsigned char scratch[kGroupWarps * kGroupScratchBytes];
  f(int(blockIdx.x), BlockLanes{scratch});
}
#endif
template <class F>
void parallel_groups(const char* kernel, int groups, F f) {
  if (groups <= 0) return;
#if defined(ARSIM_BACKEND_CUDA)
  LaunchRange range(kernel);
  groups_in_blocks<<<groups, kGroupLanes, 0, static_cast<cudaStream_t>(backend::launch_stream())>>>(f);
  check_launch(kernel);
#else
  parallel_for(kernel, groups, [=](int g) { f(g, SerialLanes{}); });
#endif
}

// Runs f(k, lanes) for k in [0, n), k's loops through lanes (ItemLanes,
// core/lanes.h). On the GPU each item gets a group of lanes, a power of two
// up to most_lanes (at most a warp), as many as keep the items' threads
// within kLaneThreads: a small scene's particles, one thread each, left most
// of the card idle while each thread walked its neighbours one after
// another, a chain of dependent reads. With a warp's 32 at most, 8,192 items
// or fewer get a warp each, 10,000 (a tank) 16 lanes, 100,000 two, and
// above 131,072 each has its thread alone. On the CPU one thread an item,
// its loops in order.
#if defined(ARSIM_BACKEND_CUDA)
constexpr int kLaneThreads = 8192 * kWarpLanes;
constexpr int kLaneItemThreads = 256;

inline int lanes_per_item(int n, int most_lanes) {
  int width = kWarpLanes;
  while (width > 1 && (width > most_lanes || std::int64_t(n) * width > kLaneThreads)) width /= 2;
  return width;
}

template <class F>
__global__ void __launch_bounds__(kLaneItemThreads) items_in_lanes(int n, int width, F f) {
  const int thread = int(blockIdx.x) * int(blockDim.x) + int(threadIdx.x);
  const int item = thread / width;
  if (item >= n) return;  // the item's whole group: it is past the end
  f(item, ItemLanes{thread % width, width});
}
#endif
template <class F>
void parallel_for_lanes(const char* kernel, int n, F f, int most_lanes = kWarpLanes) {
  if (n <= 0) return;
#if defined(ARSIM_BACKEND_CUDA)
  const int width = lanes_per_item(n, most_lanes);
  if (width > 1) {
    LaunchRange range(kernel);
    const int blocks = int((std::int64_t(n) * width + kLaneItemThreads - 1) / kLaneItemThreads);
    items_in_lanes<<<blocks, kLaneItemThreads, 0, static_cast<cudaStream_t>(backend::launch_stream())>>>(n, width, f);
    check_launch(kernel);
    return;
  }
  parallel_for(kernel, n, [=] ARSIM_DEVICE_LAMBDA(int k) { f(k, ItemLanes{0, 1}); });
#else
  (void)most_lanes;
  parallel_for(kernel, n, [=](int k) { f(k, SerialLanes{}); });
#endif
}

// Runs f(x, y) over a width x height grid.
template <class F>
struct Index2d {
  F f;
  int width;
  ARSIM_HD void operator()(int i) const { f(i % width, i / width); }
};
template <class F>
void parallel_for_2d(const char* kernel, int width, int height, F f) {
  parallel_for(kernel, width * height, Index2d<F>{f, width});
}

// Returns op-reduction of f(i) over [0, n) starting from init.
template <class T, class F, class Op>
T transform_reduce(const char* kernel, int n, F f, T init, Op op) {
  if (n <= 0) return init;
  refuse_in_capture(kernel);
  LaunchRange range(kernel);
  T r = thrust::transform_reduce(thrust::device, thrust::counting_iterator<int>(0),
                                 thrust::counting_iterator<int>(n), f, init, op);
  check_launch(kernel);
  return r;
}

// Writes the indices i in [0, n) where pred(i) holds, in order, to out;
// returns how many.
template <class Pred>
int select_indices(const char* kernel, int n, Pred pred, int* out) {
  if (n <= 0) return 0;
  refuse_in_capture(kernel);
  LaunchRange range(kernel);
  int* end = thrust::copy_if(thrust::device, thrust::counting_iterator<int>(0), thrust::counting_iterator<int>(n), out,
                             pred);
  check_launch(kernel);
  return int(end - out);
}

// What sort_pairs keeps between calls.
struct SortScratch {
  DeviceBuffer<uint32_t> keys;
  DeviceBuffer<int> values;
  DeviceBuffer<unsigned char> temp;
};

// Sorts the first n values by their keys (stably), all keys below
// 2^key_bits. On the GPU a CUB radix sort of just those bits, through the
// scratch's alternate arrays and with its temporary storage kept: Thrust's
// sort allocated and freed its own, and waited, on every call. The sorted
// arrays may come back in the other buffers (they are swapped), so take
// pointers into keys and values after the call.
inline void sort_pairs(const char* kernel, DeviceBuffer<uint32_t>& keys, DeviceBuffer<int>& values, int n,
                       int key_bits, SortScratch& scratch) {
  if (n <= 0) return;
  LaunchRange range(kernel);
#if defined(ARSIM_BACKEND_CUDA)
  scratch.keys.resize(keys.size());
  scratch.values.resize(values.size());
  cub::DoubleBuffer<uint32_t> k(keys.data(), scratch.keys.data());
  cub::DoubleBuffer<int> v(values.data(), scratch.values.data());
  std::size_t bytes = 0;
  const cudaStream_t stream = static_cast<cudaStream_t>(backend::launch_stream());
  cub::DeviceRadixSort::SortPairs(nullptr, bytes, k, v, n, 0, key_bits, stream);
  if (scratch.temp.size() < bytes) scratch.temp.resize(bytes);
  cub::DeviceRadixSort::SortPairs(scratch.temp.data(), bytes, k, v, n, 0, key_bits, stream);
  check_launch(kernel);
  if (k.Current() != keys.data()) std::swap(keys, scratch.keys);
  if (v.Current() != values.data()) std::swap(values, scratch.values);
#else
  (void)key_bits;
  (void)scratch;
  uint32_t* key_data = keys.data();
  int* value_data = values.data();
  if (auto* recording = backend::launch_recording()) {
    recording->push_back([key_data, value_data, n] {
      thrust::stable_sort_by_key(thrust::device, key_data, key_data + n, value_data);
    });
    return;
  }
  thrust::stable_sort_by_key(thrust::device, key_data, key_data + n, value_data);
#endif
}

// Exclusive prefix sum in place over raw backend memory; returns the total.
template <class T>
T exclusive_scan_total(const char* kernel, T* data, int n) {
  if (n <= 0) return T(0);
  refuse_in_capture(kernel);
  T last{};
  backend::copy_to_host(&last, data + n - 1, sizeof(T));
  thrust::exclusive_scan(thrust::device, data, data + n, data);
  check_launch(kernel);
  T after{};
  backend::copy_to_host(&after, data + n - 1, sizeof(T));
  return after + last;
}

}  // namespace arsim
