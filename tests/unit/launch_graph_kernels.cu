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

}  // namespace arsim::test
