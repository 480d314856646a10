// Integration stages: emission, prediction, the velocity update, writing the
// grid-order state back to particle order, and sleeping and waking.
#include "solver/solver_impl.h"

namespace arsim::solver {

void ParticleSolver::Impl::emit(float dt) {
  const float s = fluid_spacing();
  for (auto& e : emitters) {
    e.age += dt;
    if (e.age < e.desc.start_s || e.age > e.desc.stop_s || e.emitted >= e.desc.max_particles) continue;
    e.pending_m += e.desc.speed * dt;
    const Vec3 dir = normalized(e.desc.direction);
    const Vec3 helper = std::fabs(dir.y) < 0.9f ? Vec3{0, 1, 0} : Vec3{1, 0, 0};
    const Vec3 a = normalized(cross(dir, helper)), b = cross(dir, a);
    const float w_fluid = 1.0f / fluid_mass();
    const uint32_t ph = uint32_t(e.object) | kPhaseFluid;
    const int rings = int(std::floor(e.desc.nozzle_radius_m / s));
    const float r2 = e.desc.nozzle_radius_m * e.desc.nozzle_radius_m;
    HostParticles hp;
    while (e.pending_m >= s) {
      e.pending_m -= s;
      // This disc left the nozzle pending_m ago (in distance) within the frame.
      const Vec3 c = e.desc.position + dir * e.pending_m;
      for (int i = -rings; i <= rings; ++i)
        for (int j = -rings; j <= rings; ++j) {
          if (float(i * i + j * j) * s * s > r2) continue;
          if (e.emitted + hp.size() >= e.desc.max_particles) continue;
          const Vec3 q = c + a * (float(i) * s) + b * (float(j) * s);
          hp.push(q, dir * e.desc.speed, q, w_fluid, ph, e.material);
        }
    }
    int room = capacity - n;
    if (hp.size() > room) {
      reclaim_retired_fluid();
      room = capacity - n;
    }
    if (hp.size() > room) {
      capacity_dropped += hp.size() - room;
      const std::size_t keep = std::size_t(std::max(room, 0));
      hp.x.resize(keep), hp.v.resize(keep), hp.rest.resize(keep), hp.w.resize(keep), hp.phase.resize(keep),
          hp.material.resize(keep);
    }
    if (hp.size() == 0) continue;
    ObjectInfo& o = objects[std::size_t(e.object)];
    o.ranges.push_back({n, hp.size()});
    o.count += hp.size();
    if (o.asleep) asleep_dirty = true;
    o.asleep = false;
    o.still_frames = 0;
    e.emitted += hp.size();
    append(hp);
  }
}

// The prediction also keys each particle's cell for the neighbour grid
// (grid.h) and clears the grid's table: the grid's own launch for that read
// back the predictions this one had just written.
void ParticleSolver::Impl::predict(float h, bool key_cells) {
  const ParticlesView particles = particles_view();
  const BodiesView rigid = bodies_view();
  const Vec3 g = params.gravity;
  const float damp = fmaxf(0.0f, 1.0f - params.damping * h);
  const float vmax = params.max_speed;
  const Vec3 lo = params.bounds_min, hi = params.bounds_max;
  const bool turn = rigid_awake;
  size_grid_table();
  const GridView gv = grid_view();
  uint32_t* cell_key = keys.data();
  int* slot_particle = order.data();
  // Every pass that read the table's starts has finished before this one.
  int* first_of_cell = cell_start.data();
  const int count = n, entries = key_cells ? int(table_size) : 0;
  const auto prediction = [=] ARSIM_DEVICE_LAMBDA(int i) -> Vec3 {
    const uint32_t ph = particles.phase[i];
    if ((ph & (kPhaseRetired | kPhaseAsleep)) || particles.inverse_mass[i] <= 0.0f) {
      particles.velocity[i] = Vec3{0, 0, 0};
      return particles.position[i];
    }
    const Vec3 xi = particles.position[i];
    Vec3 vi = (particles.velocity[i] + g * h) * damp;
    Vec3 pi = xi + vi * h;
    // A rigid particle turns with its body over the substep, on the arc,
    // not along its tangent: a straight step matched back onto the body
    // turns it by atan(w h) instead of w h, and a spinning ball lost a third
    // of its spin every 60 substeps.
    const int body = particles.body[i];
    if (turn && body >= 0 && rigid.now[body].stiffness >= 1.0f) {
      const Vec3 centre_v = (rigid.velocity[body] + g * h) * damp;
      const Vec3 q = xi - rigid.centroid[body];
      pi = rigid.centroid[body] + centre_v * h + rotate_by(rigid.spin[body] * (h * damp), q);
      vi = (pi - xi) * (1.0f / h);
    }
    const float s = norm(vi);
    if (s > vmax) {
      vi = vi * (vmax / s);
      pi = xi + vi * h;
    }
    // A rigid body leaves as a whole, when its centre does.
    const Vec3 q = body >= 0 ? rigid.now[body].center : pi;
    if (!is_finite(pi) || !is_finite(q) || q.x < lo.x || q.y < lo.y || q.z < lo.z || q.x > hi.x || q.y > hi.y ||
        q.z > hi.z) {
      // Left the simulated region (or was fed a non-finite state): retire it
      // where it is rather than let it wander the neighbour grid forever.
      particles.phase[i] = ph | kPhaseRetired;
      particles.velocity[i] = Vec3{0, 0, 0};
      if (!is_finite(xi)) particles.position[i] = lo;
      return is_finite(xi) ? xi : lo;
    }
    particles.velocity[i] = vi;
    return pi;
  };
  kernel("predict", std::max(count, entries), [=] ARSIM_DEVICE_LAMBDA(int i) {
    if (i < entries) first_of_cell[i] = -1;
    if (i >= count) return;
    const Vec3 p = prediction(i);
    particles.predicted[i] = p;
    if (key_cells) cell_key[i] = gv.hash(gv.cell_of(p));  // read only where the grid is sorted
    slot_particle[i] = i;
  });
}

// The fluid's friction against the scene reads only the particle's own state
// and the plane of its substep, so it runs in the same pass: the rigid
// passes between (rigid_velocity, rigid_scene_friction) touch only bodies.
void ParticleSolver::Impl::velocity_update(float h, bool fluid_friction) {
  const SortedParticles sorted = sorted_view();
  const float inv_h = 1.0f / h;
  const FluidSceneFriction friction{sorted,
                                    fluid_state(),
                                    scene_planes_view(),
                                    1.1f * (params.radius + params.collision_margin),
                                    params.fluid.scene_friction,
                                    params.gravity,
                                    h};
  const ParticleVelocity velocity{sorted, inv_h};
  kernel("velocity_update", n, [=] ARSIM_DEVICE_LAMBDA(int k) {
    velocity(k);
    if (fluid_friction) friction.apply(k);
  });
}

void ParticleSolver::Impl::write_back() {
  const WriteBack write{sorted_view(), particles_view()};
  kernel("write_back", n, [=] ARSIM_DEVICE_LAMBDA(int k) { write(k); });
}

void ParticleSolver::Impl::wake_test() {
  // Sleeping particles the scene now reaches into (the fused model moved or
  // grew under them) wake their object.
  if (!scene.present) return;
  const ParticlesView particles = particles_view();
  const ObjectFlags object = object_flags();
  const scene::SceneSdf sdf = scene;
  const float r = params.radius;
  kernel("wake_test", n, [=] ARSIM_DEVICE_LAMBDA(int i) {
    const uint32_t ph = particles.phase[i];
    if (!(ph & kPhaseAsleep) || (ph & kPhaseRetired)) return;
    float d;
    Vec3 nrm;
    if (sdf.query_within(particles.position[i], 0.8f * r, d, nrm)) object.wake[phase_object(ph)] = 1;
  });
}

void ParticleSolver::Impl::count_retired() {
  const ParticlesView particles = particles_view();
  int* retired_counter = retired_count.data();
  zero(retired_count);
  kernel("count_retired", n, [=] ARSIM_DEVICE_LAMBDA(int i) {
    if (particles.phase[i] & kPhaseRetired) atomic_add(retired_counter, 1);
  });
}

// Each awake object's fastest particle, for the sleep decisions settle()
// makes once the frame is done.
void ParticleSolver::Impl::measure_sleep() {
  if (objects.empty()) return;
  const ParticlesView particles = particles_view();
  const ObjectFlags object = object_flags();
  bool any_awake = false;
  for (const auto& o : objects) any_awake = any_awake || !o.asleep;
  // With everything asleep there is nothing to measure: only wake flags
  // count; with sleeping switched off no speed can put anything to sleep.
  if (!any_awake || !(params.sleep_speed > 0.0f)) return;
  zero(object_speed);
  kernel("sleep_speeds", n, [=] ARSIM_DEVICE_LAMBDA(int i) {
    const uint32_t ph = particles.phase[i];
    if ((ph & (kPhaseRetired | kPhaseAsleep)) || particles.inverse_mass[i] <= 0.0f) return;
    atomic_max_nonneg(&object.speed[phase_object(ph)], norm(particles.velocity[i]));
  });
}

// The sleep decisions from the last frame's speeds and wake flags (per
// object id), and the phases of the particles whose object changed.
void ParticleSolver::Impl::apply_sleep(const int* speed_bits, const int* wake) {
  const int nobj = int(objects.size());
  if (nobj == 0) return;
  for (int o = 0; o < nobj; ++o) {
    ObjectInfo& obj = objects[std::size_t(o)];
    if (obj.removed) continue;
    if (obj.asleep) {
      if (wake[o]) {
        obj.asleep = false;
        obj.still_frames = 0;
        asleep_dirty = true;
      }
      continue;
    }
    float speed;
    std::memcpy(&speed, &speed_bits[o], sizeof speed);
    obj.still_frames = speed < params.sleep_speed ? obj.still_frames + 1 : 0;
    if (params.sleep_speed > 0.0f && obj.still_frames >= params.sleep_frames) {
      obj.asleep = true;
      asleep_dirty = true;
    }
  }
  if (!asleep_dirty) return;
  asleep_dirty = false;
  changed();
  std::vector<uint8_t> flags(static_cast<std::size_t>(nobj));
  for (int o = 0; o < nobj; ++o) flags[std::size_t(o)] = objects[std::size_t(o)].asleep ? 1 : 0;
  object_asleep.upload(flags);
  const ParticlesView particles = particles_view();
  const ObjectFlags uploaded = object_flags();  // after the upload, which may move the buffer
  kernel("sleep_flags", n, [=] ARSIM_DEVICE_LAMBDA(int i) {
    const uint32_t ph = particles.phase[i];
    if (uploaded.asleep[phase_object(ph)]) {
      particles.phase[i] = ph | kPhaseAsleep;
      particles.velocity[i] = Vec3{0, 0, 0};
    } else {
      particles.phase[i] = ph & ~kPhaseAsleep;
    }
  });
}

}  // namespace arsim::solver
