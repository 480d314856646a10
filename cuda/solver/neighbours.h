#pragma once
// Fluid particles' neighbour lists, found once per substep (Macklin and
// Mueller 2013, Algorithm 1: neighbours of the predicted positions, before
// the solver iterations; here by the first iteration's density pass, which
// has to visit them anyway) and read by every later fluid pass of that
// substep: the density constraint and its position update in each
// iteration, then vorticity, cohesion and viscosity. Each of those would otherwise test the
// ~160 particles of the 27 cells around a particle to use the ~25 within the
// kernel radius.
//
// The list keeps what lies within the kernel radius plus a skin, so a pair
// that closes in during the iterations is still listed; the passes test the
// distance as before. The skin is thin, a twentieth of the radius (1 mm at
// 1 cm particles): a list lives one substep, whose iterations move a
// particle by its density corrections only, and a pair that closes in from
// farther than the skin still sits where the kernels have all but vanished
// (poly6 at 0.95 h is 0.1% of its peak, the spiky gradient 0.25% of its largest).
// Every pass reads the whole list: with a skin of 0.15 h it held half as many
// pairs again as lie within h. Rigid cells reach a fluid particle along the body's
// axes (pbd.h cell_weight), up to sqrt(3) kernel radii away, and are listed
// to that reach. A particle with more neighbours than fit (kMaxNeighbours - 1:
// the last slot is the scan's scratch) is marked and scans the grid instead,
// so nothing is lost.
#include <cstdint>

#include "core/hd.h"
#include "core/math.h"
#include "core/read_only.h"
#include "solver/grid.h"

namespace arsim::solver {

// Whether a neighbour loop skips, by a branch, a listed pair that adds
// nothing to its sums (the particle itself, a pair in the list's skin beyond
// the kernel radius). A CPU thread saves the pair's arithmetic. The threads
// of a GPU warp run in step, so a branch some of them take saves nothing and
// costs instructions of its own: there the pair's terms are computed, and
// come out zero.
#if defined(ARSIM_BACKEND_CUDA)
constexpr bool kSkipIdlePairs = false;
#else
constexpr bool kSkipIdlePairs = true;
#endif

struct NeighbourList {
  static constexpr int kMaxNeighbours = 64;
  static constexpr float kSkin = 0.05f;  // of the kernel radius
  static constexpr int kUseGrid = -1;    // count of a particle whose neighbours did not fit

  // Neighbour s of sorted particle k at index[s * stride + k]: the threads of
  // consecutive particles read consecutive words.
  int* index = nullptr;
  int* count = nullptr;
  int stride = 0;

  // Calls f(j) for every listed neighbour of k (k itself among them), or,
  // where the list did not fit, for every grid candidate around pk that the
  // list would have taken (accept(j), as in build): either way f sees only
  // particles the list's rule admits, and need not test for others.
  template <class Accept, class F>
  ARSIM_HD void for_each(int k, Vec3 pk, const GridView& grid, Accept&& accept, F&& f) const {
    const int c = count[k];
    if (c == kUseGrid) {
      grid.for_each_candidate(pk, [&](int j) {
        if (accept(j)) f(j);
      });
      return;
    }
    for (int s = 0; s < c; ++s) f(read_only(index + s * stride + k));
  }

  // The same through k's lanes (core/lanes.h): each lane calls f for its
  // share of the list, or of the grid's cells where the list did not fit;
  // a thread alone calls it for all, in the list's order.
  template <class Lanes, class Accept, class F>
  ARSIM_HD void for_each(const Lanes& lanes, int k, Vec3 pk, const GridView& grid, Accept&& accept, F&& f) const {
    if (lanes.alone()) {
      for_each(k, pk, grid, accept, f);
      return;
    }
    const int c = count[k];
    if (c == kUseGrid) {
      grid.for_each_candidate(lanes, pk, [&](int j) {
        if (accept(j)) f(j);
      });
      return;
    }
    lanes.for_each(0, c, [&](int s) { f(read_only(index + s * stride + k)); });
  }

  // Stores k's neighbours among the grid candidates: accept(j) says which
  // ones, in the grid's order (so sums over the list add in the same order
  // as sums over the grid). visit(j) is then called on each, so that the
  // first pass of a substep runs as the list is found. The scan of the ~160
  // candidates does not branch on accept (one in four is taken: a branch
  // mispredicts), and the pass visits the list after it, not each
  // neighbour as it is found: on the GPU the threads of a warp would
  // otherwise run the pass's body for every candidate any of them took.
  template <class Accept, class Visit>
  ARSIM_HD void build(int k, Vec3 pk, const GridView& grid, Accept&& accept, Visit&& visit) const {
    int c = 0;
    grid.for_each_candidate(pk, [&](int j) {
      const bool take = accept(j);
      // Slot c is past the list's end until a candidate is taken into it; the
      // last slot is never part of a list, so the scan may write it freely
      // once the list is full (and then has overflowed).
      int* slot = &index[(c < kMaxNeighbours ? c : kMaxNeighbours - 1) * stride + k];
#if defined(ARSIM_BACKEND_CUDA)
      if (take) *slot = j;  // predicated
#else
      *slot = j;
#endif
      c += take ? 1 : 0;
    });
    if (c >= kMaxNeighbours) {
      count[k] = kUseGrid;
      grid.for_each_candidate(pk, [&](int j) {
        if (accept(j)) visit(j);
      });
      return;
    }
    count[k] = c;
    for (int s = 0; s < c; ++s) visit(index[s * stride + k]);
  }
  // Marks k as having no list (it scans the grid).
  ARSIM_HD void skip(int k) const { count[k] = kUseGrid; }
};

}  // namespace arsim::solver
