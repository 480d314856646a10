#pragma once
// Tests that involve sockets or other processes wait for what they need to
// have happened, never for a fixed time: on a loaded machine anything takes
// longer, and a sleep long enough there makes every other run slow.
#include <chrono>
#include <thread>

namespace arsim::test {

// Polls `condition` until it holds (true) or `deadline` has passed (false,
// after a last look). A condition that blocks by itself (a receive with a
// timeout) can poll with an interval of 0.
template <class F>
bool wait_until(F condition, std::chrono::milliseconds deadline,
                std::chrono::milliseconds interval = std::chrono::milliseconds(10)) {
  const auto end = std::chrono::steady_clock::now() + deadline;
  for (;;) {
    if (condition()) return true;
    if (std::chrono::steady_clock::now() >= end) return false;
    if (interval.count() > 0) std::this_thread::sleep_for(interval);
  }
}

}  // namespace arsim::test
