// The solver's stability suite (the cases arsim-validate runs): no NaN or Inf,
// passive energy never growing by more than 1% a second, penetration at rest
// within 0.1 radius.
#include <gtest/gtest.h>

#include "validate/solver_cases.h"

namespace {
void expect_case(const std::string& name) {
  const arsim::validate::Case* c = arsim::validate::find_case(name);
  ASSERT_NE(c, nullptr) << "no case " << name;
  const arsim::validate::CaseResult r = c->run();
  ASSERT_FALSE(r.metrics.empty()) << r.note;
  for (const auto& m : r.metrics)
    EXPECT_TRUE(m.ok()) << name << ": " << m.name << " = " << m.value << (m.upper ? " > " : " < ") << m.bound << " "
                        << m.unit << " (" << r.note << ")";
}
}  // namespace

TEST(SolverStability, FastProjectileDoesNotTunnelThroughAThinWall) { expect_case("projectile_thin_wall"); }
TEST(SolverStability, HundredfoldMassRatioStackRests) { expect_case("mass_ratio_stack"); }
TEST(SolverStability, FluidPouredForTenThousandSteps) { expect_case("long_pour"); }
TEST(SolverStability, BoxSpawnedIntoTheSceneIsPushedOutWithoutVelocity) { expect_case("spawned_into_scene"); }
TEST(SolverStability, ParticlesLeavingTheGridAreRetired) { expect_case("leaving_the_grid"); }
TEST(SolverStability, VerySmallTimeStep) { expect_case("small_time_step"); }
TEST(SolverStability, VeryLargeTimeStep) { expect_case("large_time_step"); }
TEST(SolverStability, FlatCollinearAndSingleParticleBodies) { expect_case("degenerate_shapes"); }
