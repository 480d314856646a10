// The particle solver against scenes as fusion made them (the "fused" cases
// of arsim-validate): what users' objects meet. Fusing a scene takes a minute
// or two on two cores and each test runs in a process of its own, so one test
// per fused scene asserts every case against it.
#include "solver_case_check.h"

using arsim::test::expect_solver_case;

TEST(SolverOnTheFusedRoom, BodiesRestSlideRollStackCarryClothAndWaterSettlesAsOnARealFloor) {
  // Resting one radius above the fused floor.
  expect_solver_case("fused_resting_box");
  expect_solver_case("fused_resting_box_seen_from_above");
  expect_solver_case("fused_resting_ball");
  // The fused floor as a ramp (tilted gravity): held below arctan mu, sliding at g (sin - mu cos) above.
  expect_solver_case("fused_incline_11.25");
  expect_solver_case("fused_incline_22.5");
  expect_solver_case("fused_incline_33.75");
  // Sliding to Coulomb's stop at 4, 6 and 12 substeps, upright.
  expect_solver_case("fused_slide_mu0.2");
  expect_solver_case("fused_slide_mu0.5");
  expect_solver_case("fused_slide_mu0.8");
  // A ball rolls on.
  expect_solver_case("fused_rolling_ball");
  // Ten boxes stacked stay stacked.
  expect_solver_case("fused_box_stack");
  // A sheet draped over a box, a ball and a mesh stays outside them.
  expect_solver_case("fused_cloth_over_box");
  expect_solver_case("fused_cloth_over_ball");
  expect_solver_case("fused_cloth_over_mesh");
  // Water comes to rest as a puddle, nothing shot out of the scene's corners.
  expect_solver_case("fused_puddle");
}

TEST(SolverInTheFusedBench, WaterRestsFloatsAndBreaksAsInExactVessels) {
  // Water at rest in a fused tank: its density, and a residual motion that does not grow.
  expect_solver_case("fused_fluid_tank");
  // Archimedes in a fused tank, and a dense box on its floor.
  expect_solver_case("fused_buoyancy_300");
  expect_solver_case("fused_buoyancy_600");
  expect_solver_case("fused_buoyancy_3000");
  // Martin and Moyce's surge front in a fused channel.
  expect_solver_case("fused_dam_break");
}
