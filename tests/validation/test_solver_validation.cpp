// The particle solver's validation cases (the same code arsim-validate runs),
// each asserted against its bound.
#include <gtest/gtest.h>

#include "validate/solver_cases.h"

namespace {

void expect_case(const std::string& name) {
  const arsim::validate::Case* c = arsim::validate::find_case(name);
  ASSERT_NE(c, nullptr) << "no validation case " << name;
  const arsim::validate::CaseResult r = c->run();
  ASSERT_FALSE(r.metrics.empty()) << r.note;
  for (const auto& m : r.metrics)
    EXPECT_TRUE(m.ok()) << name << ": " << m.name << " = " << m.value << (m.upper ? " > " : " < ") << m.bound << " "
                        << m.unit << " (" << r.note << ")";
}

}  // namespace

TEST(SolverValidation, FreeFallFollowsTheIntegratorAndTheAnalyticTrajectory) { expect_case("free_fall"); }
TEST(SolverValidation, IsolatedCollisionConservesMomentum) { expect_case("two_body_momentum"); }
TEST(SolverValidation, BoxStaysOnARampBelowTheFrictionAngle) { expect_case("incline_11.25"); }
TEST(SolverValidation, BoxSlidesWithCoulombAccelerationAt22Degrees) { expect_case("incline_22.5"); }
TEST(SolverValidation, BoxSlidesWithCoulombAccelerationAt34Degrees) { expect_case("incline_33.75"); }
TEST(SolverValidation, ClothPinnedAtTwoCornersHangsWithoutStretching) { expect_case("cloth_hang"); }
TEST(SolverValidation, DamBreakFrontFollowsMartinAndMoyce) { expect_case("dam_break"); }
TEST(SolverValidation, TenBoxStackStandsForTenSeconds) { expect_case("box_stack"); }
