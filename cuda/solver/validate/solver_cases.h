#pragma once
// The solver's validation and stability cases: each sets up a physical
// situation with a known answer, runs it, and reports metrics with the bound
// each must meet. arsim-validate prints them; the tests assert them.
#include <functional>
#include <string>
#include <vector>

namespace arsim::validate {

struct Metric {
  std::string name;
  double value = 0.0;
  double bound = 0.0;
  bool upper = true;  // value must be <= bound (else >= bound)
  std::string unit;
  bool ok() const { return upper ? value <= bound : value >= bound; }
};

struct CaseResult {
  std::string name;
  std::vector<Metric> metrics;
  std::string note;  // what was simulated, for the report
  bool ok() const {
    for (const auto& m : metrics)
      if (!m.ok()) return false;
    return !metrics.empty();
  }
};

struct Case {
  std::string name;
  std::string group;  // "validation" or "stability"
  std::function<CaseResult()> run;
};

const std::vector<Case>& solver_cases();
const Case* find_case(const std::string& name);

}  // namespace arsim::validate
