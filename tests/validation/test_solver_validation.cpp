// The particle solver's validation cases (the same code arsim-validate runs),
// each asserted against its bound.
#include "solver_case_check.h"

using arsim::test::expect_solver_case;

TEST(SolverValidation, FreeFallFollowsTheIntegratorAndTheAnalyticTrajectory) { expect_solver_case("free_fall"); }
TEST(SolverValidation, IsolatedCollisionConservesMomentum) { expect_solver_case("two_body_momentum"); }
TEST(SolverValidation, BoxStaysOnARampBelowTheFrictionAngle) { expect_solver_case("incline_11.25"); }
TEST(SolverValidation, BoxSlidesWithCoulombAccelerationAt22Degrees) { expect_solver_case("incline_22.5"); }
TEST(SolverValidation, BoxSlidesWithCoulombAccelerationAt34Degrees) { expect_solver_case("incline_33.75"); }
TEST(SolverValidation, BoxLaunchedAlongAFloorStopsWhereCoulombSaysWhateverTheSubsteps) {
  expect_solver_case("slide_mu0.2");
  expect_solver_case("slide_mu0.5");
}
TEST(SolverValidation, BallThrownAlongAFloorRollsOnAtFiveSevenths) { expect_solver_case("rolling_ball"); }
TEST(SolverValidation, FreelySpinningBallKeepsItsAngularVelocity) { expect_solver_case("free_spin"); }
TEST(SolverValidation, ClothPinnedAtTwoCornersHangsWithoutStretching) { expect_solver_case("cloth_hang"); }
TEST(SolverValidation, WaterAtRestInATankKeepsRestDensityAndItsMotionDoesNotGrow) { expect_solver_case("fluid_tank"); }
TEST(SolverValidation, DamBreakFrontFollowsMartinAndMoyce) { expect_solver_case("dam_break"); }
TEST(SolverValidation, BoxDenserThanWaterSinksToTheBottom) { expect_solver_case("buoyancy_3000"); }
TEST(SolverValidation, BoxOfAThirdTheWatersDensityFloatsAThirdUnder) { expect_solver_case("buoyancy_300"); }
TEST(SolverValidation, BoxOfSixTenthsTheWatersDensityFloatsTiltedSixTenthsUnder) { expect_solver_case("buoyancy_600"); }
TEST(SolverValidation, ClothPinnedAtItsCornersCatchesPouredWater) { expect_solver_case("cloth_catches_fluid"); }
TEST(SolverValidation, TenBoxStackStandsForTenSeconds) { expect_solver_case("box_stack"); }
TEST(SolverValidation, BoxReleasedOnItsEdgeTipsOntoItsFace) { expect_solver_case("box_on_edge"); }
