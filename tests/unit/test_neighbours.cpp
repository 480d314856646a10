// The fluid passes' neighbour lists (solver/neighbours.h) against a brute
// force search, on a hand-built neighbour grid (solver/grid.h).
#include <gtest/gtest.h>

#include <algorithm>
#include <numeric>
#include <random>
#include <set>
#include <vector>

#include "solver/neighbours.h"

using namespace arsim;
using namespace arsim::solver;

namespace {

// Particles sorted by cell key, with the grid's start/end table, as
// build_grid() lays them out.
struct HostGrid {
  std::vector<Vec3> p;
  std::vector<int> start, end;
  GridView view;

  HostGrid(std::vector<Vec3> points, float cell) : p(std::move(points)) {
    const uint32_t size = 1024;
    GridView g{nullptr, nullptr, size - 1, 1.0f / cell};
    std::vector<int> order(p.size());
    std::iota(order.begin(), order.end(), 0);
    std::stable_sort(order.begin(), order.end(),
                     [&](int a, int b) { return g.hash(g.cell_of(p[a])) < g.hash(g.cell_of(p[b])); });
    std::vector<Vec3> sorted;
    for (int i : order) sorted.push_back(p[i]);
    p = sorted;
    start.assign(size, -1);
    end.assign(size, 0);
    for (int k = 0; k < int(p.size()); ++k) {
      const uint32_t key = g.hash(g.cell_of(p[k]));
      if (start[key] < 0) start[key] = k;
      end[key] = k + 1;
    }
    view = GridView{start.data(), end.data(), size - 1, 1.0f / cell};
  }
};

struct HostList {
  std::vector<int> index, count;
  NeighbourList view;
  explicit HostList(int n) : index(std::size_t(n) * NeighbourList::kMaxNeighbours, -1), count(n, 0) {
    view = NeighbourList{index.data(), count.data(), n};
  }
};

}  // namespace

TEST(NeighbourList, HoldsExactlyTheParticlesWithinReachInGridOrder) {
  const float cell = 0.02f, reach = cell * (1.0f + NeighbourList::kSkin) * 0.85f;
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-0.05f, 0.05f);
  std::vector<Vec3> pts;
  for (int i = 0; i < 700; ++i) pts.push_back(Vec3{u(rng), u(rng), u(rng)});
  HostGrid g(pts, cell);
  const int n = int(g.p.size());
  HostList l(n);
  std::vector<std::vector<int>> visited_by_build(static_cast<std::size_t>(n));
  for (int k = 0; k < n; ++k)
    l.view.build(
        k, g.p[k], g.view,
        [&](int j) {
          const Vec3 d = g.p[k] - g.p[j];
          return dot(d, d) < reach * reach;
        },
        [&](int j) { visited_by_build[std::size_t(k)].push_back(j); });
  int listed = 0;
  for (int k = 0; k < n; ++k) {
    ASSERT_NE(l.count[k], NeighbourList::kUseGrid) << k;
    std::set<int> brute;
    for (int j = 0; j < n; ++j) {
      const Vec3 d = g.p[k] - g.p[j];
      if (dot(d, d) < reach * reach) brute.insert(j);
    }
    std::vector<int> from_list, from_grid;
    auto within = [&](int j) {
      const Vec3 d = g.p[k] - g.p[j];
      return dot(d, d) < reach * reach;
    };
    l.view.for_each(k, g.p[k], g.view, within, [&](int j) { from_list.push_back(j); });
    g.view.for_each_candidate(g.p[k], [&](int j) {
      if (brute.count(j)) from_grid.push_back(j);
    });
    ASSERT_EQ(std::set<int>(from_list.begin(), from_list.end()), brute) << "particle " << k;
    ASSERT_EQ(from_list, from_grid) << "the list must keep the grid's order, particle " << k;
    // The pass that finds the list visits what it found, in the same order.
    ASSERT_EQ(visited_by_build[std::size_t(k)], from_grid) << "particle " << k;
    listed += int(from_list.size());
  }
  EXPECT_GT(listed, 5 * n);  // a real neighbourhood, not a handful of pairs
}

TEST(NeighbourList, ACrowdThatDoesNotFitFallsBackToTheGrid) {
  const float cell = 0.02f;
  std::vector<Vec3> pts;
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 5; ++j)
      for (int k = 0; k < 5; ++k) pts.push_back(Vec3{i * 0.002f, j * 0.002f, k * 0.002f});  // 125 in 1 cm^3
  pts.push_back(Vec3{0.09f, 0.09f, 0.09f});  // alone, four cells away
  HostGrid g(pts, cell);
  const int n = int(g.p.size());
  HostList l(n);
  auto near = [&](int k, int j) {
    const Vec3 d = g.p[k] - g.p[j];
    return dot(d, d) < 0.02f * 0.02f;  // the whole crowd, 14 mm across
  };
  std::vector<std::vector<int>> visited_by_build(static_cast<std::size_t>(n));
  for (int k = 0; k < n; ++k)
    l.view.build(k, g.p[k], g.view, [&](int j) { return near(k, j); },
                 [&](int j) { visited_by_build[std::size_t(k)].push_back(j); });
  int crowded = 0;
  for (int k = 0; k < n; ++k) {
    // Listed or not, a particle visits the same neighbours: those the rule admits.
    std::vector<int> visited, admitted;
    l.view.for_each(k, g.p[k], g.view, [&](int j) { return near(k, j); }, [&](int j) { visited.push_back(j); });
    g.view.for_each_candidate(g.p[k], [&](int j) {
      if (near(k, j)) admitted.push_back(j);
    });
    EXPECT_EQ(visited, admitted) << k;
    EXPECT_EQ(visited_by_build[std::size_t(k)], admitted) << k;
    crowded += l.count[k] == NeighbourList::kUseGrid;
  }
  EXPECT_EQ(crowded, 125);
}

// A list filled to its last slot, with candidates the rule rejects scanned
// after it: they must not take the place of the last one taken.
TEST(NeighbourList, AFullListKeepsItsLastNeighbour) {
  const float cell = 0.02f;
  std::vector<Vec3> pts;
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 5; ++j)
      for (int k = 0; k < 6; ++k) pts.push_back(Vec3{i * 0.002f, j * 0.002f, k * 0.002f});  // 150, one cell
  HostGrid g(pts, cell);
  const int n = int(g.p.size());
  for (int taken = NeighbourList::kMaxNeighbours - 2; taken <= NeighbourList::kMaxNeighbours + 1; ++taken) {
    HostList l(n);
    auto rule = [&](int j) { return j < taken; };  // the first `taken` of the cell, then only rejects
    std::vector<int> visited_by_build, visited, admitted;
    l.view.build(0, g.p[0], g.view, rule, [&](int j) { visited_by_build.push_back(j); });
    l.view.for_each(0, g.p[0], g.view, rule, [&](int j) { visited.push_back(j); });
    g.view.for_each_candidate(g.p[0], [&](int j) {
      if (rule(j)) admitted.push_back(j);
    });
    ASSERT_EQ(int(admitted.size()), taken);
    EXPECT_EQ(visited_by_build, admitted) << taken << " taken";
    EXPECT_EQ(visited, admitted) << taken << " taken";
    EXPECT_EQ(l.count[0] == NeighbourList::kUseGrid, taken >= NeighbourList::kMaxNeighbours) << taken << " taken";
  }
}
