#include "commands.h"

#include <spdlog/spdlog.h>

#include <cmath>
#include <sstream>

#include "config.h"
#include "fields.h"
#include "solver/shapes.h"

namespace arsim {
namespace {

v1::ObjectKind wire_kind(solver::ObjectKind k) {
  switch (k) {
    case solver::ObjectKind::Rigid:
      return v1::OBJECT_KIND_RIGID;
    case solver::ObjectKind::Cloth:
      return v1::OBJECT_KIND_CLOTH;
    case solver::ObjectKind::Fluid:
      return v1::OBJECT_KIND_FLUID;
    default:
      return v1::OBJECT_KIND_UNSPECIFIED;
  }
}

v1::Reply refusal(const v1::Command& c, const std::string& field, const std::string& message) {
  v1::Reply r;
  r.set_request_id(c.request_id());
  r.set_ok(false);
  r.mutable_error()->set_field(field);
  r.mutable_error()->set_message(message);
  return r;
}

std::string str(Vec3 v) {
  std::ostringstream s;
  s << "(" << v.x << ", " << v.y << ", " << v.z << ")";
  return s.str();
}

}  // namespace

v1::ObjectRegistry object_registry(const SimRunner& sim, uint64_t sequence, bool with_surfaces) {
  v1::ObjectRegistry reg;
  reg.set_sequence(sequence);
  const auto& objects = sim.solver().objects();
  for (std::size_t i = 0; i < objects.size(); ++i) {
    const auto& o = objects[i];
    // A removed object has no particles left: it leaves the registry, which
    // stays the size of the scene however many objects came and went.
    if (o.removed) continue;
    auto* info = reg.add_objects();
    info->set_id(uint32_t(i));
    info->set_name(o.name);
    info->set_kind(wire_kind(o.kind));
    int count = 0;
    for (const auto& r : o.ranges) count += r.second;
    info->set_particles(uint32_t(count));
    info->set_asleep(o.asleep);
    info->set_removed(o.removed);
    const solver::TriangleSurface* surface = with_surfaces ? sim.rigid_surface(int(i)) : nullptr;
    if (surface && !surface->triangles.empty()) {
      static_assert(sizeof(Vec3) == 12, "vertices travel as packed float32 triples");
      std::vector<uint32_t> tri;
      tri.reserve(surface->triangles.size() * 3);
      for (const auto& t : surface->triangles) tri.insert(tri.end(), {uint32_t(t[0]), uint32_t(t[1]), uint32_t(t[2])});
      auto* sf = info->mutable_surface();
      sf->set_vertices(surface->vertices.data(), surface->vertices.size() * sizeof(Vec3));
      sf->set_triangles(tri.data(), tri.size() * sizeof(uint32_t));
      sf->set_smooth(surface->smooth);
    }
  }
  return reg;
}

void CommandExecutor::check_inside(Vec3 p, const std::string& field) const {
  const Vec3 lo = bounds_.min, hi = bounds_.max;
  if (!(p.x >= lo.x && p.y >= lo.y && p.z >= lo.z && p.x <= hi.x && p.y <= hi.y && p.z <= hi.z))
    throw ConfigError(field, str(p) + " is outside the scene bounds " + str(lo) + " to " + str(hi));
}

v1::Reply CommandExecutor::spawn(const google::protobuf::Message& msg, const std::string& field,
                                 const std::string& type, bool camera, const Rigid3& T, const v1::Command& c) {
  // The message's fields by the names a scene file's entry has; where they
  // are in camera coordinates is the command's, not the object's.
  const std::unique_ptr<Fields> fields = message_fields(msg, {"coordinates"});
  const solver::SolverParams& params = sim_.solver().params();
  const int next_id = int(sim_.solver().objects().size());
  TimedObject t = parse_object_of_type(type, *fields, field, params, "", {}, next_id, sim_.solver().capacity());
  const bool direction_given = fields->has("direction");
  const Mat3& R = T.R;
  std::visit(
      [&](auto& d) {
        using D = std::decay_t<decltype(d)>;
        if constexpr (std::is_same_v<D, solver::RigidDesc>) {
          if (camera) {
            d.pose = T * d.pose;
            d.velocity = R * d.velocity;
            d.angular_velocity = R * d.angular_velocity;
          }
          check_inside(d.pose.t, field + ".position");
        } else if constexpr (std::is_same_v<D, solver::ClothDesc>) {
          if (camera) {
            d.origin = T * d.origin;
            d.edge_u = R * d.edge_u;
            d.edge_v = R * d.edge_v;
            d.velocity = R * d.velocity;
          }
          check_inside(d.origin, field + ".origin");
          check_inside(d.origin + d.edge_u + d.edge_v, field + ".edge_u + edge_v");
        } else if constexpr (std::is_same_v<D, solver::FluidDesc>) {
          for (Vec3& p : d.positions) {
            if (camera) p = T * p;
            check_inside(p, field + ".min/max");
          }
          if (camera) d.velocity = R * d.velocity;
        } else {
          if (camera) {
            d.position = T * d.position;
            if (direction_given) d.direction = R * d.direction;
          }
          if (!direction_given) {
            const Vec3 g = params.gravity;
            if (norm(g) > 0) d.direction = g * (1.0f / norm(g));
          }
          check_inside(d.position, field + ".position");
        }
      },
      t.desc);
  v1::Reply r;
  r.set_request_id(c.request_id());
  r.set_ok(true);
  r.set_object_id(uint32_t(sim_.spawn(t.desc)));
  return r;
}

v1::Reply CommandExecutor::execute(const v1::Command& c, const Rigid3& camera_to_world) {
  std::string field;
  try {
    v1::Reply r;
    switch (c.action_case()) {
      case v1::Command::kSpawnRigid:
        field = "spawn_rigid";
        r = spawn(c.spawn_rigid(), field, "rigid", c.spawn_rigid().coordinates() == v1::COORDINATES_CAMERA,
                  camera_to_world, c);
        break;
      case v1::Command::kSpawnCloth:
        field = "spawn_cloth";
        r = spawn(c.spawn_cloth(), field, "cloth", c.spawn_cloth().coordinates() == v1::COORDINATES_CAMERA,
                  camera_to_world, c);
        break;
      case v1::Command::kSpawnFluidBlock:
        field = "spawn_fluid_block";
        r = spawn(c.spawn_fluid_block(), field, "fluid_block",
                  c.spawn_fluid_block().coordinates() == v1::COORDINATES_CAMERA, camera_to_world, c);
        break;
      case v1::Command::kSpawnEmitter:
        field = "spawn_emitter";
        r = spawn(c.spawn_emitter(), field, "emitter", c.spawn_emitter().coordinates() == v1::COORDINATES_CAMERA,
                  camera_to_world, c);
        break;
      case v1::Command::kRemove: {
        field = "remove.object_id";
        const auto& objects = sim_.solver().objects();
        const uint32_t id = c.remove().object_id();
        if (id >= objects.size())
          throw ConfigError(
              field, "no object " + std::to_string(id) + " (the server has " + std::to_string(objects.size()) + ")");
        if (objects[id].removed) throw ConfigError(field, "object " + std::to_string(id) + " is removed already");
        sim_.remove(int(id));
        r.set_ok(true);
        r.set_object_id(id);
        break;
      }
      case v1::Command::kReset:
        field = "reset";
        sim_.reset();
        r.set_ok(true);
        break;
      case v1::Command::kSetSolverParams: {
        field = "set_solver_params";
        solver::SolverParams p = sim_.solver().params();
        parse_solver_section(*message_fields(c.set_solver_params()), field, p, nullptr);
        try {
          sim_.set_params(p);
        } catch (const std::invalid_argument& e) {
          throw ConfigError(e.what());
        }
        r.set_ok(true);
        break;
      }
      case v1::Command::kRequestKeyframe:
        if (!keyframe_)
          return refusal(c, "request_keyframe", "this server sends no video (start it with --stream-video)");
        field = "request_keyframe";
        keyframe_();
        r.set_ok(true);
        break;
      default:
        return refusal(c, "action", "not one this server carries out here");
    }
    r.set_request_id(c.request_id());
    *r.mutable_objects() = object_registry(sim_, 0).objects();
    return r;
  } catch (const ConfigError& e) {
    // The solver's own checks name its parameters as a scene file does ("solver.substeps").
    if (field == "set_solver_params" && e.field().rfind("solver.", 0) == 0)
      return refusal(c, field + e.field().substr(6), e.message());
    return refusal(c, e.field().empty() ? field : e.field(), e.message());
  } catch (const std::invalid_argument& e) {
    return refusal(c, field, e.what());
  } catch (const std::exception& e) {
    // Anything else (out of memory, say) refuses this command; the server goes on.
    return refusal(c, field, std::string("cannot carry this out: ") + e.what());
  }
}

}  // namespace arsim
