#pragma once
// Small kernels for the LaunchGraph tests (test_backend.cpp): host functions
// that launch through the launch helpers, built for the backend under test.
namespace arsim::test {

// values[i] += 1 for i in [0, n).
void add_one(int* values, int n);
// One launch: *counter += 1, then *again = (*counter < limit).
void count_towards(int* counter, int* again, int limit);

}  // namespace arsim::test
