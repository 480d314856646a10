#pragma once
// Small kernels for the LaunchGraph tests (test_backend.cpp): host functions
// that launch through the launch helpers, built for the backend under test.
#include <vector>

#include "core/atomic.h"
#include "core/math.h"

namespace arsim::test {

// values[i] += 1 for i in [0, n).
void add_one(int* values, int n);
// One launch: *counter += 1, then *again = (*counter < limit).
void count_towards(int* counter, int* again, int limit);

// Phases of widths[p] elements, one after another: element k of phase p sets
// its value to one more than element (k + 1) % widths[p - 1] of phase p - 1
// (phase 0 to 1), so every value is its phase's number plus one only if each
// phase saw all the writes of the one before. The phases are set outside a
// capture (their tables are uploaded), then run; running returns the
// launches it took.
void set_chain_of_phases(const std::vector<int>& widths);
int chain_of_phases(int* values);
// The same chain with every value staged (parallel_staged_phases).
int chain_of_staged_phases(int* values);

// Item k of n (parallel_for_lanes, at most most_lanes lanes an item) sums,
// over its lanes, the terms i = 0 .. k % 40 of (i + 1, 1, bit i % 8): it
// writes the sums to weight[k], count[k] and bits[k], and each lane whose
// combined sums differ from the leader's adds one to *disagreeing. Every
// fifth item (k % 5 == 4) leaves at once, writing count[k] = -1.
void lane_sums(int n, int most_lanes, float* weight, int* count, int* bits, int* disagreeing);

// Adds terms[i] to sums[target[i]] for i in [0, n), all at once (atomic
// fixed-point sums).
void scatter_fixed_sums(const Vec3* terms, const int* target, int n, FixedVec3* sums);

}  // namespace arsim::test
