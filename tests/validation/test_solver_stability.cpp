// The solver's stability suite (the cases arsim-validate runs): no NaN or Inf,
// passive energy never growing by more than 1% a second, penetration at rest
// within 0.1 radius.
#include "solver_case_check.h"

using arsim::test::expect_solver_case;

TEST(SolverStability, FastProjectileDoesNotTunnelThroughAThinWall) { expect_solver_case("projectile_thin_wall"); }
TEST(SolverStability, HundredfoldMassRatioStackRests) { expect_solver_case("mass_ratio_stack"); }
TEST(SolverStability, FluidPouredForTenThousandSteps) { expect_solver_case("long_pour"); }
TEST(SolverStability, BoxSpawnedIntoTheSceneIsPushedOutWithoutVelocity) { expect_solver_case("spawned_into_scene"); }
TEST(SolverStability, BoxesSpawnedHalfIntoEachOtherSeparateAndRest) { expect_solver_case("spawned_into_each_other"); }
TEST(SolverStability, ClothPinnedAndPulledHardByAGale) { expect_solver_case("cloth_pulled_hard"); }
TEST(SolverStability, ParticlesLeavingTheGridAreRetired) { expect_solver_case("leaving_the_grid"); }
TEST(SolverStability, VerySmallTimeStep) { expect_solver_case("small_time_step"); }
TEST(SolverStability, VeryLargeTimeStep) { expect_solver_case("large_time_step"); }
TEST(SolverStability, FlatCollinearAndSingleParticleBodies) { expect_solver_case("degenerate_shapes"); }
