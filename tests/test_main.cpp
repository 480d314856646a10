// Test entry point: on the CUDA backend without a GPU every test is skipped
// with a message saying so, instead of failing at the first allocation.
#include <gtest/gtest.h>

#include <cstdio>

#include "core/backend.h"

namespace {

class BackendEnvironment : public ::testing::Environment {
 public:
  void SetUp() override {
    if (!arsim::backend::device_available())
      GTEST_SKIP() << "no CUDA device: the CUDA backend's tests need a GPU (on a GPU host: deploy/offline/bench.sh tests)";
    std::printf("arsim tests on backend %s: %s\n", arsim::backend::name(), arsim::backend::device_description().c_str());
  }
};

}  // namespace

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  ::testing::AddGlobalTestEnvironment(new BackendEnvironment);
  return RUN_ALL_TESTS();
}
