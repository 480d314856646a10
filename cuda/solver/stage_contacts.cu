// Contacts: particles against the scene, against each other, and balls
// (bodies with a collision radius) against the scene and against fluid and cloth.
#include "solver/solver_impl.h"

namespace arsim::solver {

// Balls against the scene (RigidDesc::collision_radius). The fused field is
// known only within its truncation band of a surface, so a ball larger than
// that cannot ask for the distance at its centre: it asks at the points of its
// surface along the last contact's normal and the six axes (each query finds
// a surface within one radius of the point, and its normal), takes the
// nearest, and measures again from the centre along that surface's normal,
// twice: for a plane, the point of the ball along the normal is the nearest
// one. The whole body moves out along the normal. At the start of a substep
// (on_start) it moves the starts and the predictions together, as the
// particles' stabilisation does: penetration present before the step adds no
// velocity. The contact's normal and whether it touched go to the friction
// after the substep (rigid_scene_sliding_friction).
void ParticleSolver::Impl::rigid_ball_scene(bool on_start) {
  const SortedParticles sorted = sorted_view();
  const ParticlesView particles = particles_view();
  const ObjectFlags object = object_flags();
  const BodiesView rigid = bodies_view();
  const scene::SceneSdf sdf = scene;
  const float margin = params.collision_margin, tolerance = 0.1f * params.radius;
  const float gl = norm(params.gravity);
  const Vec3 up = gl > 0.0f ? params.gravity * (-1.0f / gl) : Vec3{0, 1, 0};
  kernel(on_start ? "ball_scene_stabilise" : "ball_scene_contacts", int(bodies.size()), [=] ARSIM_DEVICE_LAMBDA(int b) {
    const RigidBody body = rigid.now[b];
    const float radius = body.collision_radius;
    if (!(radius > 0.0f) || object.asleep[body.object] || (sorted.phase[sorted.rank[body.first]] & kPhaseRetired)) return;
    if (on_start) rigid.ball_touched[b] = 0;
    Vec3* positions = on_start ? sorted.start : sorted.predicted;
    Vec3 c, unused;
    body_centre(body, positions, nullptr, particles.inverse_mass, [=](int i) { return sorted.rank[i]; }, c, unused);
    const Vec3 last = rigid.ball_normal[b];
    const Vec3 guesses[7] = {dot(last, last) > 0.25f ? last : up, {1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0},
                             {0, 0, 1}, {0, 0, -1}};
    float distance = 1e30f;
    Vec3 normal{0, 0, 0};
    for (int g = 0; g < 7; ++g) {
      float d;
      Vec3 nrm;
      if (sdf.query_within(c - guesses[g] * radius, radius, d, nrm) && d < distance) distance = d, normal = nrm;
    }
    if (!(distance < radius)) return;
    for (int pass = 0; pass < 2; ++pass) {
      float d;
      Vec3 nrm;
      if (!sdf.query_within(c - normal * radius, radius, d, nrm)) break;
      distance = d, normal = nrm;
    }
    const float depth = margin - distance;
    if (depth > -tolerance) rigid.ball_touched[b] = 1, rigid.ball_normal[b] = normal;
    if (depth <= 0.0f) return;
    const Vec3 push = normal * depth;
    for (int i = body.first; i < body.first + body.count; ++i) {
      const int k = sorted.rank[i];
      positions[k] = positions[k] + push;
      if (on_start) sorted.predicted[k] = sorted.predicted[k] + push;
    }
  });
}

// Fluid and cloth against balls: each particle tests every ball (a scene has
// few; the list is kept on the host), since a ball's lattice lies up to a
// particle spacing inside its surface, beyond the neighbour grid's reach of
// the particles that touch the surface. The particle takes its share of the
// push by the pair's inverse masses (the ball's whole mass), with friction on
// its motion relative to the ball's centre; the ball's share is summed per
// ball and moves it as a whole (the normal passes through its centre, so the
// push does not turn it).
void ParticleSolver::Impl::ball_particle_contacts(bool cloth_only) {
  const SortedParticles sorted = sorted_view();
  const ParticlesView particles = particles_view();
  const ObjectFlags object = object_flags();
  const BodiesView rigid = bodies_view();
  const int balls = int(ball_list_host.size());
  zero(ball_reaction);
  const float cloth_margin = params.radius, fluid_margin = kFluidRigidMargin * fluid_spacing();
  kernel("ball_particle_contacts", n, [=] ARSIM_DEVICE_LAMBDA(int k) {
    const uint32_t phk = sorted.phase[k];
    const float wk = sorted.inverse_mass[k];
    if (!(phk & (cloth_only ? kPhaseCloth : kPhaseFluid | kPhaseCloth)) || (phk & kPhaseRetired) || wk <= 0.0f) return;
    Vec3 pk = sorted.predicted[k];
    const Vec3 xk = sorted.start[k];
    const float margin = (phk & kPhaseFluid) ? fluid_margin : cloth_margin;
    for (int l = 0; l < balls; ++l) {
      const RigidBody ball = rigid.now[rigid.balls[l]];
      if (sorted.phase[sorted.rank[ball.first]] & kPhaseRetired) continue;  // removed
      Vec3 nrm;
      float depth;
      if (!ball_contact(pk, ball.center, ball.collision_radius, margin, nrm, depth)) continue;
      // A sleeping ball holds still, and wakes when pressed.
      const bool asleep = object.asleep[ball.object] != 0;
      if (asleep && depth > 0.05f * margin) object.wake[ball.object] = 1;
      const float wb = asleep ? 0.0f : ball.inverse_mass;
      const ContactFriction mu = contact_friction(sorted.material_of(k), phk, sorted.material_of(sorted.rank[ball.first]), kPhaseRigid);
      const Vec3 ball_step = asleep ? Vec3{0, 0, 0} : ball.center - rigid.start[rigid.balls[l]].center;
      pk = pk + contact_response(nrm, depth, (pk - xk) - ball_step, wk / (wk + wb), mu.mu_s, mu.mu_k);
      if (wb > 0.0f) atomic_add(&rigid.ball_reaction[l], nrm * (-depth * wb / (wk + wb)));
    }
    sorted.predicted[k] = pk;
  });
  if (cloth_only) return;  // the last pass of a sheet's contacts moves the sheet only
  kernel("ball_reaction", balls, [=] ARSIM_DEVICE_LAMBDA(int l) {
    const RigidBody ball = rigid.now[rigid.balls[l]];
    if (is_zero(rigid.ball_reaction[l]) || object.asleep[ball.object]) return;
    const Vec3 push = to_vec3(rigid.ball_reaction[l]);
    for (int i = ball.first; i < ball.first + ball.count; ++i)
      if (particles.inverse_mass[i] > 0.0f) sorted.predicted[sorted.rank[i]] = sorted.predicted[sorted.rank[i]] + push;
  });
}

void ParticleSolver::Impl::scene_contacts(bool stabilise, int iteration, bool fluid_only) {
  const SortedParticles sorted = sorted_view();
  const SceneContacts contact = scene_contacts_view();
  const ScenePlanes planes = scene_planes_view();
  const scene::SceneSdf sdf = scene;
  const float r = params.radius + params.collision_margin;
  const Material scene_material = scene_surface();
  if (stabilise) {
    const float plane_reach = scene_plane_reach();
    kernel("scene_stabilise", n, [=] ARSIM_DEVICE_LAMBDA(int k) {
      planes.normal[k] = Vec3{0, 0, 0};
      if (sorted.phase[k] & kPhaseSceneAsBody) return;
      // The substep's plane of the scene is found where the particle starts,
      // which is known to be in front of the surface it meets: a prediction
      // may already lie behind a thin wall, whose far side would then push
      // it through. Its reach takes in the way to the prediction. Particles
      // that do not move (asleep, pinned) get theirs too: the density of
      // sleeping water beside awake water takes in the scene's share.
      const Vec3 xk = sorted.start[k];
      float d;
      Vec3 nrm;
      if (!sdf.query_within(xk, plane_reach + norm(sorted.predicted[k] - xk), d, nrm)) return;
      planes.normal[k] = nrm;
      planes.offset[k] = d - dot(nrm, xk);
      // Pre-stabilisation (Macklin 2014, 4.4): penetration already present
      // at the start of the step (a spawn into the scene, the scene moving)
      // is resolved by moving both the start and the predicted position, so
      // the push-out adds no velocity.
      if (sorted.inverse_mass[k] <= 0.0f || !(d < r)) return;
      const Vec3 push = nrm * (r - d);
      sorted.start[k] = xk + push;
      sorted.predicted[k] = sorted.predicted[k] + push;
      // Only a real push makes the particle lead its body's match: one that
      // merely rests on the surface (quantisation puts it a hair inside)
      // would otherwise pull the body back down as hard as the sunk ones
      // push it up.
      if (r - d > 0.01f * r) contact.stabilised[k] = 1.0f;
    });
    return;
  }
  const bool rigid_friction = !bodies.empty();
  const bool first_iteration = iteration == 0;
  kernel("scene_contacts", n, [=] ARSIM_DEVICE_LAMBDA(int k) {
    if (sorted.inverse_mass[k] <= 0.0f || (fluid_only && !(sorted.phase[k] & kPhaseFluid)) || (sorted.phase[k] & kPhaseSceneAsBody)) return;
    Vec3 pk = sorted.predicted[k];
    const Vec3 xk = sorted.start[k];
    float d;
    Vec3 nrm;
    // A step longer than the radius could pass a thin wall between two
    // samples: sweep it and stop where the particle first touches. Only an
    // approach counts: a particle sliding along a surface it rests on keeps
    // its motion.
    const Vec3 travel = pk - xk;
    const float len = norm(travel);
    bool swept = false;
    if (len > r) {
      float d_start = 1e30f;
      // Beyond 1.1 r, d_start - 0.1 r exceeds any d < r that the test below sees.
      if (!sdf.query_within(xk, 1.1f * r, d_start, nrm)) d_start = 1e30f;
      const int samples = int(ceilf(len / (0.5f * r)));
      for (int s = 1; s <= samples; ++s) {
        const Vec3 q = xk + travel * (float(s) / float(samples));
        if (sdf.query_within(q, r, d, nrm) && d < d_start - 0.1f * r) {
          pk = q;
          swept = true;
          break;
        }
      }
    }
    // Beyond 1.1 r neither a new contact nor a kept one (below) acts.
    if (!swept && !planes.distance(k, pk, 1.1f * r, d, nrm)) {
      sorted.predicted[k] = pk;
      return;
    }
    const ContactFriction mu = contact_friction(sorted.material_of(k), sorted.phase[k], scene_material, 0u);
    const float mu_s = mu.mu_s, mu_k = mu.mu_k;
    // Friction is decided once per substep, by the first iteration that
    // touches: stick (below mu_s times the push) or slide (reduced by mu_k
    // times the push), as in Macklin 2014 6.1. Later iterations see the
    // contact already resolved; a sticking contact then re-cancels the
    // tangential motion that other constraints (a rigid body's shape
    // matching) put back, and a sliding one is left alone: applying mu_k in
    // every iteration would multiply the friction. contact.push holds the decision:
    // 0 untouched, > 0 sticking, < 0 sliding.
    const float state = contact.push[k];
    const float depth = r - d;
    const Vec3 rel = pk - xk;
    const Vec3 t = rel - nrm * dot(rel, nrm);
    if (state == 0.0f) {
      if (depth > 0.0f && rigid_friction && (sorted.phase[k] & kPhaseRigid)) {
        // A rigid body sticks or slides as a whole: rigid_scene_stick()
        // decides from all the contacts of the first iteration together; a
        // contact that only appears later gets its push, and friction only
        // if the body slides (rigid_scene_sliding_friction, after the step).
        pk = pk + nrm * depth;
        contact.push[k] = first_iteration ? kUndecided : -1.0f;
        contact.depth[k] = depth;
        contact.normal[k] = nrm;
      } else if (depth > 0.0f) {
        const bool sticks = norm(t) < mu_s * depth;
        pk = pk + nrm * depth - friction_correction(rel, nrm, depth, mu_s, mu_k);
        contact.push[k] = sticks ? 1.0f : -1.0f;
        // A particle that starts the substep where the camera never looked
        // (a hole in the fused floor: the shadow of a desk leg) can come out
        // of it behind a surface, deeper than any step could have taken it
        // across that surface; pushed out as a velocity, that depth over one
        // substep shot water up at 4-9 m/s. It is resolved as penetration
        // present at the start is: the start moves too.
        float start_tsdf;
        if (!sdf.grid.trilinear(xk, start_tsdf)) sorted.start[k] = xk + nrm * depth;
      }
    } else if (depth > -0.1f * r) {
      pk = pk + nrm * fmaxf(depth, 0.0f);
      if (state > 0.0f) pk = pk - t;
    }
    sorted.predicted[k] = pk;
  });
}

// Which neighbour pairs touch and how, shared by the two contact kernels.
struct ContactFilter {
  const Vec3* rest;  // grid order
  const uint32_t* phase;
  SortedSurface surface;  // rigid particles' world surface normals, depths, open faces and bodies
  const RigidBody* bodies;
  float radius, solid_d, fluid_solid_d;
  float fluid_rigid_margin;  // how far beyond a body's faces contacts keep fluid

  // The contact distance of the pair (k, j), or 0 if they do not interact.
  ARSIM_HD float distance(int k, int j, uint32_t phk) const {
    if (j == k) return 0.0f;
    const uint32_t phj = phase[j];
    if (phj & kPhaseRetired) return 0.0f;
    const bool fluid_k = (phk & kPhaseFluid) != 0, fluid_j = (phj & kPhaseFluid) != 0;
    if (fluid_k && fluid_j) return 0.0f;  // fluid against fluid is the density constraint's job
    const float dist = (fluid_k || fluid_j) ? fluid_solid_d : solid_d;
    if (phase_object(phj) == phase_object(phk)) {
      if ((phk & (kPhaseRigid | kPhaseFluid)) || !(phk & kPhaseSelfCollide)) return 0.0f;
      // Cloth neighbours closer than the contact distance at rest are held by
      // the cloth's own constraints, not by contacts.
      const Vec3 dr = rest[k] - rest[j];
      if (dot(dr, dr) < dist * dist * 1.2f) return 0.0f;
    }
    return dist;
  }

  // Whether k at pk touches j at pj (contact distance dist), and if so the
  // way k moves (n) and the penetration: two bodies and fluid against a
  // body through the bodies' surface fields, everything else as spheres.
  ARSIM_HD bool touch(int k, int j, uint32_t phk, Vec3 pk, Vec3 pj, float dist, Vec3& n, float& depth) const {
    const uint32_t phj = phase[j];
    const uint32_t both = phk & phj;
    if (both & kPhaseRigid) {
      const bool k_ref = rigid_contact_reference(surface.depth[k], surface.depth[j], phase_object(phk), phase_object(phj));
      const int ref = k_ref ? k : j, other = k_ref ? j : k;
      const RigidBody& ref_body = bodies[surface.body[ref]];
      // Surfaces that face each other meet at their faces (rigid_face_contact);
      // balls keep their spheres.
      if (!(surface.depth[ref] > 0.0f) && ref_body.collision_radius <= 0.0f && bodies[surface.body[other]].collision_radius <= 0.0f) {
        const Vec3 d = k_ref ? pj - pk : pk - pj;
        const FaceContact face =
            rigid_face_contact(d, quat_to_mat(ref_body.rotation), surface.open[ref], surface.normal[ref], surface.normal[other], radius, n, depth);
        if (face == FaceContact::Apart) return false;
        if (face == FaceContact::Touch) {
          if (k_ref) n = n * -1.0f;
          return true;
        }
      }
      return rigid_contact_frame(pk, pj, surface.normal[k], surface.depth[k], surface.normal[j], surface.depth[j], k_ref, dist, n, depth);
    }
    // Fluid and cloth meet a body's faces (its particles' cells), not the
    // dimples between its particles, where a sheet sank through a box's
    // lattice. Fluid keeps its margin beyond the faces, cloth its radius
    // (its half thickness).
    if ((phk & (kPhaseFluid | kPhaseCloth)) && (phj & kPhaseRigid)) return against_body(phk, pk, j, pj, n, depth);
    if ((phk & kPhaseRigid) && (phj & (kPhaseFluid | kPhaseCloth))) {
      if (!against_body(phj, pj, k, pk, n, depth)) return false;
      n = n * -1.0f;
      return true;
    }
    return sphere_contact_frame(pk, pj, dist, n, depth);
  }

  // A fluid or cloth particle (phase ph, at p) against the rigid particle j:
  // the way p moves and the penetration.
  ARSIM_HD bool against_body(uint32_t ph, Vec3 p, int j, Vec3 pj, Vec3& n, float& depth) const {
    const RigidBody& body = bodies[surface.body[j]];
    if (body.collision_radius > 0.0f) return false;  // a ball meets them as a ball (ball_particle_contacts)
    const float margin = (ph & kPhaseFluid) ? fluid_rigid_margin : radius;
    return body_cell_contact(p - pj, quat_to_mat(body.rotation), surface.open[j], surface.normal[j], surface.depth[j], radius, margin, n, depth);
  }
};

// What a particle's contacts add up to: its push (each pair's correction
// over the pair's contact count), and, against other bodies, the slip and
// friction caps its body takes (rigid_pair_friction).
struct PairContactSums {
  Vec3 push{0, 0, 0}, slip{0, 0, 0};
  float static_cap = 0.0f, kinetic_cap = 0.0f;
  int pairs = 0, woken = 0;
};
ARSIM_HD inline PairContactSums operator+(const PairContactSums& a, const PairContactSums& b) {
  return PairContactSums{a.push + b.push, a.slip + b.slip, a.static_cap + b.static_cap, a.kinetic_cap + b.kinetic_cap,
                         a.pairs + b.pairs, a.woken | b.woken};
}

// stabilise: Macklin 2014 4.4 for contacts between particles: overlap present
// at the start of the step (objects spawned into each other) is resolved by
// moving the start and the predicted positions together, so it adds no
// velocity; without it a half-overlapping spawn leaves at the clamp speed.
void ParticleSolver::Impl::particle_contacts(bool stabilise, bool cloth_only) {
  const SortedParticles sorted = sorted_view();
  const SceneContacts contact = scene_contacts_view();
  const SortedSurface surface = sorted_surface();
  const PairFriction pair = pair_friction_view();
  const ObjectFlags object = object_flags();
  const BodiesView rigid = bodies_view();
  // Where the pass reads the particles: their starts when stabilising (it
  // moves the starts and the predictions together), else their predictions.
  const Vec3* from = stabilise ? sorted.start : sorted.predicted;
  Vec3* out = sp_next.data();
  int* contact_counts = contact_count.data();
  int* moved_counter = moved_count.data();  // the particles a stabilisation pass moved
  const bool body_friction = !stabilise && !cloth_only;
  if (stabilise) zero(moved_count);
  const float r_particle = params.radius;
  const GridView gv = grid_view();
  const ContactFilter filter{sorted.rest,
                             sorted.phase,
                             surface,
                             rigid.now,
                             params.radius,
                             2.0f * params.radius,
                             params.radius + 0.5f * fluid_spacing(),
                             kFluidRigidMargin * fluid_spacing()};
  const float omega = params.sor;
  const bool scaling = params.mass_scaling;
  const float gl = norm(params.gravity);
  const Vec3 up = gl > 0.0f ? params.gravity * (-1.0f / gl) : Vec3{0, 0, 0};
  const float ks = params.mass_scaling_k;
  // Jacobi averaging divides a particle's corrections by its number of
  // contacts. Scaling each pair by the larger of its two counts instead keeps
  // the pair's two corrections equal and opposite in momentum (the plain
  // per-particle average does not), and still never overshoots.
  lanes_kernel(stabilise ? "stabilise_counts" : "contact_counts", n, [=] ARSIM_DEVICE_LAMBDA(int k, const ItemLanes& lanes) {
    const uint32_t phk = sorted.phase[k];
    int count = 0;
    if (!(phk & kPhaseRetired)) {
      const Vec3 pk = from[k];
      gv.for_each_candidate(lanes, pk, [&](int j) {
        const float dist = filter.distance(k, j, phk);
        Vec3 nrm;
        float depth;
        if (dist > 0.0f && filter.touch(k, j, phk, pk, from[j], dist, nrm, depth)) ++count;
      });
    }
    count = lanes.combine(count, SumOp{});
    if (lanes.leader()) contact_counts[k] = count;
  });
  lanes_kernel(stabilise ? "particle_stabilise" : "particle_contacts", n, [=] ARSIM_DEVICE_LAMBDA(int k, const ItemLanes& lanes) {
    const Vec3 pk = from[k];
    const uint32_t phk = sorted.phase[k];
    if (lanes.leader()) {
      out[k] = pk;
      if (body_friction) pair.contacts[k] = 0;
    }
    if ((phk & kPhaseRetired) || contact_counts[k] == 0 || (cloth_only && !(phk & kPhaseCloth))) return;
    const float wk = sorted.inverse_mass[k];
    const bool asleep = (phk & kPhaseAsleep) != 0;
    if (wk <= 0.0f && !asleep) return;
    const Material mk = sorted.material_of(k);
    const Vec3 xk = stabilise ? pk : sorted.start[k];
    const float hk = dot(pk, up);
    const int ck = contact_counts[k];
    // A body's particle (not a ball's) takes its friction against other
    // bodies through its body (rigid_pair_friction).
    const bool body_k = body_friction && (phk & kPhaseRigid) && rigid.now[surface.body[k]].collision_radius <= 0.0f;
    const float inv_k = body_k ? rigid.now[surface.body[k]].inverse_mass : 0.0f;
    PairContactSums share;
    gv.for_each_candidate(lanes, pk, [&](int j) {
      const float dist = filter.distance(k, j, phk);
      if (dist <= 0.0f) return;
      const Vec3 pj = from[j];
      float wj = sorted.inverse_mass[j];
      if (asleep) {
        // A sleeping particle does not move; it wakes when something awake
        // presses into it.
        if (wj > 0.0f) {
          const Vec3 d = pk - pj;
          if (dot(d, d) < 0.95f * 0.95f * dist * dist) share.woken = 1;
        }
        return;
      }
      const uint32_t phj = sorted.phase[j];
      // Not between fluid and solids: it makes the water under a body count
      // heavier, and a box denser than water then floats on it.
      if (scaling && !((phk | phj) & kPhaseFluid) && wj > 0.0f) wj *= expf(ks * (dot(pj, up) - hk));
      // A cloth particle meeting fluid counts at least as heavy as the fluid
      // particle. The sheet is held by constraints the contact does not see
      // (stretch, tethers, pins): a particle 70 times lighter took 99% of
      // each correction, its constraints gave it back, and the fluid fell
      // through (all 605 particles of cloth_catches_fluid). Like Macklin's
      // mass scaling it gives up momentum per pair; the difference is what
      // the sheet's constraints carry to its pins.
      float wk_pair = wk;
      if ((phk & kPhaseFluid) && (phj & kPhaseCloth)) wj = fminf(wj, wk);
      if ((phk & kPhaseCloth) && (phj & kPhaseFluid)) wk_pair = fminf(wk, wj);
      const ContactFriction mu = contact_friction(mk, phk, sorted.material_of(j), phj);
      const float mu_s = mu.mu_s, mu_k = mu.mu_k;
      const Vec3 xj = stabilise ? pj : sorted.start[j];
      Vec3 nrm;
      float depth;
      if (wk > 0.0f && filter.touch(k, j, phk, pk, pj, dist, nrm, depth)) {
        const Vec3 relative = (pk - xk) - (pj - xj);
        // Two bodies (neither a ball): the push here, the friction by the
        // body as a whole (rigid_pair_friction), each body taking its share
        // of the pair's slip by the bodies' masses, so the pair keeps its
        // momentum.
        const bool pair_of_bodies = body_k && (phj & kPhaseRigid) && rigid.now[surface.body[j]].collision_radius <= 0.0f;
        if (pair_of_bodies) {
          const float inv_j = wj > 0.0f ? rigid.now[surface.body[j]].inverse_mass : 0.0f;
          if (inv_k + inv_j > 0.0f) {
            const float body_share = inv_k / (inv_k + inv_j);
            share.slip += (relative - nrm * dot(relative, nrm)) * body_share;
            share.static_cap += mu_s * depth * body_share;
            share.kinetic_cap += mu_k * depth * body_share;
            ++share.pairs;
          }
        }
        const Vec3 c = contact_response(nrm, depth, relative, wk_pair / (wk_pair + wj), pair_of_bodies ? 0.0f : mu_s,
                                        pair_of_bodies ? 0.0f : mu_k);
        // The last pass of a sheet's contacts moves the sheet alone: each of
        // its particles averages over its own contacts only.
        const int pair_count = cloth_only ? ck : (ck > contact_counts[j] ? ck : contact_counts[j]);
        share.push += c * (1.0f / float(pair_count));
      }
    });
    const PairContactSums sums = lanes.combine(share, SumOp{});
    if (!lanes.leader()) return;
    if (sums.woken) object.wake[phase_object(phk)] = 1;
    out[k] = pk + sums.push * omega;
    if (body_friction) {
      pair.slip[k] = sums.slip, pair.static_cap[k] = sums.static_cap, pair.kinetic_cap[k] = sums.kinetic_cap;
      pair.contacts[k] = sums.pairs;
    }
    if (stabilise) {
      sorted.predicted[k] = sorted.predicted[k] + sums.push * omega;
      if (norm(sums.push * omega) > 0.01f * r_particle) {
        contact.stabilised[k] = 1.0f;
        atomic_add(moved_counter, 1);
      }
    }
  });
  if (!stabilise) {
    std::swap(sp, sp_next);
    return;
  }
  // The moved starts go back by a copy, not a swap: the passes are a loop
  // the device ends (LaunchGraph::loop), so each pass must find the buffers
  // where the one before left them.
  const Vec3* moved_starts = sp_next.data();
  Vec3* starts = sorted.start;
  kernel("stabilise_starts", n, [=] ARSIM_DEVICE_LAMBDA(int k) { starts[k] = moved_starts[k]; });
}

}  // namespace arsim::solver
