#pragma once
// Scene files (JSON, documented in docs/scenes.md): the solver's parameters,
// named materials, and the virtual objects with the time each appears.
#include <string>
#include <map>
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

// One entry of "objects" (also what a spawn command carries). Mesh files are
// read relative to base_dir; with base_dir "" only inline meshes (vertices
// and triangles) are accepted. index names an object that has no name.
TimedObject parse_scene_object(const nlohmann::json& object, const std::string& where,
                               const solver::SolverParams& params, const std::string& base_dir,
                               const std::map<std::string, solver::Material>& materials = {}, int index = 0);
// The "solver" section applied on top of p; capacity null refuses a
// "capacity" key (it is fixed once a solver runs). Validation of the result
// is the caller's (solver::validate).
void parse_solver_section(const nlohmann::json& section, solver::SolverParams& p, int* capacity);

}  // namespace arsim
