#include "launch_graph_kernels.h"

#include "core/atomic.h"
#include "core/parallel.h"

namespace arsim::test {

void add_one(int* values, int n) {
  parallel_for("add_one", n, [=] ARSIM_DEVICE_LAMBDA(int i) { values[i] += 1; });
}

void count_towards(int* counter, int* again, int limit) {
  parallel_for("count_towards", 1, [=] ARSIM_DEVICE_LAMBDA(int) {
    *counter += 1;
    *again = *counter < limit ? 1 : 0;
  });
}

namespace {
PhaseTable chain_table;
DeviceBuffer<int> chain_element_phase, chain_phase_first, chain_phase_width;
}  // namespace

void set_chain_of_phases(const std::vector<int>& widths) {
  std::vector<PhaseSpan> spans;
  std::vector<int> element_phase, first;
  for (std::size_t p = 0; p < widths.size(); ++p) {
    first.push_back(int(element_phase.size()));
    spans.push_back(PhaseSpan{first.back(), widths[p]});
    element_phase.insert(element_phase.end(), std::size_t(widths[p]), int(p));
  }
  chain_table.assign(std::move(spans));
  chain_element_phase.upload(element_phase);
  chain_phase_first.upload(first);
  chain_phase_width.upload(widths);
}

int chain_of_phases(int* values) {
  const int* element_phase = chain_element_phase.data();
  const int* phase_first = chain_phase_first.data();
  const int* phase_width = chain_phase_width.data();
  return parallel_phases("chain_of_phases", chain_table, [=] ARSIM_DEVICE_LAMBDA(int e) {
    const int phase = element_phase[e];
    if (phase == 0) {
      values[e] = 1;
      return;
    }
    const int k = e - phase_first[phase];
    values[e] = values[phase_first[phase - 1] + (k + 1) % phase_width[phase - 1]] + 1;
  });
}

namespace {
struct StagedChain {
  using Item = int;
  int* values;
  const int* element_phase;
  const int* phase_first;
  const int* phase_width;
  ARSIM_HD int load(int i) const { return values[i]; }
  ARSIM_HD void store(int i, const int& value) const { values[i] = value; }
  template <class Stage>
  ARSIM_HD void operator()(int e, const Stage& stage) const {
    const int phase = element_phase[e];
    if (phase == 0) {
      stage.set(e, 1);
      return;
    }
    const int k = e - phase_first[phase];
    stage.set(e, stage.get(phase_first[phase - 1] + (k + 1) % phase_width[phase - 1]) + 1);
  }
};
}  // namespace

int chain_of_staged_phases(int* values) {
  const StagedChain chain{values, chain_element_phase.data(), chain_phase_first.data(), chain_phase_width.data()};
  return parallel_staged_phases("chain_of_staged_phases", chain_table,
                                StagedSpan{0, int(chain_element_phase.size())}, chain);
}

namespace {
struct LaneTerms {
  float weight = 0.0f;
  int count = 0, bits = 0;
};
struct CombineTerms {
  ARSIM_HD LaneTerms operator()(const LaneTerms& a, const LaneTerms& b) const {
    return LaneTerms{a.weight + b.weight, a.count + b.count, a.bits | b.bits};
  }
};
}  // namespace

void lane_sums(int n, int most_lanes, float* weight, int* count, int* bits, int* disagreeing) {
  parallel_for_lanes("lane_sums", n, [=] ARSIM_DEVICE_LAMBDA(int k, const ItemLanes& lanes) {
    if (k % 5 == 4) {  // leaves before its lanes combine, beside items in the same warp that do
      if (lanes.leader()) count[k] = -1;
      return;
    }
    LaneTerms share;
    lanes.for_each(0, k % 40 + 1, [&](int i) {
      share.weight += float(i + 1);
      share.count += 1;
      share.bits |= 1 << (i % 8);
    });
    const LaneTerms total = lanes.combine(share, CombineTerms{});
    if (lanes.leader()) weight[k] = total.weight, count[k] = total.count, bits[k] = total.bits;
    // The leader's values are final once every lane has combined.
    const LaneTerms leader_total = lanes.combine(lanes.leader() ? total : LaneTerms{}, CombineTerms{});
    if (leader_total.weight != total.weight || leader_total.count != total.count || leader_total.bits != total.bits)
      atomic_add(disagreeing, 1);
  }, most_lanes);
}

void scatter_fixed_sums(const Vec3* terms, const int* target, int n, FixedVec3* sums) {
  parallel_for("scatter_fixed_sums", n, [=] ARSIM_DEVICE_LAMBDA(int i) { atomic_add(&sums[target[i]], terms[i]); });
}

}  // namespace arsim::test
