// arsim-spawn: spawns rigid bodies, cloth and fluid into a running server's
// scene, removes them, resets, or sets solver parameters. Every parameter
// has a default; positions are in the camera's frame unless --world, so a
// bare `arsim-spawn fluid` pours water in front of the camera.
#include <iostream>
#include <map>

#include "common.h"

namespace {

using arsim::client::parse_floats;
namespace v1 = arsim::v1;

// A flag holding "x,y,z" that fills a repeated float field when given.
struct VecFlag {
  std::string text;
  std::string name;
  std::size_t n = 3;
  void add(CLI::App* app, const std::string& flag, const std::string& help, std::size_t count = 3) {
    name = flag;
    n = count;
    app->add_option(flag, text, help);
  }
  template <class Field>
  void fill(Field* field, const std::vector<float>& fallback = {}) const {
    const std::vector<float> v = text.empty() ? fallback : parse_floats(name, text, n);
    for (float x : v) field->Add(x);
  }
};

struct MaterialFlags {
  std::optional<float> friction, density;
  void add(CLI::App* app) {
    app->add_option("--friction", friction, "Coulomb friction (static and dynamic)");
    app->add_option("--density", density, "kg/m^3 (cloth: kg/m^2)");
  }
  void fill(v1::Material* m) const {
    if (friction) m->set_friction(*friction);
    if (density) m->set_density(*density);
  }
};

void print_registry(const google::protobuf::RepeatedPtrField<v1::ObjectInfo>& objects) {
  static const char* kinds[] = {"?", "rigid", "cloth", "fluid"};
  for (const auto& o : objects)
    std::cout << "  " << o.id() << "  " << kinds[std::min<int>(o.kind(), 3)] << "  '" << o.name() << "'  " << o.particles()
              << " particles" << (o.removed() ? "  removed" : o.asleep() ? "  asleep" : "") << "\n";
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"arsim-spawn: spawn objects into a running arsim-server, or change its simulation"};
  arsim::client::ConnectFlags connect;
  connect.add_to(app);
  bool world = false;
  app.add_flag("--world", world, "positions and directions in the world frame (default: the camera's, x right, y down, z forward)");
  std::string name;
  app.add_option("--name", name, "the object's name");
  app.require_subcommand(1);

  auto* rigid = app.add_subcommand("rigid", "a rigid body (default: a 10 cm box 0.8 m in front of the camera)");
  std::string shape = "box";
  VecFlag half, position_r, rotation, velocity_r, angular;
  std::optional<float> radius, stiffness;
  rigid->add_option("--shape", shape, "box or sphere")->check(CLI::IsMember({"box", "sphere"}));
  half.add(rigid, "--half-extents", "box half extents x,y,z in metres (default 0.05,0.05,0.05)");
  rigid->add_option("--radius", radius, "sphere radius in metres (default 0.05)");
  position_r.add(rigid, "--position", "x,y,z (default 0,0,0.8)");
  rotation.add(rigid, "--rotation", "degrees about x, then y, then z");
  velocity_r.add(rigid, "--velocity", "m/s");
  angular.add(rigid, "--angular-velocity", "rad/s");
  rigid->add_option("--stiffness", stiffness, "shape matching stiffness in (0, 1]");
  MaterialFlags mat_r;
  mat_r.add(rigid);

  auto* cloth = app.add_subcommand("cloth", "a cloth sheet (default: 40 x 40 cm, 20 x 20 particles, two corners pinned)");
  VecFlag origin, edge_u, edge_v, velocity_c, resolution;
  std::vector<std::string> pins;
  bool no_pins = false;
  origin.add(cloth, "--origin", "a corner x,y,z (default -0.2,-0.2,0.7)");
  edge_u.add(cloth, "--edge-u", "first edge x,y,z (default 0.4,0,0)");
  edge_v.add(cloth, "--edge-v", "second edge x,y,z (default 0,0,0.4)");
  resolution.add(cloth, "--resolution", "particles nu,nv (default 20,20)", 2);
  cloth->add_option("--pin", pins, "grid position i,j to pin (repeatable; default the two corners of the first row)");
  cloth->add_flag("--no-pins", no_pins, "pin nothing (the sheet falls)");
  velocity_c.add(cloth, "--velocity", "m/s");
  MaterialFlags mat_c;
  mat_c.add(cloth);

  auto* fluid = app.add_subcommand("fluid", "fluid: a pouring nozzle (default), or a block with --min/--max");
  VecFlag position_f, direction, lo, hi, velocity_f;
  std::optional<float> speed, nozzle, duration;
  std::optional<int> max_particles;
  position_f.add(fluid, "--position", "nozzle x,y,z (default 0,-0.2,0.8)");
  direction.add(fluid, "--direction", "pouring direction (default: along gravity)");
  fluid->add_option("--speed", speed, "m/s (default 1)");
  fluid->add_option("--nozzle-radius", nozzle, "metres (default 0.03)");
  fluid->add_option("--max-particles", max_particles, "the most particles it pours (default 3000)");
  fluid->add_option("--duration", duration, "seconds it pours");
  lo.add(fluid, "--min", "a block's minimum corner x,y,z");
  hi.add(fluid, "--max", "a block's maximum corner x,y,z");
  velocity_f.add(fluid, "--velocity", "a block's initial velocity");
  MaterialFlags mat_f;
  mat_f.add(fluid);

  auto* remove = app.add_subcommand("remove", "remove an object by id");
  int remove_id = -1;
  remove->add_option("id", remove_id, "object id (see `objects`)")->required()->check(CLI::NonNegativeNumber);
  auto* reset = app.add_subcommand("reset", "remove every object");
  auto* objects = app.add_subcommand("objects", "list the server's objects");

  auto* params = app.add_subcommand("params", "set solver parameters (only those given change)");
  std::optional<int> substeps, iterations;
  std::optional<float> damping, viscosity, vorticity, cohesion, sleep_speed;
  VecFlag gravity, wind;
  params->add_option("--substeps", substeps, "substeps a frame");
  params->add_option("--iterations", iterations, "solver iterations a substep");
  gravity.add(params, "--gravity", "m/s^2 x,y,z (world frame)");
  wind.add(params, "--wind", "m/s x,y,z (world frame)");
  params->add_option("--damping", damping, "velocity damping per second");
  params->add_option("--sleep-speed", sleep_speed, "m/s below which objects fall asleep (0: never)");
  params->add_option("--viscosity", viscosity, "fluid XSPH viscosity");
  params->add_option("--vorticity", vorticity, "fluid vorticity confinement");
  params->add_option("--cohesion", cohesion, "fluid cohesion");

  CLI11_PARSE(app, argc, argv);
  const auto coords = world ? v1::COORDINATES_WORLD : v1::COORDINATES_CAMERA;

  v1::Command c;
  try {
    if (rigid->parsed()) {
      auto* r = c.mutable_spawn_rigid();
      r->set_name(name);
      r->set_shape(shape);
      if (shape == "box") half.fill(r->mutable_half_extents(), {0.05f, 0.05f, 0.05f});
      else r->set_radius(radius.value_or(0.05f));
      position_r.fill(r->mutable_position(), {0, 0, 0.8f});
      rotation.fill(r->mutable_rotation_deg());
      velocity_r.fill(r->mutable_velocity());
      angular.fill(r->mutable_angular_velocity());
      if (stiffness) r->set_stiffness(*stiffness);
      mat_r.fill(r->mutable_material());
      r->set_coordinates(coords);
    } else if (cloth->parsed()) {
      auto* s = c.mutable_spawn_cloth();
      s->set_name(name);
      origin.fill(s->mutable_origin(), {-0.2f, -0.2f, 0.7f});
      edge_u.fill(s->mutable_edge_u(), {0.4f, 0, 0});
      edge_v.fill(s->mutable_edge_v(), {0, 0, 0.4f});
      const std::vector<float> res = resolution.text.empty() ? std::vector<float>{20, 20}
                                                              : parse_floats("--resolution", resolution.text, 2);
      for (float x : res) s->add_resolution(int(x));
      if (!no_pins) {
        if (pins.empty()) pins = {"0,0", std::to_string(int(res[0]) - 1) + ",0"};
        for (const auto& p : pins)
          for (float x : parse_floats("--pin", p, 2)) s->add_pinned(int(x));
      }
      velocity_c.fill(s->mutable_velocity());
      mat_c.fill(s->mutable_material());
      s->set_coordinates(coords);
    } else if (fluid->parsed()) {
      if (!lo.text.empty() || !hi.text.empty()) {
        auto* b = c.mutable_spawn_fluid_block();
        b->set_name(name);
        lo.fill(b->mutable_min(), {-0.1f, -0.1f, 0.7f});
        hi.fill(b->mutable_max(), {0.1f, 0.1f, 0.9f});
        velocity_f.fill(b->mutable_velocity());
        mat_f.fill(b->mutable_material());
        b->set_coordinates(coords);
      } else {
        auto* e = c.mutable_spawn_emitter();
        e->set_name(name);
        position_f.fill(e->mutable_position(), {0, -0.2f, 0.8f});
        direction.fill(e->mutable_direction());
        e->set_speed(speed.value_or(1.0f));
        e->set_nozzle_radius(nozzle.value_or(0.03f));
        e->set_max_particles(max_particles.value_or(3000));
        if (duration) e->set_duration_s(*duration);
        mat_f.fill(e->mutable_material());
        e->set_coordinates(coords);
      }
    } else if (remove->parsed()) {
      c.mutable_remove()->set_object_id(uint32_t(remove_id));
    } else if (reset->parsed()) {
      c.mutable_reset();
    } else if (objects->parsed()) {
      c.mutable_snapshot();
    } else if (params->parsed()) {
      auto* p = c.mutable_set_solver_params();
      if (substeps) p->set_substeps(*substeps);
      if (iterations) p->set_iterations(*iterations);
      gravity.fill(p->mutable_gravity());
      wind.fill(p->mutable_wind());
      if (damping) p->set_damping(*damping);
      if (sleep_speed) p->set_sleep_speed(*sleep_speed);
      if (viscosity) p->mutable_fluid()->set_viscosity(*viscosity);
      if (vorticity) p->mutable_fluid()->set_vorticity(*vorticity);
      if (cohesion) p->mutable_fluid()->set_cohesion(*cohesion);
    }
  } catch (const CLI::Error& e) {
    return app.exit(e);
  }

  try {
    zmq::context_t ctx(1);
    arsim::wire::CommandClient client(ctx, connect.options());
    const v1::Reply r = client.request(c, connect.timeout_ms);
    if (!r.ok()) {
      std::cerr << "arsim-spawn: refused" << (r.error().field().empty() ? "" : " (" + r.error().field() + ")") << ": "
                << r.error().message() << "\n";
      return 1;
    }
    if (objects->parsed()) {
      std::cout << r.objects_size() << " objects\n";
      print_registry(r.objects());
    } else if (c.action_case() >= v1::Command::kSpawnRigid && c.action_case() <= v1::Command::kSpawnEmitter) {
      std::cout << "ok: object " << r.object_id() << "\n";
    } else {
      std::cout << "ok\n";
    }
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "arsim-spawn: " << e.what() << "\n";
    return 1;
  }
}
