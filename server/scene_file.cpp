#include "scene_file.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>

#include "config_error.h"
#include "fields.h"
#include "io/obj.h"
#include "io/ply.h"
#include "solver/shapes.h"

namespace arsim {

using nlohmann::json;

namespace {

std::string at(const std::string& where, const std::string& key) { return where.empty() ? key : where + "." + key; }

float number_in(const Fields& o, const std::string& key, const std::string& where) {
  return float(o.number(key, where));
}

Vec3 vec3_in(const Fields& o, const std::string& key, const std::string& where) {
  const std::vector<double> v = o.numbers(key, where);
  if (v.size() != 3) throw ConfigError(at(where, key), "expected [x, y, z]");
  return Vec3{float(v[0]), float(v[1]), float(v[2])};
}

// out = the field if it is given; else out is kept.
void read(const Fields& o, const char* key, const std::string& where, float& out) {
  if (o.has(key)) out = number_in(o, key, where);
}
void read(const Fields& o, const char* key, const std::string& where, int& out) {
  if (o.has(key)) out = o.integer(key, where);
}
void read(const Fields& o, const char* key, const std::string& where, bool& out) {
  if (o.has(key)) out = o.flag(key, where);
}
void read(const Fields& o, const char* key, const std::string& where, Vec3& out) {
  if (o.has(key)) out = vec3_in(o, key, where);
}

// The solver's checks name their field in the message ("field: what").
ConfigError named(const std::invalid_argument& e) { return ConfigError(e.what()); }

Mat3 rotation_from_degrees(Vec3 deg) {
  // Rotations about the fixed axes x, then y, then z: R = Rz Ry Rx.
  const float k = 3.14159265358979f / 180.0f;
  const float a = deg.x * k, b = deg.y * k, c = deg.z * k;
  const Mat3 rx{{1, 0, 0, 0, std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a)}};
  const Mat3 ry{{std::cos(b), 0, std::sin(b), 0, 1, 0, -std::sin(b), 0, std::cos(b)}};
  const Mat3 rz{{std::cos(c), -std::sin(c), 0, std::sin(c), std::cos(c), 0, 0, 0, 1}};
  return rz * ry * rx;
}

solver::Material parse_material(const Fields& j, const std::string& where, solver::Material m) {
  check_keys(j, where, {"static_friction", "dynamic_friction", "friction", "density"});
  if (j.has("friction")) m.static_friction = m.dynamic_friction = number_in(j, "friction", where);
  read(j, "static_friction", where, m.static_friction);
  read(j, "dynamic_friction", where, m.dynamic_friction);
  read(j, "density", where, m.density);
  try {
    solver::validate(m, where);
  } catch (const std::invalid_argument& e) {
    throw named(e);
  }
  return m;
}

// "material": a name from the file's materials, or one given in place.
solver::Material material_of(const Fields& o, const std::string& where,
                             const std::map<std::string, solver::Material>& named_materials,
                             solver::Material fallback) {
  if (!o.has("material")) return fallback;
  if (o.is_text("material")) {
    const std::string name = o.text("material", where);
    const auto it = named_materials.find(name);
    if (it == named_materials.end()) throw ConfigError(at(where, "material"), "no material named '" + name + "'");
    return it->second;
  }
  return parse_material(*o.record("material", where), at(where, "material"), fallback);
}

}  // namespace

void parse_solver_section(const Fields& j, const std::string& where, solver::SolverParams& p, int* capacity) {
  check_keys(j, where,
             {"radius",
              "gravity",
              "substeps",
              "iterations",
              "cloth_stretch_passes",
              "sor",
              "max_speed",
              "sleep_speed",
              "sleep_frames",
              "damping",
              "scene_friction",
              "scene_static_friction",
              "scene_dynamic_friction",
              "collision_margin",
              "mass_scaling",
              "mass_scaling_k",
              "bounds_min",
              "bounds_max",
              "wind",
              "air_density",
              "capacity",
              "fluid"});
  read(j, "radius", where, p.radius);
  read(j, "gravity", where, p.gravity);
  read(j, "substeps", where, p.substeps);
  read(j, "iterations", where, p.iterations);
  read(j, "cloth_stretch_passes", where, p.cloth_stretch_passes);
  read(j, "sor", where, p.sor);
  read(j, "max_speed", where, p.max_speed);
  read(j, "sleep_speed", where, p.sleep_speed);
  read(j, "sleep_frames", where, p.sleep_frames);
  read(j, "damping", where, p.damping);
  if (j.has("scene_friction"))
    p.scene_static_friction = p.scene_dynamic_friction = number_in(j, "scene_friction", where);
  read(j, "scene_static_friction", where, p.scene_static_friction);
  read(j, "scene_dynamic_friction", where, p.scene_dynamic_friction);
  read(j, "collision_margin", where, p.collision_margin);
  read(j, "mass_scaling", where, p.mass_scaling);
  read(j, "mass_scaling_k", where, p.mass_scaling_k);
  read(j, "bounds_min", where, p.bounds_min);
  read(j, "bounds_max", where, p.bounds_max);
  read(j, "wind", where, p.wind);
  read(j, "air_density", where, p.air_density);
  if (j.has("capacity")) {
    if (!capacity) throw ConfigError(at(where, "capacity"), "fixed for the run");
    read(j, "capacity", where, *capacity);
  }
  if (j.has("fluid")) {
    const std::string fw = at(where, "fluid");
    const std::unique_ptr<Fields> fl = j.record("fluid", where);
    check_keys(*fl, fw,
               {"rest_density", "rest_distance_ratio", "relaxation", "artificial_pressure_k", "artificial_pressure_dq",
                "artificial_pressure_n", "viscosity", "vorticity", "cohesion", "surface_tension", "scene_friction"});
    read(*fl, "rest_density", fw, p.fluid.rest_density);
    read(*fl, "rest_distance_ratio", fw, p.fluid.rest_distance_ratio);
    read(*fl, "relaxation", fw, p.fluid.relaxation);
    read(*fl, "artificial_pressure_k", fw, p.fluid.artificial_pressure_k);
    read(*fl, "artificial_pressure_dq", fw, p.fluid.artificial_pressure_dq);
    read(*fl, "artificial_pressure_n", fw, p.fluid.artificial_pressure_n);
    read(*fl, "viscosity", fw, p.fluid.viscosity);
    read(*fl, "vorticity", fw, p.fluid.vorticity);
    read(*fl, "cohesion", fw, p.fluid.cohesion);
    read(*fl, "surface_tension", fw, p.fluid.surface_tension);
    read(*fl, "scene_friction", fw, p.fluid.scene_friction);
  }
}

void parse_solver_section(const json& section, solver::SolverParams& p, int* capacity) {
  parse_solver_section(*json_fields(section, "solver"), "solver", p, capacity);
}

namespace {

// A mesh given in place: "vertices" [x, y, z, x, y, z, ...], "triangles" [a, b, c, ...].
std::vector<Vec3> inline_mesh_vertices(const Fields& o, const std::string& where, float scale) {
  const std::vector<double> v = o.has("vertices") ? o.numbers("vertices", where) : std::vector<double>{};
  if (v.empty() || v.size() % 3)
    throw ConfigError(at(where, "vertices"), "expected x y z triples (a flat array of 3n numbers)");
  std::vector<Vec3> out(v.size() / 3);
  for (std::size_t i = 0; i < out.size(); ++i)
    out[i] = Vec3{float(v[3 * i]), float(v[3 * i + 1]), float(v[3 * i + 2])} * scale;
  return out;
}

std::vector<std::array<int, 3>> inline_mesh_triangles(const Fields& o, const std::string& where,
                                                      std::size_t vertex_count) {
  const std::vector<double> t = o.has("triangles") ? o.numbers("triangles", where) : std::vector<double>{};
  const std::string field = at(where, "triangles");
  if (t.empty() || t.size() % 3) throw ConfigError(field, "expected vertex index triples (a flat array of 3n indices)");
  std::vector<std::array<int, 3>> out(t.size() / 3);
  for (std::size_t i = 0; i < t.size(); ++i) {
    if (std::trunc(t[i]) != t[i]) throw ConfigError(field, "wrong type (got " + std::to_string(t[i]) + ")");
    if (t[i] < 0 || t[i] >= double(vertex_count))
      throw ConfigError(field, "index " + std::to_string(int64_t(t[i])) + " is not one of the " +
                                   std::to_string(vertex_count) + " vertices");
    out[i / 3][i % 3] = int(t[i]);
  }
  return out;
}

// The particles of a rigid shape and the surface it is drawn with.
void rigid_shape(const Fields& o, const std::string& where, float spacing, const std::string& base_dir,
                 int max_particles, solver::RigidDesc& d) {
  const std::string shape = o.text("shape", where);
  try {
    if (shape == "box") {
      if (!o.has("half_extents")) throw ConfigError(at(where, "half_extents"), "required for a box");
      d.local_points = solver::box_points(vec3_in(o, "half_extents", where), spacing, max_particles);
      d.surface = solver::particle_box_surface(d.local_points, 0.5f * spacing);
      return;
    }
    if (shape == "sphere") {
      if (!o.has("radius")) throw ConfigError(at(where, "radius"), "required for a sphere");
      const float radius = number_in(o, "radius", where);
      d.local_points = solver::sphere_points(radius, spacing, max_particles);
      d.surface = solver::sphere_surface(Vec3{0, 0, 0}, radius);
      d.collision_radius = radius;  // it meets the scene as the ball it draws, and rolls
      return;
    }
    if (shape == "mesh") {
      const float scale = o.has("scale") ? number_in(o, "scale", where) : 1.0f;
      if (!(scale > 0.0f) || !std::isfinite(scale)) throw ConfigError(at(where, "scale"), "must be > 0");
      if (o.has("vertices") || o.has("triangles")) {
        if (o.has("file")) throw ConfigError(at(where, "file"), "give a file or vertices and triangles, not both");
        d.surface.vertices = inline_mesh_vertices(o, where, scale);
        d.surface.triangles = inline_mesh_triangles(o, where, d.surface.vertices.size());
        d.local_points = solver::mesh_points(d.surface.vertices, d.surface.triangles, spacing, max_particles);
        return;
      }
      if (!o.has("file"))
        throw ConfigError(at(where, "file"), "required for a mesh (OBJ or PLY), or vertices and triangles");
      if (base_dir.empty())
        throw ConfigError(at(where, "file"), "mesh files are not read here; send vertices and triangles");
      std::string file = o.text("file", where);
      if (!file.empty() && file[0] != '/') file = base_dir + "/" + file;
      io::TriangleMesh m;
      const bool is_ply = file.size() > 4 && file.substr(file.size() - 4) == ".ply";
      if (is_ply) {
        const Mesh ply = io::read_ply(file);
        m.vertices = ply.positions;
        for (std::size_t t = 0; t + 2 < ply.indices.size(); t += 3)
          m.triangles.push_back({int(ply.indices[t]), int(ply.indices[t + 1]), int(ply.indices[t + 2])});
      } else {
        m = io::read_obj(file);
      }
      for (Vec3& v : m.vertices) v = v * scale;
      d.local_points = solver::mesh_points(m.vertices, m.triangles, spacing, max_particles);
      d.surface.vertices = std::move(m.vertices);
      d.surface.triangles = std::move(m.triangles);
      return;
    }
  } catch (const std::invalid_argument& e) {
    throw ConfigError(where, e.what());
  } catch (const ConfigError&) {
    throw;
  } catch (const std::runtime_error& e) {
    throw ConfigError(at(where, "file"), e.what());
  }
  throw ConfigError(at(where, "shape"), "expected box, sphere or mesh, got '" + shape + "'");
}

}  // namespace

TimedObject parse_scene_object(const Fields& o, const std::string& where, const solver::SolverParams& params,
                               const std::string& base_dir,
                               const std::map<std::string, solver::Material>& named_materials, int index,
                               int max_particles) {
  if (!o.has("type")) throw ConfigError(at(where, "type"), "required (rigid, cloth, fluid_block or emitter)");
  return parse_object_of_type(o.text("type", where), o, where, params, base_dir, named_materials, index,
                              max_particles);
}

TimedObject parse_object_of_type(const std::string& type, const Fields& o, const std::string& where,
                                 const solver::SolverParams& params, const std::string& base_dir,
                                 const std::map<std::string, solver::Material>& named_materials, int index,
                                 int max_particles) {
  const float diameter = 2.0f * params.radius;
  TimedObject t;
  if (o.has("appear_s")) t.appear_s = o.number("appear_s", where);
  if (!(t.appear_s >= 0.0) || !std::isfinite(t.appear_s)) throw ConfigError(at(where, "appear_s"), "must be >= 0");
  const std::string name = o.has("name") ? o.text("name", where) : type + std::to_string(index);
  if (type == "rigid") {
    check_keys(o, where,
               {"type", "name", "appear_s", "shape", "half_extents", "radius", "file", "vertices", "triangles", "scale",
                "position", "rotation_deg", "velocity", "angular_velocity", "material", "stiffness"});
    solver::RigidDesc d;
    d.name = name;
    if (!o.has("shape")) throw ConfigError(at(where, "shape"), "required (box, sphere or mesh)");
    rigid_shape(o, where, diameter, base_dir, max_particles, d);
    d.pose.t = o.has("position") ? vec3_in(o, "position", where) : Vec3{0, 0, 0};
    if (o.has("rotation_deg")) d.pose.R = rotation_from_degrees(vec3_in(o, "rotation_deg", where));
    read(o, "velocity", where, d.velocity);
    read(o, "angular_velocity", where, d.angular_velocity);
    read(o, "stiffness", where, d.stiffness);
    d.material = material_of(o, where, named_materials, d.material);
    t.desc = d;
  } else if (type == "cloth") {
    check_keys(o, where,
               {"type", "name", "appear_s", "origin", "edge_u", "edge_v", "resolution", "pinned", "velocity",
                "material", "stretch_stiffness", "bend_stiffness", "drag", "lift", "self_collision"});
    solver::ClothDesc d;
    d.name = name;
    read(o, "origin", where, d.origin);
    read(o, "edge_u", where, d.edge_u);
    read(o, "edge_v", where, d.edge_v);
    if (o.has("resolution")) {
      const std::vector<double> r = o.numbers("resolution", where);
      if (r.size() != 2 || std::trunc(r[0]) != r[0] || std::trunc(r[1]) != r[1])
        throw ConfigError(at(where, "resolution"), "expected [nu, nv]");
      d.nu = int(r[0]);
      d.nv = int(r[1]);
    }
    if (o.has("pinned")) {
      for (const auto& [i, j] : o.index_pairs("pinned", where)) {
        if (i < 0 || i >= d.nu || j < 0 || j >= d.nv)
          throw ConfigError(at(where, "pinned"), "[" + std::to_string(i) + ", " + std::to_string(j) +
                                                     "] is outside the " + std::to_string(d.nu) + " x " +
                                                     std::to_string(d.nv) + " grid");
        d.pinned.push_back(i + d.nu * j);
      }
    }
    read(o, "velocity", where, d.velocity);
    read(o, "stretch_stiffness", where, d.stretch_stiffness);
    read(o, "bend_stiffness", where, d.bend_stiffness);
    read(o, "drag", where, d.drag);
    read(o, "lift", where, d.lift);
    read(o, "self_collision", where, d.self_collision);
    d.material = material_of(o, where, named_materials, d.material);
    t.desc = d;
  } else if (type == "fluid_block") {
    check_keys(o, where, {"type", "name", "appear_s", "min", "max", "velocity", "material"});
    if (!o.has("min") || !o.has("max")) throw ConfigError(where, "a fluid_block needs min and max corners");
    const Vec3 lo = vec3_in(o, "min", where), hi = vec3_in(o, "max", where);
    if (!(lo.x < hi.x && lo.y < hi.y && lo.z < hi.z))
      throw ConfigError(at(where, "max"), "must exceed min on every axis");
    solver::FluidDesc d;
    d.name = name;
    const float s = solver::fluid_spacing(params);
    try {
      d.positions = solver::fluid_block_points(lo, hi, s, max_particles);
    } catch (const std::invalid_argument& e) {
      throw ConfigError(where, e.what());
    }
    if (d.positions.empty()) throw ConfigError(where, "the block is smaller than one fluid particle spacing");
    read(o, "velocity", where, d.velocity);
    d.material = material_of(o, where, named_materials, d.material);
    t.desc = d;
  } else if (type == "emitter") {
    check_keys(o, where,
               {"type", "name", "appear_s", "position", "direction", "speed", "nozzle_radius", "max_particles",
                "duration_s", "material"});
    solver::EmitterDesc d;
    d.name = name;
    read(o, "position", where, d.position);
    read(o, "direction", where, d.direction);
    read(o, "speed", where, d.speed);
    read(o, "nozzle_radius", where, d.nozzle_radius_m);
    read(o, "max_particles", where, d.max_particles);
    read(o, "duration_s", where, d.stop_s);
    d.material = material_of(o, where, named_materials, d.material);
    t.desc = d;
  } else {
    throw ConfigError(at(where, "type"), "expected rigid, cloth, fluid_block or emitter, got '" + type + "'");
  }
  return t;
}

TimedObject parse_scene_object(const json& object, const std::string& where, const solver::SolverParams& params,
                               const std::string& base_dir, const std::map<std::string, solver::Material>& materials,
                               int index, int max_particles) {
  return parse_scene_object(*json_fields(object, where), where, params, base_dir, materials, index, max_particles);
}

SceneSpec parse_scene(const json& j, const std::string& base_dir) {
  check_keys(*json_fields(j, ""), "", {"solver", "materials", "objects", "description"});
  SceneSpec spec;
  if (j.contains("solver"))
    parse_solver_section(*json_fields(j["solver"], "solver"), "solver", spec.params, &spec.capacity);
  try {
    solver::validate(spec.params);
  } catch (const std::invalid_argument& e) {
    throw named(e);
  }
  if (spec.capacity < 1 || spec.capacity > (1 << 26)) throw ConfigError("solver.capacity", "1 to 67108864 particles");

  std::map<std::string, solver::Material> materials;
  if (j.contains("materials")) {
    const json& ms = j["materials"];
    if (!ms.is_object()) throw ConfigError("materials", "expected an object of named materials");
    for (auto it = ms.begin(); it != ms.end(); ++it) {
      const std::string where = "materials." + it.key();
      materials[it.key()] = parse_material(*json_fields(it.value(), where), where, solver::Material{});
    }
  }
  if (!j.contains("objects")) return spec;
  const json& objs = j["objects"];
  if (!objs.is_array()) throw ConfigError("objects", "expected an array");
  for (std::size_t n = 0; n < objs.size(); ++n)
    spec.objects.push_back(
        parse_scene_object(objs[n], "objects[" + std::to_string(n) + "]", spec.params, base_dir, materials, int(n),
                           spec.capacity));
  std::stable_sort(spec.objects.begin(), spec.objects.end(),
                   [](const TimedObject& a, const TimedObject& b) { return a.appear_s < b.appear_s; });
  return spec;
}

SceneSpec load_scene_file(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw ConfigError(path, "cannot open scene file");
  json j;
  try {
    f >> j;
  } catch (const json::exception& e) {
    throw ConfigError(path, std::string("not valid JSON: ") + e.what());
  }
  const auto slash = path.find_last_of('/');
  try {
    return parse_scene(j, slash == std::string::npos ? "." : path.substr(0, slash));
  } catch (const ConfigError& e) {
    throw e.in_file(path);
  }
}

}  // namespace arsim
