// arsim-validate: runs the solver's validation and stability cases and prints
// every metric with its bound; exits non-zero if any case fails.
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <chrono>
#include <cstdio>
#include <iostream>

#include "core/backend.h"
#include "solver/validate/solver_cases.h"

int main(int argc, char** argv) {
  CLI::App app{"arsim-validate: the particle solver's validation and stability cases"};
  bool as_json = false;
  std::vector<std::string> only, groups;
  app.add_flag("--json", as_json, "print the results as JSON");
  app.add_option("--case", only, "run only these cases (repeatable)");
  app.add_option("--group", groups,
                 "run only these groups (repeatable): validation and stability (exact scenes), fused (the room as "
                 "fusion made it, fused once a run)")
      ->check(CLI::IsMember({"validation", "stability", "fused"}));
  CLI11_PARSE(app, argc, argv);

  using namespace arsim::validate;
  nlohmann::json out = nlohmann::json::array();
  int failed = 0;
  for (const auto& name : only)
    if (!find_case(name)) {
      std::cerr << "arsim-validate: no case named '" << name << "'; cases:";
      for (const auto& c : solver_cases()) std::cerr << " " << c.name;
      std::cerr << "\n";
      return 2;
    }
  if (!as_json) std::printf("backend %s: %s\n", arsim::backend::name(), arsim::backend::device_description().c_str());
  for (const auto& c : solver_cases()) {
    if (!only.empty() && std::find(only.begin(), only.end(), c.name) == only.end()) continue;
    if (!groups.empty() && std::find(groups.begin(), groups.end(), c.group) == groups.end()) continue;
    const auto t0 = std::chrono::steady_clock::now();
    CaseResult r;
    try {
      r = c.run();
    } catch (const std::exception& e) {
      r.name = c.name;
      r.note = std::string("error: ") + e.what();
    }
    const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (!r.ok()) ++failed;
    if (as_json) {
      nlohmann::json j{{"case", r.name}, {"group", c.group}, {"ok", r.ok()}, {"note", r.note}, {"seconds", secs}};
      for (const auto& m : r.metrics) {
        nlohmann::json jm{{"name", m.name},   {"value", nullptr},  {"bound", m.bound},
                          {"relation", m.upper ? "<=" : ">="}, {"unit", m.unit}, {"ok", m.ok()}};
        if (m.value) jm["value"] = *m.value;
        else jm["unmeasured"] = m.unmeasured;
        j["metrics"].push_back(jm);
      }
      out.push_back(j);
    } else {
      std::printf("%-4s %s (%s, %.1f s): %s\n", r.ok() ? "ok" : "FAIL", r.name.c_str(), c.group.c_str(), secs,
                  r.note.c_str());
      for (const auto& m : r.metrics) {
        if (m.value)
          std::printf("       %-60s %12.4g %s %-10.4g %s%s\n", m.name.c_str(), *m.value, m.upper ? "<=" : ">=", m.bound,
                      m.unit.c_str(), m.ok() ? "" : "   <-- fails");
        else
          std::printf("       %-60s not measured: %s%s\n", m.name.c_str(),
                      m.unmeasured.empty() ? "(no reason given)" : m.unmeasured.c_str(), m.ok() ? "" : "   <-- fails");
      }
    }
  }
  if (as_json) std::cout << out.dump(2) << "\n";
  return failed ? 1 : 0;
}
