#pragma once
// Runs one of arsim-validate's solver cases and asserts every measured metric
// against its bound: the validation and stability tests share it. A metric
// the case does not measure must say why (its own definition leaves it
// without meaning); it is not asserted.
#include <gtest/gtest.h>

#include <string>

#include "solver/validate/solver_cases.h"

namespace arsim::test {

inline void expect_solver_case(const std::string& name) {
  const validate::Case* c = validate::find_case(name);
  ASSERT_NE(c, nullptr) << "no solver case " << name;
  const validate::CaseResult r = c->run();
  int measured = 0;
  for (const auto& m : r.metrics) {
    if (!m.measured()) {
      EXPECT_FALSE(m.unmeasured.empty()) << name << ": " << m.name << " is not measured and does not say why";
      continue;
    }
    ++measured;
    EXPECT_TRUE(m.ok()) << name << ": " << m.name << " = " << *m.value << (m.upper ? " > " : " < ") << m.bound << " "
                        << m.unit << " (" << r.note << ")";
  }
  EXPECT_GT(measured, 0) << name << " measures nothing (" << r.note << ")";
}

}  // namespace arsim::test
