#pragma once
// Per-stage wall-clock timing of a pipeline, synchronised with the backend so
// that asynchronous GPU work is charged to the stage that launched it.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <random>
#include <string>
#include <vector>

#include "core/backend.h"

namespace arsim {

struct StageSummary {
  std::size_t count = 0;
  double median_ms = 0, p95_ms = 0, p99_ms = 0, mean_ms = 0, max_ms = 0;
};

// Nearest-rank percentile of a sorted, non-empty sample (q in [0, 1]).
inline double percentile_of_sorted(const std::vector<double>& sorted, double q) {
  std::size_t rank = std::size_t(std::ceil(q * double(sorted.size())));
  rank = rank > 0 ? rank - 1 : 0;
  return sorted[std::min(rank, sorted.size() - 1)];
}

// The median of a sorted, non-empty sample (the mean of the middle two of an even count).
inline double median_of_sorted(const std::vector<double>& sorted) {
  const std::size_t n = sorted.size();
  return n % 2 ? sorted[n / 2] : 0.5 * (sorted[n / 2 - 1] + sorted[n / 2]);
}

// Nearest-rank percentile of a sample (q in [0, 1]).
inline double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return percentile_of_sorted(v, q);
}

inline double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return median_of_sorted(v);
}

// Milliseconds since t0 on the steady clock (no synchronisation: for stages
// that wait for their own work, as the renderer's read-back does).
inline double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

// Each stage's count, mean, maximum and last sample are exact. Its samples
// are kept up to kKeptSamples (a quarter of an hour of frames at 30 Hz);
// past that, a uniform sample of all of them is kept in that space
// (reservoir sampling, Vitter's algorithm R), so a server that runs for days
// holds a bounded amount and its percentiles are still the whole run's,
// estimated from kKeptSamples values.
class StageTimes {
 public:
  static constexpr std::size_t kKeptSamples = 1 << 15;

  void add(const std::string& stage, double ms) {
    auto [it, fresh] = stages_.try_emplace(stage);
    if (fresh) order_.push_back(stage);
    Stage& s = it->second;
    ++s.count;
    s.sum += ms;
    s.max = s.count == 1 ? ms : std::max(s.max, ms);
    s.last = ms;
    if (s.kept.size() < kKeptSamples) {
      s.kept.push_back(ms);
    } else {
      const std::size_t j = std::size_t(random_() % s.count);
      if (j < kKeptSamples) s.kept[j] = ms;
    }
  }
  StageSummary summary(const std::string& stage) const {
    StageSummary s;
    auto it = stages_.find(stage);
    if (it == stages_.end() || it->second.count == 0) return s;
    const Stage& st = it->second;
    s.count = st.count;
    // One sorted copy for the three, in storage each thread keeps: a server
    // summarises every stage once a second, and a fresh copy of up to 256 KB
    // each time is the kind of churn that grows a long run's heap.
    thread_local std::vector<double> sorted;
    sorted.assign(st.kept.begin(), st.kept.end());
    std::sort(sorted.begin(), sorted.end());
    s.median_ms = median_of_sorted(sorted);
    s.p95_ms = percentile_of_sorted(sorted, 0.95);
    s.p99_ms = percentile_of_sorted(sorted, 0.99);
    s.mean_ms = st.sum / double(st.count);
    s.max_ms = st.max;
    return s;
  }
  // Nearest-rank percentile of the stage's samples (q in [0, 1]; 0 for a
  // stage never timed).
  double percentile_ms(const std::string& stage, double q) const {
    auto it = stages_.find(stage);
    return it == stages_.end() ? 0.0 : percentile(it->second.kept, q);
  }
  // The stage's latest sample (0 for a stage never timed).
  double last(const std::string& stage) const {
    auto it = stages_.find(stage);
    return it == stages_.end() ? 0.0 : it->second.last;
  }
  // other's stages into this one's: a stage in both gets other's kept
  // samples after its own, and other's count, sum and maximum.
  void merge(const StageTimes& other) {
    for (const auto& stage : other.stages()) {
      const Stage& from = other.stages_.at(stage);
      for (double ms : from.kept) add(stage, ms);
      Stage& to = stages_.at(stage);
      to.count += from.count - from.kept.size();
      to.sum += from.sum - sum_of(from.kept);
      to.max = std::max(to.max, from.max);
      to.last = from.last;
    }
  }
  // Stages in the order they were first seen.
  const std::vector<std::string>& stages() const { return order_; }
  void clear() {
    stages_.clear();
    order_.clear();
  }

 private:
  struct Stage {
    std::vector<double> kept;
    std::size_t count = 0;
    double sum = 0, max = 0, last = 0;
  };
  static double sum_of(const std::vector<double>& v) {
    double sum = 0;
    for (double x : v) sum += x;
    return sum;
  }
  std::map<std::string, Stage> stages_;
  std::vector<std::string> order_;
  std::minstd_rand random_;  // fixed seed: the same samples give the same summary
};

// Times one stage: synchronises the backend at the start and at the end.
class ScopedStage {
 public:
  ScopedStage(StageTimes& times, std::string stage) : times_(times), stage_(std::move(stage)) {
    backend::synchronize();
    start_ = std::chrono::steady_clock::now();
  }
  ~ScopedStage() {
    try {
      backend::synchronize();
    } catch (...) {
      // A failed kernel reports itself at the next launch or copy; a timer
      // must not terminate the program from a destructor.
    }
    times_.add(stage_, ms_since(start_));
  }
  ScopedStage(const ScopedStage&) = delete;
  ScopedStage& operator=(const ScopedStage&) = delete;

 private:
  StageTimes& times_;
  std::string stage_;
  std::chrono::steady_clock::time_point start_;
};

}  // namespace arsim
