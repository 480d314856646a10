#pragma once
// Runs one of arsim-validate's solver cases and asserts every metric against
// its bound: the validation and stability tests share it.
#include <gtest/gtest.h>

#include <string>

#include "solver/validate/solver_cases.h"

namespace arsim::test {

inline void expect_solver_case(const std::string& name) {
  const validate::Case* c = validate::find_case(name);
  ASSERT_NE(c, nullptr) << "no solver case " << name;
  const validate::CaseResult r = c->run();
  ASSERT_FALSE(r.metrics.empty()) << r.note;
  for (const auto& m : r.metrics)
    EXPECT_TRUE(m.ok()) << name << ": " << m.name << " = " << m.value << (m.upper ? " > " : " < ") << m.bound << " "
                        << m.unit << " (" << r.note << ")";
}

}  // namespace arsim::test
