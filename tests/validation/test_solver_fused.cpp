// The particle solver against the room as fusion made it (the "fused" cases of
// arsim-validate): what users' objects meet. The room is fused once a process
// (about a minute on two cores), so each test here asserts several cases.
#include "solver_case_check.h"

using arsim::test::expect_solver_case;

TEST(SolverOnTheFusedRoom, BoxesAndBallsRestOneRadiusAboveTheFusedFloor) {
  expect_solver_case("fused_resting_box");
  expect_solver_case("fused_resting_box_seen_from_above");
  expect_solver_case("fused_resting_ball");
}
