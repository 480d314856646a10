// The particle solver against the room as fusion made it (the "fused" cases of
// arsim-validate): what users' objects meet. Fusing the room takes about two
// minutes on two cores and each test runs in a process of its own, so one test
// asserts every fused case that holds its bound.
#include "solver_case_check.h"

using arsim::test::expect_solver_case;

TEST(SolverOnTheFusedRoom, BodiesRestSlideRollCarryClothAndWaterSettlesAsOnARealFloor) {
  // Resting one radius above the fused floor.
  expect_solver_case("fused_resting_box");
  expect_solver_case("fused_resting_box_seen_from_above");
  expect_solver_case("fused_resting_ball");
  // Sliding to Coulomb's stop at 4, 6 and 12 substeps, upright.
  expect_solver_case("fused_slide_mu0.2");
  expect_solver_case("fused_slide_mu0.5");
  expect_solver_case("fused_slide_mu0.8");
  // A ball rolls on.
  expect_solver_case("fused_rolling_ball");
  // A sheet draped over a box, a ball and a mesh stays outside them.
  expect_solver_case("fused_cloth_over_box");
  expect_solver_case("fused_cloth_over_ball");
  expect_solver_case("fused_cloth_over_mesh");
  // Water comes to rest as a puddle, nothing shot out of the scene's corners.
  expect_solver_case("fused_puddle");
}
