#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numeric>
#include <random>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "core/buffer.h"
#include "core/image.h"
#include "core/stage_timer.h"
#include "launch_graph_kernels.h"

using namespace arsim;

TEST(DeviceBuffer, UploadDownloadRoundTrip) {
  std::vector<float> host(1000);
  std::iota(host.begin(), host.end(), -3.5f);
  DeviceBuffer<float> buf;
  buf.upload(host);
  ASSERT_EQ(buf.size(), 1000u);
  EXPECT_EQ(buf.download(), host);
  buf.fill_zero();
  for (float v : buf.download()) EXPECT_EQ(v, 0.0f);
}

TEST(DeviceBuffer, MoveLeavesSourceEmpty) {
  DeviceBuffer<int> a(16);
  int* p = a.data();
  DeviceBuffer<int> b(std::move(a));
  EXPECT_EQ(b.data(), p);
  EXPECT_EQ(b.size(), 16u);
  EXPECT_TRUE(a.empty());
  EXPECT_EQ(a.data(), nullptr);
}

TEST(DeviceBuffer, MemoryUseCountsTheBytesBuffersHold) {
  const std::size_t before = backend::memory_use().buffer_bytes;
  {
    DeviceBuffer<float> a(1000);
    DeviceBuffer<uint64_t> b(10);
    EXPECT_EQ(backend::memory_use().buffer_bytes, before + 4000 + 80);
    a.resize(250);  // a resize releases the old array
    EXPECT_EQ(backend::memory_use().buffer_bytes, before + 1000 + 80);
    DeviceBuffer<float> moved = std::move(a);  // a move holds the same bytes
    EXPECT_EQ(backend::memory_use().buffer_bytes, before + 1000 + 80);
    b = DeviceBuffer<uint64_t>(3);  // an assignment releases what it replaces
    EXPECT_EQ(backend::memory_use().buffer_bytes, before + 1000 + 24);
  }
  EXPECT_EQ(backend::memory_use().buffer_bytes, before);
}

TEST(DeviceImage, ViewIndexesRowMajor) {
  DeviceImage<int> img(4, 3);
  std::vector<int> host(12);
  std::iota(host.begin(), host.end(), 0);
  img.buffer().upload(host);
  EXPECT_EQ(img.width(), 4);
  EXPECT_EQ(img.height(), 3);
  EXPECT_EQ(img.view().size(), 12);
}

TEST(StageTimes, MedianAndNearestRankPercentile) {
  StageTimes t;
  for (int i = 1; i <= 20; ++i) t.add("x", double(i));
  const StageSummary s = t.summary("x");
  EXPECT_EQ(s.count, 20u);
  EXPECT_DOUBLE_EQ(s.median_ms, 10.5);
  EXPECT_DOUBLE_EQ(s.p95_ms, 19.0);  // ceil(0.95 * 20) = 19th value
  EXPECT_DOUBLE_EQ(s.mean_ms, 10.5);
  EXPECT_DOUBLE_EQ(s.max_ms, 20.0);
  EXPECT_EQ(t.summary("missing").count, 0u);
}

// A server timing every frame for days holds a bounded sample per stage, and
// its percentiles stay the whole run's: a run whose first half took 1 ms a
// frame and whose second half 3 ms has its median between the two and its
// p95 at 3, not the last window's.
TEST(StageTimes, KeepsABoundedUniformSampleOfALongRun) {
  StageTimes t;
  const std::size_t n = 10 * StageTimes::kKeptSamples;
  for (std::size_t i = 0; i < n; ++i) t.add("frame", i < n / 2 ? 1.0 : 3.0);
  t.add("frame", 50.0);
  const StageSummary s = t.summary("frame");
  EXPECT_EQ(s.count, n + 1);
  EXPECT_DOUBLE_EQ(s.max_ms, 50.0);
  EXPECT_NEAR(s.mean_ms, 2.0, 1e-3);
  EXPECT_DOUBLE_EQ(t.last("frame"), 50.0);
  EXPECT_DOUBLE_EQ(s.p95_ms, 3.0);
  // The kept sample holds each half of the run in equal shares (within
  // 0.3%, one standard deviation at 32768): percentiles 1 to 50 are the first
  // half's 1 ms, 51 to 99 the second's 3 ms, give or take one.
  int ones = 0;
  for (int q = 1; q < 100; ++q) ones += t.percentile_ms("frame", q / 100.0) == 1.0;
  EXPECT_NEAR(ones, 50, 1);
  StageTimes copy;
  copy.merge(t);
  EXPECT_EQ(copy.summary("frame").count, n + 1);
  EXPECT_NEAR(copy.summary("frame").mean_ms, 2.0, 1e-3);
  EXPECT_DOUBLE_EQ(copy.summary("frame").max_ms, 50.0);
}

// --- LaunchGraph: a frame's launches captured once and replayed ---------------

TEST(LaunchGraph, ACaptureRecordsWithoutRunningAndEachLaunchRunsItAll) {
  DeviceBuffer<int> values(100);
  values.fill_zero();
  backend::LaunchGraph graph;
  EXPECT_TRUE(graph.empty());
  graph.capture([&] {
    EXPECT_TRUE(backend::LaunchGraph::capturing());
    test::add_one(values.data(), 100);
    test::add_one(values.data(), 50);
  });
  EXPECT_FALSE(backend::LaunchGraph::capturing());
  EXPECT_FALSE(graph.empty());
  for (int v : values.download()) EXPECT_EQ(v, 0) << "the capture ran a launch";
  for (int replay = 0; replay < 3; ++replay) graph.launch();
  const std::vector<int> after = values.download();
  for (int i = 0; i < 100; ++i) EXPECT_EQ(after[std::size_t(i)], i < 50 ? 6 : 3) << i;
}

TEST(LaunchGraph, AFillIsRecordedInOrderWithTheKernels) {
  DeviceBuffer<int> values(10);
  values.fill_zero();
  backend::LaunchGraph graph;
  graph.capture([&] {
    test::add_one(values.data(), 10);
    values.fill_zero();
    test::add_one(values.data(), 5);
  });
  graph.launch();
  graph.launch();
  const std::vector<int> after = values.download();
  for (int i = 0; i < 10; ++i) EXPECT_EQ(after[std::size_t(i)], i < 5 ? 1 : 0) << i;
}

TEST(LaunchGraph, ALoopRunsItsBodyUntilTheDeviceClearsTheFlag) {
  DeviceBuffer<int> counter(1), again(1);
  for (const int limit : {4, 1, 100}) {
    // Runs while counter < limit: 4 runs, 1 run (a body always runs once),
    // and at most max_runs = 10 however long the flag stays set.
    const int expected = std::min(limit, 10);
    counter.fill_zero();
    backend::LaunchGraph::loop(10, again.data(), [&] { test::count_towards(counter.data(), again.data(), limit); });
    EXPECT_EQ(counter.download()[0], expected) << "outside a capture, limit " << limit;

    backend::LaunchGraph graph;
    graph.capture([&] {
      counter.fill_zero();
      backend::LaunchGraph::loop(10, again.data(), [&] { test::count_towards(counter.data(), again.data(), limit); });
    });
    EXPECT_EQ(counter.download()[0], expected) << "the capture ran the loop";
    for (int replay = 0; replay < 2; ++replay) {
      graph.launch();
      EXPECT_EQ(counter.download()[0], expected) << "replay " << replay << ", limit " << limit;
    }
  }
}

// Phases (Gauss-Seidel by colour): each sees every write of the one before,
// small phases (one launch for many on the GPU), large ones (a launch each),
// the two mixed, more phases than one launch holds, inside a capture, and
// with the values staged (in shared memory where they fit, on the GPU).
TEST(ParallelPhases, EachPhaseSeesAllThePhaseBeforeItWrote) {
  const std::vector<std::vector<int>> shapes = {std::vector<int>(31, 300), std::vector<int>(3, 5000),
                                                std::vector<int>(600, 7), {1},
                                                {300, 5000, 7, 7, 2000, 1, 300, 1024, 1025}};
  for (const std::vector<int>& widths : shapes) {
    std::vector<int> expected;
    for (std::size_t p = 0; p < widths.size(); ++p) expected.insert(expected.end(), std::size_t(widths[p]), int(p) + 1);
    const std::string shape = std::to_string(widths.size()) + " phases from " + std::to_string(widths.front());
    DeviceBuffer<int> values{expected.size()};
    values.fill_zero();
    test::set_chain_of_phases(widths);
    const int launches = test::chain_of_phases(values.data());
    EXPECT_GE(launches, 1);
    EXPECT_LE(launches, int(widths.size()));
    EXPECT_EQ(values.download(), expected) << shape;

    values.fill_zero();
    backend::LaunchGraph graph;
    graph.capture([&] { test::chain_of_phases(values.data()); });
    for (int v : values.download()) ASSERT_EQ(v, 0) << "the capture ran the phases";
    graph.launch();
    EXPECT_EQ(values.download(), expected) << "replayed, " << shape;

    // Staged: in a block's shared memory where the values fit (on the GPU).
    values.fill_zero();
    const int staged_launches = test::chain_of_staged_phases(values.data());
    EXPECT_GE(staged_launches, 1);
    EXPECT_LE(staged_launches, int(widths.size()));
    EXPECT_EQ(values.download(), expected) << "staged, " << shape;
    values.fill_zero();
    backend::LaunchGraph staged_graph;
    staged_graph.capture([&] { test::chain_of_staged_phases(values.data()); });
    staged_graph.launch();
    EXPECT_EQ(values.download(), expected) << "staged and replayed, " << shape;
  }
}

// Few items get a warp each on the GPU, more a smaller group of lanes each
// (16, 8, 2: several items to a warp), many a thread each, and a cap on the
// lanes holds however few the items: all give every item the sums of all its
// terms, the same on every lane, beside items of the same warp that left
// before combining.
TEST(ParallelForLanes, EachItemGetsItsLanesCombined) {
  const std::vector<std::pair<int, int>> shapes = {{1000, 32}, {10000, 32}, {20000, 32}, {100000, 32},
                                                   {300000, 32}, {1000, 16}, {1000, 4}};
  for (const auto& [n, most_lanes] : shapes) {
    DeviceBuffer<float> weight(static_cast<std::size_t>(n));
    DeviceBuffer<int> count(static_cast<std::size_t>(n)), bits(static_cast<std::size_t>(n)), disagreeing(1);
    disagreeing.fill_zero();
    test::lane_sums(n, most_lanes, weight.data(), count.data(), bits.data(), disagreeing.data());
    const std::vector<float> weights = weight.download();
    const std::vector<int> counts = count.download(), masks = bits.download();
    for (int k = 0; k < n; ++k) {
      if (k % 5 == 4) {
        ASSERT_EQ(counts[std::size_t(k)], -1) << "item " << k << " of " << n;
        continue;
      }
      const int terms = k % 40 + 1;
      ASSERT_EQ(counts[std::size_t(k)], terms) << "item " << k << " of " << n;
      ASSERT_EQ(weights[std::size_t(k)], float(terms * (terms + 1) / 2)) << "item " << k << " of " << n;
      ASSERT_EQ(masks[std::size_t(k)], terms >= 8 ? 0xff : (1 << terms) - 1) << "item " << k << " of " << n;
    }
    EXPECT_EQ(disagreeing.download()[0], 0) << n << " items, at most " << most_lanes << " lanes";
  }
}

// Many threads adding into a few sums, as a cloth's triangles add their
// forces into shared corners: the sums are the same to the bit whatever the
// order of the terms (the order the threads arrive in is the backend's), and
// within a unit of the fixed point per term of the exact sum.
TEST(AtomicSums, FixedPointSumsDoNotDependOnTheOrderOfTheirTerms) {
  const int n = 200000, sums = 7;
  std::vector<Vec3> terms(n);
  std::vector<int> target(n);
  std::mt19937 rng(12345);
  std::uniform_real_distribution<float> unit(-1.0f, 1.0f), decades(-6.0f, 2.0f);
  for (int i = 0; i < n; ++i) {
    // Magnitudes from 1e-6 to 1e2, both signs: a float sum of these rounds
    // differently in every order.
    const float scale = std::pow(10.0f, decades(rng));
    terms[std::size_t(i)] = Vec3{unit(rng), unit(rng), unit(rng)} * scale;
    target[std::size_t(i)] = i % sums;
  }
  auto scatter = [&](const std::vector<Vec3>& t, const std::vector<int>& to) {
    DeviceBuffer<Vec3> d_terms;
    DeviceBuffer<int> d_target;
    d_terms.upload(t);
    d_target.upload(to);
    DeviceBuffer<FixedVec3> d_sums(sums);
    d_sums.fill_zero();
    test::scatter_fixed_sums(d_terms.data(), d_target.data(), n, d_sums.data());
    return d_sums.download();
  };
  const std::vector<FixedVec3> forward = scatter(terms, target);
  std::vector<Vec3> reversed_terms(terms.rbegin(), terms.rend());
  std::vector<int> reversed_target(target.rbegin(), target.rend());
  const std::vector<FixedVec3> reversed = scatter(reversed_terms, reversed_target);
  const std::vector<FixedVec3> again = scatter(terms, target);
  for (int s = 0; s < sums; ++s) {
    double exact[3] = {0, 0, 0};
    for (int i = s; i < n; i += sums) {
      exact[0] += terms[std::size_t(i)].x, exact[1] += terms[std::size_t(i)].y, exact[2] += terms[std::size_t(i)].z;
    }
    const FixedVec3& f = forward[std::size_t(s)];
    EXPECT_EQ(f.x, reversed[std::size_t(s)].x) << "sum " << s;
    EXPECT_EQ(f.y, reversed[std::size_t(s)].y) << "sum " << s;
    EXPECT_EQ(f.z, reversed[std::size_t(s)].z) << "sum " << s;
    EXPECT_EQ(f.x, again[std::size_t(s)].x) << "sum " << s;
    EXPECT_EQ(f.z, again[std::size_t(s)].z) << "sum " << s;
    // Each term rounds by at most half a unit (2^-41); the sum then by a
    // float's rounding of its value.
    const double units = double(n / sums + 1) * std::ldexp(1.0, -41);
    const Vec3 sum = to_vec3(f);
    EXPECT_NEAR(sum.x, exact[0], units + 1e-7 * std::fabs(exact[0])) << "sum " << s;
    EXPECT_NEAR(sum.y, exact[1], units + 1e-7 * std::fabs(exact[1])) << "sum " << s;
    EXPECT_NEAR(sum.z, exact[2], units + 1e-7 * std::fabs(exact[2])) << "sum " << s;
  }
  // A term beyond the limit is clamped rather than wrapping the sum round.
  EXPECT_FLOAT_EQ(to_vec3(FixedVec3{to_fixed(1e30f), to_fixed(-1e30f), 0}).x, kFixedLimit);
  EXPECT_FLOAT_EQ(to_vec3(FixedVec3{to_fixed(1e30f), to_fixed(-1e30f), 0}).y, -kFixedLimit);
}

TEST(LaunchGraph, WhatACaptureCannotHoldIsRefused) {
  DeviceBuffer<int> values(10);
  values.fill_zero();
  backend::LaunchGraph graph;
  // A copy to the host inside a capture would happen once, not at each replay.
  EXPECT_THROW(graph.capture([&] {
    test::add_one(values.data(), 10);
    values.download();
  }),
               std::logic_error);
  EXPECT_FALSE(backend::LaunchGraph::capturing());
  EXPECT_TRUE(graph.empty());
  EXPECT_THROW(graph.launch(), std::logic_error);
  // A resize would free memory a recorded launch holds.
  EXPECT_THROW(graph.capture([&] { values.resize(20); }), std::logic_error);
  EXPECT_EQ(values.size(), 10u);
  // After a refused capture the next one works.
  graph.capture([&] { test::add_one(values.data(), 10); });
  graph.launch();
  for (int v : values.download()) EXPECT_EQ(v, 1);
}
