#pragma once
// Scene files (JSON, documented in docs/scenes.md): the solver's parameters,
// named materials, and the virtual objects with the time each appears.
#include <string>
#include <variant>

#include <nlohmann/json.hpp>
#include <vector>

#include "solver/solver.h"

namespace arsim {

struct TimedObject {
  double appear_s = 0.0;  // seconds after the run starts
  std::variant<solver::RigidDesc, solver::ClothDesc, solver::FluidDesc, solver::EmitterDesc> desc;
};

struct SceneSpec {
  solver::SolverParams params;
  int capacity = 200000;
  std::vector<TimedObject> objects;  // in order of appearance
};

// Parses a scene; relative mesh paths are resolved against base_dir. Throws
// ConfigError naming the field (e.g. "objects[2].half_extents: expected [x, y, z]").
SceneSpec parse_scene(const nlohmann::json& j, const std::string& base_dir);
SceneSpec load_scene_file(const std::string& path);

}  // namespace arsim
