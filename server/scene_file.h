#pragma once
// Scene files (JSON, documented in docs/scenes.md): the solver's parameters,
// named materials, and the virtual objects with the time each appears.
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <variant>
#include <vector>

#include "fields.h"
#include "solver/shapes.h"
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

// One entry of "objects", from a file or a spawn command (fields.h: the same
// rules for both, the same field paths in their errors). Mesh files are
// read relative to base_dir; with base_dir "" only meshes given in place
// (vertices and triangles) are accepted. index names an object that has no
// name. An object of more than max_particles (the solver's capacity) is
// refused before its particles are made.
TimedObject parse_scene_object(const Fields& object, const std::string& where, const solver::SolverParams& params,
                               const std::string& base_dir,
                               const std::map<std::string, solver::Material>& materials = {}, int index = 0,
                               int max_particles = solver::kMaxShapeParticles);
TimedObject parse_scene_object(const nlohmann::json& object, const std::string& where,
                               const solver::SolverParams& params, const std::string& base_dir,
                               const std::map<std::string, solver::Material>& materials = {}, int index = 0,
                               int max_particles = solver::kMaxShapeParticles);
// The same for an object whose type is known apart from its fields (a spawn
// command's action names it; a file's entry has a "type").
TimedObject parse_object_of_type(const std::string& type, const Fields& object, const std::string& where,
                                 const solver::SolverParams& params, const std::string& base_dir,
                                 const std::map<std::string, solver::Material>& materials = {}, int index = 0,
                                 int max_particles = solver::kMaxShapeParticles);
// The "solver" section (a file's, or a set_solver_params command: where
// names it) applied on top of p; capacity null refuses a "capacity" key (it
// is fixed once a solver runs). Validation of the result is the caller's
// (solver::validate).
void parse_solver_section(const Fields& section, const std::string& where, solver::SolverParams& p, int* capacity);
void parse_solver_section(const nlohmann::json& section, solver::SolverParams& p, int* capacity);

}  // namespace arsim
