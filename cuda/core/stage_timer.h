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

// A long series of values held in bounded space: its count, mean, maximum
// and last value exactly, its values up to kKept (a quarter of an hour of
// frames at 30 Hz) and past that a uniform sample of all of them in that
// space (reservoir sampling, Vitter's algorithm R), so a server that runs for
// days holds a bounded amount and its percentiles are still the whole run's,
// estimated from kKept values.
class BoundedSample {
 public:
  static constexpr std::size_t kKept = 1 << 15;

  void add(double value) {
    ++count_;
    sum_ += value;
    max_ = count_ == 1 ? value : std::max(max_, value);
    last_ = value;
    if (kept_.size() < kKept) {
      kept_.push_back(value);
    } else {
      const std::size_t j = std::size_t(random_() % count_);
      if (j < kKept) kept_[j] = value;
    }
  }
  // other's values after this one's: its kept values added, its count, sum
  // and maximum taken whole.
  void merge(const BoundedSample& other) {
    double kept_sum = 0;
    for (double v : other.kept_) add(v), kept_sum += v;
    count_ += other.count_ - other.kept_.size();
    sum_ += other.sum_ - kept_sum;
    max_ = std::max(max_, other.max_);
    last_ = other.last_;
  }
  // Median, p95 and p99 (nearest rank) of the kept values, the exact count,
  // mean and maximum; all 0 for an empty series.
  StageSummary summary() const {
    StageSummary s;
    if (count_ == 0) return s;
    s.count = count_;
    // One sorted copy for the three, in storage each thread keeps: a server
    // summarises every stage once a second, and a fresh copy of up to 256 KB
    // each time is the kind of churn that grows a long run's heap.
    thread_local std::vector<double> sorted;
    sorted.assign(kept_.begin(), kept_.end());
    std::sort(sorted.begin(), sorted.end());
    s.median_ms = median_of_sorted(sorted);
    s.p95_ms = percentile_of_sorted(sorted, 0.95);
    s.p99_ms = percentile_of_sorted(sorted, 0.99);
    s.mean_ms = sum_ / double(count_);
    s.max_ms = max_;
    return s;
  }
  // Nearest-rank percentile of the kept values (q in [0, 1]; 0 when empty).
  double percentile(double q) const { return arsim::percentile(kept_, q); }
  double median() const { return arsim::median(kept_); }
  double last() const { return last_; }
  std::size_t count() const { return count_; }

 private:
  std::vector<double> kept_;
  std::size_t count_ = 0;
  double sum_ = 0, max_ = 0, last_ = 0;
  std::minstd_rand random_;  // fixed seed: the same values give the same summary
};

// Each stage's milliseconds as a BoundedSample, the stages in the order they
// were first seen.
class StageTimes {
 public:
  static constexpr std::size_t kKeptSamples = BoundedSample::kKept;

  void add(const std::string& stage, double ms) {
    auto [it, fresh] = stages_.try_emplace(stage);
    if (fresh) order_.push_back(stage);
    it->second.add(ms);
  }
  StageSummary summary(const std::string& stage) const {
    auto it = stages_.find(stage);
    return it == stages_.end() ? StageSummary{} : it->second.summary();
  }
  // Nearest-rank percentile of the stage's samples (q in [0, 1]; 0 for a
  // stage never timed).
  double percentile_ms(const std::string& stage, double q) const {
    auto it = stages_.find(stage);
    return it == stages_.end() ? 0.0 : it->second.percentile(q);
  }
  // The stage's latest sample (0 for a stage never timed).
  double last(const std::string& stage) const {
    auto it = stages_.find(stage);
    return it == stages_.end() ? 0.0 : it->second.last();
  }
  // other's stages into this one's (BoundedSample::merge for a stage in both).
  void merge(const StageTimes& other) {
    for (const auto& stage : other.stages()) {
      auto [it, fresh] = stages_.try_emplace(stage);
      if (fresh) order_.push_back(stage);
      it->second.merge(other.stages_.at(stage));
    }
  }
  // Stages in the order they were first seen.
  const std::vector<std::string>& stages() const { return order_; }
  void clear() {
    stages_.clear();
    order_.clear();
  }

 private:
  std::map<std::string, BoundedSample> stages_;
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
