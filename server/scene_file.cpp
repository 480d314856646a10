#include "scene_file.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>

#include "io/obj.h"
#include "io/ply.h"
#include "json_util.h"
#include "solver/shapes.h"

namespace arsim {

using json_util::check_keys;
using json_util::get;
using json_util::get_vec3;
using json_util::read_field;
using nlohmann::json;

namespace {

Mat3 rotation_from_degrees(Vec3 deg) {
  // Rotations about the fixed axes x, then y, then z: R = Rz Ry Rx.
  const float k = 3.14159265358979f / 180.0f;
  const float a = deg.x * k, b = deg.y * k, c = deg.z * k;
  const Mat3 rx{{1, 0, 0, 0, std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a)}};
  const Mat3 ry{{std::cos(b), 0, std::sin(b), 0, 1, 0, -std::sin(b), 0, std::cos(b)}};
  const Mat3 rz{{std::cos(c), -std::sin(c), 0, std::sin(c), std::cos(c), 0, 0, 0, 1}};
  return rz * ry * rx;
}

solver::Material parse_material(const json& j, const std::string& where, solver::Material m) {
  check_keys(j, where, {"static_friction", "dynamic_friction", "friction", "density"});
  if (j.contains("friction")) m.static_friction = m.dynamic_friction = get<float>(j["friction"], where + ".friction");
  if (j.contains("static_friction")) m.static_friction = get<float>(j["static_friction"], where + ".static_friction");
  if (j.contains("dynamic_friction")) m.dynamic_friction = get<float>(j["dynamic_friction"], where + ".dynamic_friction");
  if (j.contains("density")) m.density = get<float>(j["density"], where + ".density");
  try {
    solver::validate(m, where);
  } catch (const std::invalid_argument& e) {
    throw ConfigError(e.what());
  }
  return m;
}

// "material": a name from the file's materials, or an inline object.
solver::Material material_of(const json& o, const std::string& where, const std::map<std::string, solver::Material>& named,
                             solver::Material fallback) {
  if (!o.contains("material")) return fallback;
  const json& m = o["material"];
  if (m.is_string()) {
    const auto it = named.find(m.get<std::string>());
    if (it == named.end()) throw ConfigError(where + ".material: no material named '" + m.get<std::string>() + "'");
    return it->second;
  }
  return parse_material(m, where + ".material", fallback);
}

}  // namespace

void parse_solver_section(const json& j, solver::SolverParams& p, int* capacity) {
  check_keys(j, "solver", {"radius", "gravity", "substeps", "iterations", "cloth_stretch_passes", "sor",
                           "max_speed", "sleep_speed", "sleep_frames", "damping", "scene_friction", "scene_static_friction",
                           "scene_dynamic_friction", "collision_margin", "mass_scaling", "mass_scaling_k",
                           "bounds_min", "bounds_max", "wind", "air_density", "capacity", "fluid"});
  auto f = [&](const char* key, float& v) {
    if (j.contains(key)) v = get<float>(j[key], std::string("solver.") + key);
  };
  auto i = [&](const char* key, int& v) {
    if (j.contains(key)) v = get<int>(j[key], std::string("solver.") + key);
  };
  auto v3 = [&](const char* key, Vec3& v) {
    if (j.contains(key)) v = get_vec3(j[key], std::string("solver.") + key);
  };
  f("radius", p.radius);
  v3("gravity", p.gravity);
  i("substeps", p.substeps);
  i("iterations", p.iterations);
  i("cloth_stretch_passes", p.cloth_stretch_passes);
  f("sor", p.sor);
  f("max_speed", p.max_speed);
  f("sleep_speed", p.sleep_speed);
  i("sleep_frames", p.sleep_frames);
  f("damping", p.damping);
  if (j.contains("scene_friction"))
    p.scene_static_friction = p.scene_dynamic_friction = get<float>(j["scene_friction"], "solver.scene_friction");
  f("scene_static_friction", p.scene_static_friction);
  f("scene_dynamic_friction", p.scene_dynamic_friction);
  f("collision_margin", p.collision_margin);
  if (j.contains("mass_scaling")) p.mass_scaling = get<bool>(j["mass_scaling"], "solver.mass_scaling");
  f("mass_scaling_k", p.mass_scaling_k);
  v3("bounds_min", p.bounds_min);
  v3("bounds_max", p.bounds_max);
  v3("wind", p.wind);
  f("air_density", p.air_density);
  if (j.contains("capacity")) {
    if (!capacity) throw ConfigError("solver.capacity: fixed for the run");
    i("capacity", *capacity);
  }
  if (j.contains("fluid")) {
    const json& fl = j["fluid"];
    check_keys(fl, "solver.fluid", {"rest_density", "rest_distance_ratio", "relaxation", "artificial_pressure_k",
                                    "artificial_pressure_dq", "artificial_pressure_n", "viscosity", "vorticity",
                                    "cohesion", "surface_tension", "scene_friction"});
    auto ff = [&](const char* key, float& v) {
      if (fl.contains(key)) v = get<float>(fl[key], std::string("solver.fluid.") + key);
    };
    ff("rest_density", p.fluid.rest_density);
    ff("rest_distance_ratio", p.fluid.rest_distance_ratio);
    ff("relaxation", p.fluid.relaxation);
    ff("artificial_pressure_k", p.fluid.artificial_pressure_k);
    ff("artificial_pressure_dq", p.fluid.artificial_pressure_dq);
    if (fl.contains("artificial_pressure_n"))
      p.fluid.artificial_pressure_n = get<int>(fl["artificial_pressure_n"], "solver.fluid.artificial_pressure_n");
    ff("viscosity", p.fluid.viscosity);
    ff("vorticity", p.fluid.vorticity);
    ff("cohesion", p.fluid.cohesion);
    ff("surface_tension", p.fluid.surface_tension);
    ff("scene_friction", p.fluid.scene_friction);
  }
}

namespace {

// An inline mesh: "vertices" [x, y, z, x, y, z, ...], "triangles" [a, b, c, ...].
std::vector<Vec3> inline_mesh_vertices(const json& o, const std::string& where, float scale) {
  const json& v = o.contains("vertices") ? o["vertices"] : json();
  if (!v.is_array() || v.empty() || v.size() % 3)
    throw ConfigError(where + ".vertices: expected x y z triples (a flat array of 3n numbers)");
  std::vector<Vec3> out(v.size() / 3);
  for (std::size_t i = 0; i < out.size(); ++i)
    out[i] = Vec3{get<float>(v[3 * i], where + ".vertices"), get<float>(v[3 * i + 1], where + ".vertices"),
                  get<float>(v[3 * i + 2], where + ".vertices")} * scale;
  return out;
}

std::vector<std::array<int, 3>> inline_mesh_triangles(const json& o, const std::string& where) {
  const json& t = o.contains("triangles") ? o["triangles"] : json();
  if (!t.is_array() || t.empty() || t.size() % 3)
    throw ConfigError(where + ".triangles: expected vertex index triples (a flat array of 3n indices)");
  const std::size_t nv = o["vertices"].size() / 3;
  std::vector<std::array<int, 3>> out(t.size() / 3);
  for (std::size_t i = 0; i < t.size(); ++i) {
    const int k = get<int>(t[i], where + ".triangles");
    if (k < 0 || std::size_t(k) >= nv)
      throw ConfigError(where + ".triangles: index " + std::to_string(k) + " is not one of the " + std::to_string(nv) +
                        " vertices");
    out[i / 3][i % 3] = k;
  }
  return out;
}

// The particles of a rigid shape and the surface it is drawn with.
void rigid_shape(const json& o, const std::string& where, float spacing, const std::string& base_dir,
                 solver::RigidDesc& d) {
  const std::string shape = get<std::string>(o.at("shape"), where + ".shape");
  try {
    if (shape == "box") {
      if (!o.contains("half_extents")) throw ConfigError(where + ".half_extents: required for a box");
      d.local_points = solver::box_points(get_vec3(o["half_extents"], where + ".half_extents"), spacing);
      d.surface = solver::particle_box_surface(d.local_points, 0.5f * spacing);
      return;
    }
    if (shape == "sphere") {
      if (!o.contains("radius")) throw ConfigError(where + ".radius: required for a sphere");
      const float radius = get<float>(o["radius"], where + ".radius");
      d.local_points = solver::sphere_points(radius, spacing);
      d.surface = solver::sphere_surface(Vec3{0, 0, 0}, radius);
      d.collision_radius = radius;  // it meets the scene as the ball it draws, and rolls
      return;
    }
    if (shape == "mesh") {
      const float scale = o.contains("scale") ? get<float>(o["scale"], where + ".scale") : 1.0f;
      if (!(scale > 0.0f) || !std::isfinite(scale)) throw ConfigError(where + ".scale: must be > 0");
      if (o.contains("vertices") || o.contains("triangles")) {
        if (o.contains("file")) throw ConfigError(where + ".file: give a file or vertices and triangles, not both");
        d.surface.vertices = inline_mesh_vertices(o, where, scale);
        d.surface.triangles = inline_mesh_triangles(o, where);
        d.local_points = solver::mesh_points(d.surface.vertices, d.surface.triangles, spacing);
        return;
      }
      if (!o.contains("file")) throw ConfigError(where + ".file: required for a mesh (OBJ or PLY), or vertices and triangles");
      if (base_dir.empty()) throw ConfigError(where + ".file: mesh files are not read here; send vertices and triangles");
      std::string file = get<std::string>(o["file"], where + ".file");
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
      d.local_points = solver::mesh_points(m.vertices, m.triangles, spacing);
      d.surface.vertices = std::move(m.vertices);
      d.surface.triangles = std::move(m.triangles);
      return;
    }
  } catch (const std::invalid_argument& e) {
    throw ConfigError(where + ": " + e.what());
  } catch (const std::runtime_error& e) {
    if (dynamic_cast<const ConfigError*>(&e)) throw;
    throw ConfigError(where + ".file: " + e.what());
  }
  throw ConfigError(where + ".shape: expected box, sphere or mesh, got '" + shape + "'");
}

}  // namespace

TimedObject parse_scene_object(const json& o, const std::string& where, const solver::SolverParams& params,
                               const std::string& base_dir, const std::map<std::string, solver::Material>& named,
                               int index) {
  if (!o.is_object() || !o.contains("type")) throw ConfigError(where + ".type: required (rigid, cloth, fluid_block or emitter)");
  const float diameter = 2.0f * params.radius;
  const std::string type = get<std::string>(o["type"], where + ".type");
  TimedObject t;
  if (o.contains("appear_s")) t.appear_s = get<double>(o["appear_s"], where + ".appear_s");
  if (!(t.appear_s >= 0.0) || !std::isfinite(t.appear_s)) throw ConfigError(where + ".appear_s: must be >= 0");
  const std::string name = o.contains("name") ? get<std::string>(o["name"], where + ".name") : type + std::to_string(index);
  if (type == "rigid") {
    check_keys(o, where, {"type", "name", "appear_s", "shape", "half_extents", "radius", "file", "vertices", "triangles", "scale", "position",
                          "rotation_deg", "velocity", "angular_velocity", "material", "stiffness"});
    solver::RigidDesc d;
    d.name = name;
    if (!o.contains("shape")) throw ConfigError(where + ".shape: required (box, sphere or mesh)");
    rigid_shape(o, where, diameter, base_dir, d);
    d.pose.t = o.contains("position") ? get_vec3(o["position"], where + ".position") : Vec3{0, 0, 0};
    if (o.contains("rotation_deg")) d.pose.R = rotation_from_degrees(get_vec3(o["rotation_deg"], where + ".rotation_deg"));
    read_field(o, "velocity", where, d.velocity);
    read_field(o, "angular_velocity", where, d.angular_velocity);
    read_field(o, "stiffness", where, d.stiffness);
    d.material = material_of(o, where, named, d.material);
    t.desc = d;
  } else if (type == "cloth") {
    check_keys(o, where, {"type", "name", "appear_s", "origin", "edge_u", "edge_v", "resolution", "pinned",
                          "velocity", "material", "stretch_stiffness", "bend_stiffness", "drag", "lift",
                          "self_collision"});
    solver::ClothDesc d;
    d.name = name;
    read_field(o, "origin", where, d.origin);
    read_field(o, "edge_u", where, d.edge_u);
    read_field(o, "edge_v", where, d.edge_v);
    if (o.contains("resolution")) {
      const json& r = o["resolution"];
      if (!r.is_array() || r.size() != 2) throw ConfigError(where + ".resolution: expected [nu, nv]");
      d.nu = get<int>(r[0], where + ".resolution");
      d.nv = get<int>(r[1], where + ".resolution");
    }
    if (o.contains("pinned")) {
      const json& p = o["pinned"];
      if (!p.is_array()) throw ConfigError(where + ".pinned: expected [[i, j], ...] grid positions");
      for (const json& q : p) {
        if (!q.is_array() || q.size() != 2) throw ConfigError(where + ".pinned: expected [[i, j], ...] grid positions");
        const int i = get<int>(q[0], where + ".pinned"), jj = get<int>(q[1], where + ".pinned");
        if (i < 0 || i >= d.nu || jj < 0 || jj >= d.nv)
          throw ConfigError(where + ".pinned: [" + std::to_string(i) + ", " + std::to_string(jj) +
                            "] is outside the " + std::to_string(d.nu) + " x " + std::to_string(d.nv) + " grid");
        d.pinned.push_back(i + d.nu * jj);
      }
    }
    read_field(o, "velocity", where, d.velocity);
    read_field(o, "stretch_stiffness", where, d.stretch_stiffness);
    read_field(o, "bend_stiffness", where, d.bend_stiffness);
    read_field(o, "drag", where, d.drag);
    read_field(o, "lift", where, d.lift);
    read_field(o, "self_collision", where, d.self_collision);
    d.material = material_of(o, where, named, d.material);
    t.desc = d;
  } else if (type == "fluid_block") {
    check_keys(o, where, {"type", "name", "appear_s", "min", "max", "velocity", "material"});
    if (!o.contains("min") || !o.contains("max")) throw ConfigError(where + ": a fluid_block needs min and max corners");
    const Vec3 lo = get_vec3(o["min"], where + ".min"), hi = get_vec3(o["max"], where + ".max");
    if (!(lo.x < hi.x && lo.y < hi.y && lo.z < hi.z)) throw ConfigError(where + ".max: must exceed min on every axis");
    solver::FluidDesc d;
    d.name = name;
    const float s = solver::fluid_spacing(params);
    try {
      d.positions = solver::fluid_block_points(lo, hi, s);
    } catch (const std::invalid_argument& e) {
      throw ConfigError(where + ": " + e.what());
    }
    if (d.positions.empty()) throw ConfigError(where + ": the block is smaller than one fluid particle spacing");
    read_field(o, "velocity", where, d.velocity);
    d.material = material_of(o, where, named, d.material);
    t.desc = d;
  } else if (type == "emitter") {
    check_keys(o, where, {"type", "name", "appear_s", "position", "direction", "speed", "nozzle_radius",
                          "max_particles", "duration_s", "material"});
    solver::EmitterDesc d;
    d.name = name;
    read_field(o, "position", where, d.position);
    read_field(o, "direction", where, d.direction);
    read_field(o, "speed", where, d.speed);
    read_field(o, "nozzle_radius", where, d.nozzle_radius_m);
    read_field(o, "max_particles", where, d.max_particles);
    read_field(o, "duration_s", where, d.stop_s);
    d.material = material_of(o, where, named, d.material);
    t.desc = d;
  } else {
    throw ConfigError(where + ".type: expected rigid, cloth, fluid_block or emitter, got '" + type + "'");
  }
  return t;
}

SceneSpec parse_scene(const json& j, const std::string& base_dir) {
  check_keys(j, "", {"solver", "materials", "objects", "description"});
  SceneSpec spec;
  if (j.contains("solver")) parse_solver_section(j["solver"], spec.params, &spec.capacity);
  try {
    solver::validate(spec.params);
  } catch (const std::invalid_argument& e) {
    throw ConfigError(e.what());
  }
  if (spec.capacity < 1 || spec.capacity > (1 << 26)) throw ConfigError("solver.capacity: 1 to 67108864 particles");

  std::map<std::string, solver::Material> named;
  if (j.contains("materials")) {
    const json& ms = j["materials"];
    if (!ms.is_object()) throw ConfigError("materials: expected an object of named materials");
    for (auto it = ms.begin(); it != ms.end(); ++it)
      named[it.key()] = parse_material(it.value(), "materials." + it.key(), solver::Material{});
  }
  if (!j.contains("objects")) return spec;
  const json& objs = j["objects"];
  if (!objs.is_array()) throw ConfigError("objects: expected an array");
  for (std::size_t n = 0; n < objs.size(); ++n)
    spec.objects.push_back(
        parse_scene_object(objs[n], "objects[" + std::to_string(n) + "]", spec.params, base_dir, named, int(n)));
  std::stable_sort(spec.objects.begin(), spec.objects.end(),
                   [](const TimedObject& a, const TimedObject& b) { return a.appear_s < b.appear_s; });
  return spec;
}

SceneSpec load_scene_file(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw ConfigError(path + ": cannot open scene file");
  json j;
  try {
    f >> j;
  } catch (const json::exception& e) {
    throw ConfigError(path + ": not valid JSON: " + e.what());
  }
  const auto slash = path.find_last_of('/');
  try {
    return parse_scene(j, slash == std::string::npos ? "." : path.substr(0, slash));
  } catch (const ConfigError& e) {
    throw ConfigError(path + ": " + e.what());
  }
}

}  // namespace arsim
