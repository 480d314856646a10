#include "source/capture.h"

#include <algorithm>

namespace arsim::source {

uint64_t unix_now_ns() {
  return uint64_t(
      std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
          .count());
}

CapturedSource::CapturedSource(std::unique_ptr<RgbdSource> source)
    : source_(std::move(source)), paced_(!source_->is_live()) {
  start();
}

CapturedSource::~CapturedSource() { stop(); }

std::string CapturedSource::describe() const {
  return source_->describe() + (paced_ ? " (at its recorded pace, " : " (") + "captured on its own thread)";
}

void CapturedSource::start() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = false;
  }
  thread_ = std::thread([this] { run(); });
}

void CapturedSource::stop() {
  request_stop();
  if (thread_.joinable()) thread_.join();
}

void CapturedSource::run() {
  using Clock = std::chrono::steady_clock;
  std::optional<double> first_timestamp;
  Clock::time_point started;
  for (;;) {
    SourceStep step;
    try {
      step = source_->next();
    } catch (...) {
      std::lock_guard<std::mutex> lock(mutex_);
      error_ = std::current_exception();
      waiting_.push_back(SourceStep::end());
      ready_.notify_all();
      return;
    }
    if (step.kind == SourceStep::Kind::Frame) {
      if (paced_) {
        // The frame is released when its time since the first has passed.
        if (!first_timestamp) first_timestamp = step.frame.timestamp, started = Clock::now();
        const auto due = started + std::chrono::duration_cast<Clock::duration>(
                                       std::chrono::duration<double>(step.frame.timestamp - *first_timestamp));
        std::unique_lock<std::mutex> lock(mutex_);
        if (ready_.wait_until(lock, due, [&] { return stopping_; })) return;
      }
      step.frame.received_unix_ns = unix_now_ns();
    }
    std::lock_guard<std::mutex> lock(mutex_);
    if (stopping_) return;
    const bool end = step.kind == SourceStep::Kind::End;
    if (step.kind == SourceStep::Kind::Frame) {
      const auto waiting_frame = std::find_if(waiting_.begin(), waiting_.end(),
                                              [](const SourceStep& s) { return s.kind == SourceStep::Kind::Frame; });
      if (waiting_frame != waiting_.end()) waiting_.erase(waiting_frame), dropped_.fetch_add(1);
    }
    waiting_.push_back(std::move(step));
    ready_.notify_all();
    if (end) return;
  }
}

SourceStep CapturedSource::next() {
  std::unique_lock<std::mutex> lock(mutex_);
  ready_.wait(lock, [&] { return !waiting_.empty() || stopping_; });
  if (waiting_.empty()) return SourceStep::end();
  SourceStep step = std::move(waiting_.front());
  if (step.kind == SourceStep::Kind::End) {
    // The end stays, for every later call.
    if (error_) std::rethrow_exception(error_);
    return SourceStep::end();
  }
  waiting_.pop_front();
  return step;
}

void CapturedSource::rewind() {
  stop();
  {
    std::lock_guard<std::mutex> lock(mutex_);
    waiting_.clear();
    error_ = nullptr;
  }
  source_->rewind();
  start();
}

void CapturedSource::request_stop() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = true;
  }
  ready_.notify_all();
  source_->request_stop();
}

}  // namespace arsim::source
