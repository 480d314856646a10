// Objects: adding rigid bodies, cloth, fluid and emitters, and removing them
// (compaction of the particle state).
#include "solver/solver_impl.h"

namespace arsim::solver {

void ParticleSolver::Impl::allocate() {
  const std::size_t c = std::size_t(capacity);
  for (auto* b : {&x, &v, &p, &rest, &sp, &sp_next, &sx, &sv, &sv_next, &srest, &omega, &fluid_normal,
                  &surface_normal, &ssurface_normal, &scene_density_grad, &pair_slip})
    b->resize(c);
  for (auto* b : {&w, &sw, &lambda, &density, &scene_push, &contact_depth, &stabilised, &surface_depth,
                  &ssurface_depth, &pair_static_cap, &pair_kinetic_cap})
    b->resize(c);
  aero_force.resize(c);
  contact_normal.resize(c);
  plane_normal.resize(c);
  plane_offset.resize(c);
  moved_count.resize(1);
  retired_count.resize(1);
  phase.resize(c), sphase.resize(c), keys.resize(c), surface_open.resize(c), ssurface_open.resize(c);
  for (auto* b : {&material, &smat, &order, &rank, &rigid_particle_body, &contact_count, &sbody, &neighbour_count,
                  &pair_contacts})
    b->resize(c);
  aero_force.fill_zero();
  density.fill_zero();
  rigid_particle_body_host.assign(c, -1);
  rigid_particle_body.upload(rigid_particle_body_host);
}

// Objects of one material share its entry: a server that spawns and removes
// objects for hours keeps a table of the materials in use, not of every spawn.
int ParticleSolver::Impl::add_material(const Material& m) {
  for (std::size_t i = 0; i < materials.size(); ++i)
    if (std::memcmp(&materials[i], &m, sizeof m) == 0) return int(i);
  materials.push_back(m);
  d_materials.upload(materials);
  return int(materials.size()) - 1;
}

void ParticleSolver::Impl::require_room(int count, const std::string& what) {
  require(count > 0, what + ": has no particles");
  if (count > capacity - n) reclaim_retired_fluid();
  require(count <= capacity - n, what + ": " + std::to_string(count) + " particles exceed the remaining capacity " +
                                     std::to_string(capacity - n) + " (capacity " + std::to_string(capacity) + ")");
}

// Appends particles (already validated) to the end of the state.
void ParticleSolver::Impl::append(const HostParticles& h) {
  const int m = h.size();
  backend::copy_to_device(x.data() + n, h.x.data(), sizeof(Vec3) * m);
  backend::copy_to_device(v.data() + n, h.v.data(), sizeof(Vec3) * m);
  backend::copy_to_device(p.data() + n, h.x.data(), sizeof(Vec3) * m);
  backend::copy_to_device(rest.data() + n, h.rest.data(), sizeof(Vec3) * m);
  backend::copy_to_device(w.data() + n, h.w.data(), sizeof(float) * m);
  backend::copy_to_device(phase.data() + n, h.phase.data(), sizeof(uint32_t) * m);
  backend::copy_to_device(material.data() + n, h.material.data(), sizeof(int) * m);
  n += m;
  sorted_valid = false;
  changed();
}

int ParticleSolver::Impl::new_object(const std::string& name, ObjectKind kind, int count) {
  ObjectInfo o;
  o.name = name;
  o.kind = kind;
  o.first = n;
  o.count = count;
  if (count > 0) o.ranges.push_back({n, count});
  objects.push_back(o);
  object_body.push_back(-1);
  object_self_collide.push_back(0);
  object_speed.resize(objects.size());
  object_wake.resize(objects.size());
  object_wake.fill_zero();
  std::vector<uint8_t> asleep(objects.size());
  for (std::size_t i = 0; i < objects.size(); ++i) asleep[i] = objects[i].asleep ? 1 : 0;
  object_asleep.upload(asleep);
  return int(objects.size()) - 1;
}

int ParticleSolver::add_rigid(const RigidDesc& d) {
  Impl& s = *impl_;
  s.settle();
  s.changed();
  const std::string what = "rigid '" + d.name + "'";
  validate(d.material, what + ".material");
  require(std::isfinite(d.stiffness) && d.stiffness > 0.0f && d.stiffness <= 1.0f, what + ".stiffness: (0, 1]");
  require(std::isfinite(d.collision_radius) && d.collision_radius >= 0.0f,
          what + ".collision_radius: must be finite and >= 0 (0: the particles collide)");
  require(finite3(d.pose.t) && finite3(d.velocity) && finite3(d.angular_velocity),
          what + ": pose and velocities must be finite");
  for (float m : d.pose.R.m) require(std::isfinite(m), what + ".pose: rotation must be finite");
  for (const Vec3& q : d.local_points) require(finite3(q), what + ".local_points: must be finite (NaN found)");
  s.require_room(int(d.local_points.size()), what);

  Vec3 com{0, 0, 0};
  for (const Vec3& q : d.local_points) com += q;
  com = com / float(d.local_points.size());
  std::vector<Vec3> normals;
  std::vector<float> depths;
  std::vector<uint32_t> open;
  for (const SurfacePoint& q : rigid_surface(d.local_points, 2.0f * s.params.radius))
    normals.push_back(q.normal), depths.push_back(q.depth), open.push_back(q.open_faces);
  const int mat = s.add_material(d.material);
  const int obj = s.new_object(d.name, ObjectKind::Rigid, int(d.local_points.size()));
  const float w = 1.0f / s.solid_mass_of(d.material);
  const Vec3 c = d.pose * com;
  HostParticles hp;
  for (const Vec3& q : d.local_points) {
    const Vec3 xw = d.pose * q;
    const Vec3 vw = d.velocity + cross(d.angular_velocity, xw - c);
    hp.push(xw, vw, q - com, w, uint32_t(obj) | kPhaseRigid | (d.collision_radius > 0.0f ? kPhaseSceneAsBody : 0u), mat);
  }
  RigidBody b;
  b.first = s.n;
  b.count = hp.size();
  b.center = c;
  b.rotation = quat_from_matrix(d.pose.R);
  b.stiffness = d.stiffness;
  b.object = obj;
  b.collision_radius = d.collision_radius;
  b.inverse_mass = w / float(hp.size());
  // The host's bodies hold where they were made; the device's, where they are.
  if (!s.bodies.empty()) s.d_bodies.download(s.bodies.data());
  const int body = int(s.bodies.size());
  s.append(hp);
  for (int i = b.first; i < b.first + b.count; ++i) s.rigid_particle_body_host[std::size_t(i)] = body;
  s.bodies.push_back(b);
  s.body_com_local.push_back(com);
  s.object_body[std::size_t(obj)] = body;
  s.d_bodies.upload(s.bodies);
  if (d.collision_radius > 0.0f) {
    s.ball_list_host.push_back(body);
    s.ball_list.upload(s.ball_list_host);
    s.ball_reaction.resize(s.ball_list_host.size());
  }
  if (s.any_ball()) {
    // Every ball forgets its last contact normal; the next substep finds it again.
    s.ball_contact_normal.resize(s.bodies.size());
    s.ball_contact_normal.fill_zero();
    s.ball_touched.resize(s.bodies.size());
    s.ball_touched.fill_zero();
  }
  backend::copy_to_device(s.rigid_particle_body.data() + b.first, s.rigid_particle_body_host.data() + b.first,
                          sizeof(int) * std::size_t(b.count));
  backend::copy_to_device(s.surface_normal.data() + b.first, normals.data(), sizeof(Vec3) * normals.size());
  backend::copy_to_device(s.surface_depth.data() + b.first, depths.data(), sizeof(float) * depths.size());
  backend::copy_to_device(s.surface_open.data() + b.first, open.data(), sizeof(uint32_t) * open.size());
  return obj;
}

int ParticleSolver::add_cloth(const ClothDesc& d) {
  Impl& s = *impl_;
  s.settle();
  s.changed();
  const std::string what = "cloth '" + d.name + "'";
  validate(d.material, what + ".material");
  require(d.nu >= 2 && d.nv >= 2, what + ".resolution: at least 2 x 2 particles");
  require(finite3(d.origin) && finite3(d.edge_u) && finite3(d.edge_v) && finite3(d.velocity),
          what + ": origin, edges and velocity must be finite");
  const float area = norm(cross(d.edge_u, d.edge_v));
  require(area > 0.0f, what + ".size: the two edges must span an area");
  require(std::isfinite(d.stretch_stiffness) && d.stretch_stiffness > 0.0f && d.stretch_stiffness <= 1.0f,
          what + ".stretch_stiffness: (0, 1]");
  require(std::isfinite(d.bend_stiffness) && d.bend_stiffness >= 0.0f && d.bend_stiffness <= 1.0f,
          what + ".bend_stiffness: [0, 1]");
  require(std::isfinite(d.drag) && d.drag >= 0.0f, what + ".drag: must be >= 0");
  require(std::isfinite(d.lift) && d.lift >= 0.0f, what + ".lift: must be >= 0");
  const int64_t cells = int64_t(d.nu) * d.nv;  // in 64 bits: a hostile resolution must not wrap
  for (int i : d.pinned) require(i >= 0 && i < cells, what + ".pinned: index " + std::to_string(i) + " outside 0.." +
                                                          std::to_string(cells - 1));
  require(cells <= s.capacity, what + ".resolution: " + std::to_string(d.nu) + " x " + std::to_string(d.nv) +
                                   " particles exceed the capacity " + std::to_string(s.capacity));
  const int count = int(cells);
  s.require_room(count, what);

  const int mat = s.add_material(d.material);
  const int obj = s.new_object(d.name, ObjectKind::Cloth, count);
  const float w = 1.0f / (d.material.density * area / float(count));
  std::vector<char> pinned(std::size_t(count), 0);
  for (int i : d.pinned) pinned[std::size_t(i)] = 1;
  const uint32_t ph = uint32_t(obj) | kPhaseCloth | (d.self_collision ? kPhaseSelfCollide : 0u);
  HostParticles hp;
  auto at = [&](int i, int j) {
    return d.origin + d.edge_u * (float(i) / float(d.nu - 1)) + d.edge_v * (float(j) / float(d.nv - 1));
  };
  for (int j = 0; j < d.nv; ++j)
    for (int i = 0; i < d.nu; ++i) {
      const Vec3 q = at(i, j);
      const bool pin = pinned[std::size_t(i + d.nu * j)] != 0;
      hp.push(q, pin ? Vec3{0, 0, 0} : d.velocity, q, pin ? 0.0f : w, ph, mat);
    }
  const int base = s.n;
  auto id = [&](int i, int j) { return base + i + d.nu * j; };
  auto edge = [&](int a, int b) {
    s.stretch_host.push_back(DistanceConstraint{a, b, norm(hp.x[std::size_t(a - base)] - hp.x[std::size_t(b - base)]),
                                                d.stretch_stiffness});
  };
  for (int j = 0; j < d.nv; ++j)
    for (int i = 0; i < d.nu; ++i) {
      if (i + 1 < d.nu) edge(id(i, j), id(i + 1, j));
      if (j + 1 < d.nv) edge(id(i, j), id(i, j + 1));
      // Shear: both diagonals of each quad.
      if (i + 1 < d.nu && j + 1 < d.nv) {
        edge(id(i, j), id(i + 1, j + 1));
        edge(id(i + 1, j), id(i, j + 1));
      }
    }
  // Triangles (two per quad) for aerodynamics; bending across every interior
  // edge shared by two triangles of the regular triangulation.
  for (int j = 0; j + 1 < d.nv; ++j)
    for (int i = 0; i + 1 < d.nu; ++i) {
      s.aero_host.push_back(AeroTriangle{{id(i, j), id(i + 1, j), id(i + 1, j + 1)}, d.drag, d.lift});
      s.aero_host.push_back(AeroTriangle{{id(i, j), id(i + 1, j + 1), id(i, j + 1)}, d.drag, d.lift});
    }
  if (d.bend_stiffness > 0.0f) {
    auto bend = [&](int o1, int o2, int e1, int e2) {
      s.bend_host.push_back(BendConstraint{{o1, o2, e1, e2}, 0.0f, d.bend_stiffness});
    };
    for (int j = 0; j + 1 < d.nv; ++j)
      for (int i = 0; i + 1 < d.nu; ++i) {
        // The quad's diagonal (i,j)-(i+1,j+1) between its two triangles.
        bend(id(i + 1, j), id(i, j + 1), id(i, j), id(i + 1, j + 1));
        // The quad's right edge, shared with the next quad's left triangle.
        if (i + 2 < d.nu) bend(id(i, j), id(i + 2, j + 1), id(i + 1, j), id(i + 1, j + 1));
        // The quad's top edge, shared with the quad above.
        if (j + 2 < d.nv) bend(id(i + 1, j), id(i, j + 2), id(i + 1, j + 1), id(i, j + 1));
      }
    // Rest angles from the initial (flat or not) sheet.
    for (auto& b : s.bend_host) {
      if (b.i[0] < base) continue;
      float theta;
      Vec3 u[4];
      if (dihedral_angle(hp.x[std::size_t(b.i[0] - base)], hp.x[std::size_t(b.i[1] - base)],
                         hp.x[std::size_t(b.i[2] - base)], hp.x[std::size_t(b.i[3] - base)], theta, u))
        b.rest = theta;
    }
  }
  s.append(hp);
  // Tethers from every free particle to each pin.
  for (int pin : d.pinned)
    for (int q = 0; q < count; ++q)
      if (!pinned[std::size_t(q)])
        s.tether_host.push_back(Tether{base + q, base + pin, norm(hp.x[std::size_t(q)] - hp.x[std::size_t(pin)])});
  s.object_self_collide[std::size_t(obj)] = d.self_collision ? 1 : 0;
  s.upload_cloth_constraints();
  return obj;
}

int ParticleSolver::add_fluid(const FluidDesc& d) {
  Impl& s = *impl_;
  s.settle();
  s.changed();
  const std::string what = "fluid '" + d.name + "'";
  validate(d.material, what + ".material");
  require(finite3(d.velocity), what + ".velocity: must be finite");
  for (const Vec3& q : d.positions) require(finite3(q), what + ".positions: must be finite (NaN found)");
  s.require_room(int(d.positions.size()), what);
  const int mat = s.add_material(d.material);
  const int obj = s.new_object(d.name, ObjectKind::Fluid, int(d.positions.size()));
  const float w = 1.0f / s.fluid_mass();
  HostParticles hp;
  for (const Vec3& q : d.positions) hp.push(q, d.velocity, q, w, uint32_t(obj) | kPhaseFluid, mat);
  s.append(hp);
  return obj;
}

int ParticleSolver::add_emitter(const EmitterDesc& d) {
  Impl& s = *impl_;
  s.settle();
  s.changed();
  const std::string what = "emitter '" + d.name + "'";
  validate(d.material, what + ".material");
  require(finite3(d.position), what + ".position: must be finite");
  require(finite3(d.direction) && norm(d.direction) > 0.0f, what + ".direction: must be a non-zero vector");
  require(std::isfinite(d.speed) && d.speed > 0.0f, what + ".speed: must be > 0");
  require(std::isfinite(d.nozzle_radius_m) && d.nozzle_radius_m >= 0.0f, what + ".nozzle_radius_m: must be >= 0");
  require(d.max_particles > 0, what + ".max_particles: must be > 0");
  require(d.max_particles <= s.capacity, what + ".max_particles: " + std::to_string(d.max_particles) +
                                             " exceeds the solver's capacity " + std::to_string(s.capacity));
  require(std::isfinite(d.start_s) && d.start_s >= 0.0f && d.stop_s >= d.start_s,
          what + ".start_s/stop_s: 0 <= start <= stop");
  EmitterState e;
  e.desc = d;
  e.material = s.add_material(d.material);
  e.object = s.new_object(d.name, ObjectKind::Fluid, 0);
  s.emitters.push_back(e);
  return e.object;
}

void ParticleSolver::Impl::compact(const std::vector<char>& drop) {
  changed();
  std::vector<int> new_index(std::size_t(n), -1), old_of;
  old_of.reserve(std::size_t(n));
  for (int i = 0; i < n; ++i)
    if (!drop[std::size_t(i)]) new_index[std::size_t(i)] = int(old_of.size()), old_of.push_back(i);
  const int kept = int(old_of.size());
  if (kept == n) return;
  auto moved = [&](int i) { return new_index[std::size_t(i)]; };

  // The particle state, gathered into the grid-order working arrays (rebuilt
  // every substep, so free between steps) and swapped in.
  if (kept > 0) {
    compact_map.upload(old_of);
    const ParticleState from{x.data(), v.data(), rest.data(), surface_normal.data(), w.data(), surface_depth.data(),
                             phase.data(), surface_open.data(), material.data()};
    const ParticleState to{sx.data(), sv_next.data(), srest.data(), sp_next.data(), sw.data(), lambda.data(),
                           sphase.data(), ssurface_open.data(), smat.data()};
    const int* source = compact_map.data();
    kernel("compact", kept, [=] ARSIM_DEVICE_LAMBDA(int k) { to.copy_from(from, k, source[k]); });
    std::swap(x, sx), std::swap(v, sv_next), std::swap(rest, srest), std::swap(surface_normal, sp_next);
    std::swap(w, sw), std::swap(surface_depth, lambda), std::swap(phase, sphase);
    std::swap(surface_open, ssurface_open), std::swap(material, smat);
  }

  // Everything that names a particle by its index.
  for (ObjectInfo& o : objects) {
    std::vector<std::pair<int, int>> runs;
    for (const auto& [first, count] : o.ranges)
      for (int i = first; i < first + count; ++i) {
        const int k = moved(i);
        if (k < 0) continue;
        if (!runs.empty() && runs.back().first + runs.back().second == k) ++runs.back().second;
        else runs.push_back({k, 1});
      }
    o.ranges = std::move(runs);
    o.count = 0;
    for (const auto& r : o.ranges) o.count += r.second;
    o.first = o.ranges.empty() ? 0 : o.ranges.front().first;
  }
  if (!bodies.empty()) d_bodies.download(bodies.data());
  std::vector<RigidBody> kept_bodies;
  std::vector<Vec3> kept_com;
  std::vector<int> body_index(bodies.size(), -1);
  for (std::size_t b = 0; b < bodies.size(); ++b) {
    RigidBody body = bodies[b];
    if (moved(body.first) < 0) {  // a body leaves whole
      object_body[std::size_t(body.object)] = -1;
      continue;
    }
    body.first = moved(body.first);
    body_index[b] = int(kept_bodies.size());
    object_body[std::size_t(body.object)] = body_index[b];
    kept_bodies.push_back(body);
    kept_com.push_back(body_com_local[b]);
  }
  bodies = std::move(kept_bodies);
  body_com_local = std::move(kept_com);
  d_bodies.upload(bodies);
  std::fill(rigid_particle_body_host.begin(), rigid_particle_body_host.end(), -1);
  for (std::size_t b = 0; b < bodies.size(); ++b)
    for (int i = bodies[b].first; i < bodies[b].first + bodies[b].count; ++i) rigid_particle_body_host[std::size_t(i)] = int(b);
  rigid_particle_body.upload(rigid_particle_body_host);
  std::vector<int> balls;
  for (int b : ball_list_host)
    if (body_index[std::size_t(b)] >= 0) balls.push_back(body_index[std::size_t(b)]);
  ball_list_host = std::move(balls);
  ball_list.upload(ball_list_host);
  ball_reaction.resize(ball_list_host.size());
  // Every ball forgets its last contact normal; the next substep finds it again.
  ball_contact_normal.resize(bodies.size());
  ball_contact_normal.fill_zero();
  ball_touched.resize(bodies.size());
  ball_touched.fill_zero();

  // A constraint or triangle stays if all its particles do.
  auto keep_whole = [&](auto& list, auto for_each_id) {
    std::size_t out = 0;
    for (auto& c : list) {
      bool whole = true;
      for_each_id(c, [&](int& id) { whole = whole && moved(id) >= 0; });
      if (!whole) continue;
      for_each_id(c, [&](int& id) { id = moved(id); });
      list[out++] = c;
    }
    list.resize(out);
  };
  keep_whole(stretch_host, [](DistanceConstraint& c, auto&& f) { f(c.i), f(c.j); });
  keep_whole(bend_host, [](BendConstraint& c, auto&& f) { f(c.i[0]), f(c.i[1]), f(c.i[2]), f(c.i[3]); });
  keep_whole(tether_host, [](Tether& c, auto&& f) { f(c.i), f(c.pin); });
  keep_whole(aero_host, [](AeroTriangle& c, auto&& f) { f(c.i[0]), f(c.i[1]), f(c.i[2]); });
  upload_cloth_constraints();

  n = kept;
  sorted_valid = false;
  retired = 0;
  if (n > 0) {
    count_retired();
    retired_count.download(&retired);
  }
}

void ParticleSolver::Impl::reclaim_retired_fluid() {
  if (retired == 0) return;
  std::vector<uint32_t> phases(static_cast<std::size_t>(n));
  if (n > 0) backend::copy_to_host(phases.data(), phase.data(), sizeof(uint32_t) * phases.size());
  std::vector<char> drop(std::size_t(n), 0);
  for (int i = 0; i < n; ++i) {
    const uint32_t ph = phases[std::size_t(i)];
    drop[std::size_t(i)] = (ph & kPhaseFluid) && (ph & kPhaseRetired);
  }
  compact(drop);
}

void ParticleSolver::remove(int object) {
  Impl& s = *impl_;
  s.settle();
  s.changed();
  require(object >= 0 && object < int(s.objects.size()), "remove: no object " + std::to_string(object));
  ObjectInfo& o = s.objects[object];
  require(!o.removed, "remove: object " + std::to_string(object) + " ('" + o.name + "') is removed already");
  std::vector<char> drop(std::size_t(s.n), 0);
  for (const auto& [first, count] : o.ranges) std::fill(drop.begin() + first, drop.begin() + first + count, 1);
  s.emitters.erase(std::remove_if(s.emitters.begin(), s.emitters.end(),
                                  [&](const EmitterState& e) { return e.object == object; }),
                   s.emitters.end());
  o.removed = true;
  o.asleep = false;
  s.compact(drop);
}

}  // namespace arsim::solver
