#pragma once
// Per-stage wall-clock timing of a pipeline, synchronised with the backend so
// that asynchronous GPU work is charged to the stage that launched it.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <string>
#include <vector>

#include "core/backend.h"

namespace arsim {

struct StageSummary {
  std::size_t count = 0;
  double median_ms = 0, p95_ms = 0, p99_ms = 0, mean_ms = 0, max_ms = 0;
};

// Nearest-rank percentile of a sample (q in [0, 1]).
inline double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  std::size_t rank = std::size_t(std::ceil(q * double(v.size())));
  rank = rank > 0 ? rank - 1 : 0;
  return v[std::min(rank, v.size() - 1)];
}

inline double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// Milliseconds since t0 on the steady clock (no synchronisation: for stages
// that wait for their own work, as the renderer's read-back does).
inline double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

class StageTimes {
 public:
  void add(const std::string& stage, double ms) {
    if (!samples_.count(stage)) order_.push_back(stage);
    samples_[stage].push_back(ms);
  }
  StageSummary summary(const std::string& stage) const {
    StageSummary s;
    auto it = samples_.find(stage);
    if (it == samples_.end() || it->second.empty()) return s;
    const auto& v = it->second;
    s.count = v.size();
    s.median_ms = median(v);
    s.p95_ms = percentile(v, 0.95);
    s.p99_ms = percentile(v, 0.99);
    double sum = 0;
    for (double x : v) sum += x, s.max_ms = std::max(s.max_ms, x);
    s.mean_ms = sum / double(v.size());
    return s;
  }
  // Every sample of other's stages, after this one's.
  void merge(const StageTimes& other) {
    for (const auto& stage : other.stages())
      for (double ms : other.samples(stage)) add(stage, ms);
  }
  // Stages in the order they were first seen.
  const std::vector<std::string>& stages() const { return order_; }
  const std::vector<double>& samples(const std::string& stage) const { return samples_.at(stage); }
  void clear() {
    samples_.clear();
    order_.clear();
  }

 private:
  std::map<std::string, std::vector<double>> samples_;
  std::vector<std::string> order_;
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
