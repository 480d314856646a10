#pragma once
// The solver's validation and stability cases: each sets up a physical
// situation with a known answer, runs it, and reports metrics with the bound
// each must meet. arsim-validate prints them; the tests assert them.
//
// The stability cases check three properties: no NaN or Inf; energy growth
// under 1% a second (of a passive system, or beyond the work a case puts in);
// penetration at rest under 0.1 radius. Where a case's own definition leaves a
// property without meaning (a flag in open air has no scene to penetrate, a
// gale's work on it is not known), the metric is reported as not measured,
// with the reason, instead of a value.
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/math.h"
#include "scene/sdf_grid.h"

namespace arsim::validate {

struct Metric {
  std::string name;
  std::optional<double> value;  // empty: not measured, and `unmeasured` says why
  double bound = 0.0;
  bool upper = true;  // value must be <= bound (else >= bound)
  std::string unit;
  std::string unmeasured;  // why the case cannot measure it
  bool measured() const { return value.has_value(); }
  // An unmeasured metric passes only with its reason.
  bool ok() const { return value ? (upper ? *value <= bound : *value >= bound) : !unmeasured.empty(); }
};

struct CaseResult {
  std::string name;
  std::vector<Metric> metrics;
  std::string note;  // what was simulated, for the report
  bool ok() const {
    bool any_measured = false;
    for (const auto& m : metrics) {
      if (!m.ok()) return false;
      any_measured = any_measured || m.measured();
    }
    return any_measured;
  }
};

struct Case {
  std::string name;
  // "validation" and "stability" run against exact fields baked from
  // analytic scenes; "fused" against the room as fusion made it (fused_scenes.h).
  std::string group;
  std::function<CaseResult()> run;
};

// Every case, the fused-scene ones last.
const std::vector<Case>& solver_cases();
// The cases against the fused room, and the exact-floor references of those
// that have one (fused_cases.cpp).
std::vector<Case> fused_scene_cases();
std::vector<Case> exact_floor_cases();
const Case* find_case(const std::string& name);

// The reference cases' floor (the top of a slab at y = 0), its exact distance
// field baked over [lo, hi].
std::unique_ptr<scene::SdfGrid> exact_floor_field(Vec3 lo, Vec3 hi, float voxel_m = 0.01f);

}  // namespace arsim::validate
