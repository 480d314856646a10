#include "launch_graph_kernels.h"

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
int chain_width = 1;
}  // namespace

void set_chain_of_phases(int phases, int width) {
  std::vector<PhaseSpan> spans;
  for (int p = 0; p < phases; ++p) spans.push_back(PhaseSpan{p * width, width});
  chain_table.assign(std::move(spans));
  chain_width = width;
}

int chain_of_phases(int* values) {
  const int width = chain_width;
  return parallel_phases("chain_of_phases", chain_table, [=] ARSIM_DEVICE_LAMBDA(int e) {
    const int phase = e / width, k = e % width;
    values[e] = phase == 0 ? 1 : values[(phase - 1) * width + (k + 1) % width] + 1;
  });
}

}  // namespace arsim::test
