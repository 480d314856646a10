// Rigid body stages: the bodies' motion at the start of a substep, their
// shape matching, their friction against the scene and between bodies, and
// the velocities they leave the substep with.
#include "solver/solver_impl.h"

namespace arsim::solver {

// A rigid body's motion at the start of a substep, from its particles'
// velocities (which rigid_velocity left those of a rigid motion): its centre's
// velocity, and its angular velocity, the angular momentum over the
// particles' inertia. predict() turns the particles with it.
void ParticleSolver::Impl::rigid_motion() {
  body_centroid.resize(bodies.size());
  body_velocity.resize(bodies.size());
  body_spin.resize(bodies.size());
  start_bodies.resize(bodies.size());
  const ParticlesView particles = particles_view();
  const BodiesView rigid = bodies_view();
  kernel("rigid_motion", int(bodies.size()), [=] ARSIM_DEVICE_LAMBDA(int b) {
    const RigidBody body = rigid.now[b];
    // Where the step starts from unless a stabilisation moves the start
    // (rigid_match_start then writes its own).
    rigid.start[b] = body;
    if (particles.phase[body.first] & (kPhaseRetired | kPhaseAsleep)) return;
    Vec3 c, vc;
    body_centre(body, particles.position, particles.velocity, particles.inverse_mass, [](int i) { return i; }, c, vc);
    Vec3 angular{0, 0, 0};
    Mat3 inertia{{0, 0, 0, 0, 0, 0, 0, 0, 0}};
    for (int i = body.first; i < body.first + body.count; ++i) {
      const float m = 1.0f / particles.inverse_mass[i];
      const Vec3 q = particles.position[i] - c;
      angular += cross(q, particles.velocity[i] - vc) * m;
      add_point_inertia(inertia, q, m);
    }
    Mat3 inv;
    // A body of collinear particles has no inertia about its line: it turns
    // about the others only.
    const bool solid = inverse_symmetric(inertia, inv);
    rigid.centroid[b] = c;
    rigid.velocity[b] = vc;
    rigid.spin[b] = solid ? inv * angular : Vec3{0, 0, 0};
  });
}

// The velocities a rigid body's particles leave the substep with: the motion
// that carries the body from where the substep started (start_bodies) to where
// its constraints put it, its centre's displacement over h and its turn's
// rotation vector over h, not each particle's chord, which is short of the arc
// by (w h)^2 / 6 of the turn in every substep. Deformable bodies (stiffness
// under 1) keep their particles' own.
void ParticleSolver::Impl::rigid_velocity(float h) {
  const SortedParticles sorted = sorted_view();
  const ParticlesView particles = particles_view();
  const ObjectFlags object = object_flags();
  const BodiesView rigid = bodies_view();
  const float inv_h = 1.0f / h;
  kernel("rigid_velocity", int(bodies.size()), [=] ARSIM_DEVICE_LAMBDA(int b) {
    const RigidBody body = rigid.now[b];
    if (body.stiffness < 1.0f || object.asleep[body.object] || (sorted.phase[sorted.rank[body.first]] & kPhaseRetired)) return;
    Vec3 c, vc;
    body_centre(body, sorted.predicted, sorted.velocity, particles.inverse_mass, [=](int i) { return sorted.rank[i]; }, c, vc);
    const Vec3 spin = quat_rotation_vector(quat_normalized(body.rotation * quat_conjugate(rigid.start[b].rotation))) * inv_h;
    for (int i = body.first; i < body.first + body.count; ++i) {
      const int k = sorted.rank[i];
      sorted.velocity[k] = vc + cross(spin, sorted.predicted[k] - c);
    }
  });
}

// Static friction of rigid bodies against the scene, per body, at the
// position level (where a velocity-level one would let a box creep down a
// ramp by gravity's displacement every substep): the body sticks if the mean
// tangential motion of its new contacts is below mu_s times their mean push,
// and then its contacts' tangential motion is cancelled. Deciding per
// particle would let the most-pressed corner of a sliding box stick and
// anchor the rest. A body that slides meets its friction at the velocity
// level, after the substep (rigid_scene_sliding_friction).
void ParticleSolver::Impl::rigid_scene_stick() {
  const SortedParticles sorted = sorted_view();
  const SceneContacts contact = scene_contacts_view();
  const ObjectFlags object = object_flags();
  const BodiesView rigid = bodies_view();
  const Material scene_material = scene_surface();
  kernel("rigid_scene_stick", int(bodies.size()), [=] ARSIM_DEVICE_LAMBDA(int b) {
    const RigidBody body = rigid.now[b];
    if (object.asleep[body.object]) return;
    Vec3 t_sum{0, 0, 0};
    float depth_sum = 0.0f;
    int contacts = 0;
    for (int i = body.first; i < body.first + body.count; ++i) {
      const int k = sorted.rank[i];
      if (contact.push[k] != kUndecided) continue;
      const Vec3 rel = sorted.predicted[k] - sorted.start[k], nrm = contact.normal[k];
      t_sum += rel - nrm * dot(rel, nrm);
      depth_sum += contact.depth[k];
      ++contacts;
    }
    if (contacts == 0) return;
    const ContactFriction mu = contact_friction(sorted.material_of(sorted.rank[body.first]), kPhaseRigid, scene_material, 0u);
    const bool sticks = norm(t_sum) < mu.mu_s * depth_sum;
    for (int i = body.first; i < body.first + body.count; ++i) {
      const int k = sorted.rank[i];
      if (contact.push[k] != kUndecided) continue;
      if (sticks) {
        const Vec3 rel = sorted.predicted[k] - sorted.start[k], nrm = contact.normal[k];
        sorted.predicted[k] = sorted.predicted[k] - (rel - nrm * dot(rel, nrm));
      }
      contact.push[k] = sticks ? 1.0f : -1.0f;
    }
  });
}

// Friction between two bodies (neither a ball), per body at the position
// level, as against the scene (rigid_scene_stick): each body takes the mean
// slip of its contacts with other bodies, its share of each pair by the
// bodies' masses; below mu_s times their mean push it cancels all of it
// (the bodies stick), beyond it reduces it by mu_k times the push (they
// slide). Applied to every particle of the body alike: friction on the
// contact particles alone reached the body through their share of its shape
// match (a quarter for a box's face), and on a support tilted by 0.3 degrees
// the upper boxes of a stack slipped a little every substep. A translation
// adds no torque; the pushes of the contacts keep the body upright.
void ParticleSolver::Impl::rigid_pair_friction() {
  const SortedParticles sorted = sorted_view();
  const PairFriction pair = pair_friction_view();
  const ObjectFlags object = object_flags();
  const BodiesView rigid = bodies_view();
  kernel("rigid_pair_friction", int(bodies.size()), [=] ARSIM_DEVICE_LAMBDA(int b) {
    const RigidBody body = rigid.now[b];
    if (object.asleep[body.object]) return;  // a ball's particles hold no pairs (particle_contacts)
    Vec3 slip{0, 0, 0};
    float cap_s = 0.0f, cap_k = 0.0f;
    int pairs = 0;
    for (int i = body.first; i < body.first + body.count; ++i) {
      const int k = sorted.rank[i];
      if (pair.contacts[k] == 0) continue;
      slip += pair.slip[k];
      cap_s += pair.static_cap[k];
      cap_k += pair.kinetic_cap[k];
      pairs += pair.contacts[k];
    }
    if (pairs == 0) return;
    const Vec3 correction = body_friction_translation(slip, cap_s, cap_k, pairs);
    for (int i = body.first; i < body.first + body.count; ++i) sorted.predicted[sorted.rank[i]] = sorted.predicted[sorted.rank[i]] + correction;
  });
}

// Sliding friction of rigid bodies against the scene (pbd.h,
// contact_friction_impulse), once a substep after the velocity update: along
// the mean normal of the body's sliding contacts, from the change of its
// centre's velocity along that normal since the prediction (the contacts'
// normal impulse; a push that only resolved penetration present at the start
// of the substep moved the start as well, and is no impulse).
void ParticleSolver::Impl::rigid_scene_sliding_friction(float h) {
  const SortedParticles sorted = sorted_view();
  const ParticlesView particles = particles_view();
  const SceneContacts contact = scene_contacts_view();
  const ObjectFlags object = object_flags();
  const BodiesView rigid = bodies_view();
  const Material scene_material = scene_surface();
  const float radius = params.radius + params.collision_margin;
  const float particle_radius = params.radius;
  const int* touches = contacts_on ? contact_count.data() : nullptr;  // this substep's contact counts
  const float cell_inertia = (2.0f * params.radius) * (2.0f * params.radius) / 6.0f;  // a lattice cube's own, per mass
  const float inv_h = 1.0f / h;
  kernel("rigid_scene_friction", int(bodies.size()), [=] ARSIM_DEVICE_LAMBDA(int b) {
    const RigidBody body = rigid.now[b];
    if (object.asleep[body.object]) return;
    Vec3 normal_sum{0, 0, 0}, point_sum{0, 0, 0}, momentum{0, 0, 0}, moment{0, 0, 0};
    // A body whose contacts stick was held at the position level
    // (rigid_scene_stick). Pinned by them (contacts_pin_the_body) and touched
    // by nothing else, it is at rest: three points of a rigid body that do
    // not move and are not on one line hold all of it. Something else that
    // touches it (a body spawned into it, one leaning on it, fluid) moves it
    // through contacts of its own, whose motion is real.
    const Vec3 origin = sorted.predicted[sorted.rank[body.first]];
    Vec3 stuck_sum{0, 0, 0}, stuck_normal{0, 0, 0};
    Mat3 stuck_sq{{0, 0, 0, 0, 0, 0, 0, 0, 0}};
    int stuck = 0;
    bool touched = false;
    for (int i = body.first; i < body.first + body.count; ++i) {
      const int k = sorted.rank[i];
      if (touches && touches[k] > 0) touched = true;
      if (!(contact.push[k] > 0.0f)) continue;
      const Vec3 q = sorted.predicted[k] - contact.normal[k] * radius - origin;
      stuck_sum += q;
      stuck_normal += contact.normal[k];
      add_outer_product(stuck_sq, q);
      ++stuck;
    }
    if (stuck > 0) {
      // A ball touches at a point, and rolls (its own contact, rigid_ball_scene).
      if (body.collision_radius <= 0.0f && !touched && norm(stuck_normal) > 0.0f &&
          contacts_pin_the_body(stuck_sum, stuck_sq, stuck, normalized(stuck_normal), 2.0f * particle_radius))
        for (int i = body.first; i < body.first + body.count; ++i) sorted.velocity[sorted.rank[i]] = Vec3{0, 0, 0};
      return;
    }
    float mass = 0.0f;
    int sliding = 0;
    for (int i = body.first; i < body.first + body.count; ++i) {
      const int k = sorted.rank[i];
      const float m = 1.0f / particles.inverse_mass[i];
      mass += m;
      momentum += sorted.velocity[k] * m;
      moment += sorted.predicted[k] * m;
      if (contact.push[k] < 0.0f) {
        normal_sum += contact.normal[k];
        point_sum += sorted.predicted[k] - contact.normal[k] * radius;
        ++sliding;
      }
    }
    const float ball_radius = body.collision_radius;
    const bool ball = ball_radius > 0.0f;
    if (ball ? !rigid.ball_touched[b] : sliding == 0) return;
    const float len = norm(normal_sum);
    if (!ball && !(len > 0.0f)) return;
    const Vec3 n = ball ? rigid.ball_normal[b] : normal_sum / len;
    const Vec3 v = momentum / mass, c = moment / mass;
    const float normal_dv = dot(v - rigid.predicted_step[b] * inv_h, n);
    // Angular momentum about the centre, and the inertia of the particles as
    // points (what the angular velocity carried by their velocities is
    // measured against) and as the body's (each particle a lattice cube of
    // its own inertia besides: what an impulse turns).
    Vec3 angular{0, 0, 0};
    Mat3 points{{0, 0, 0, 0, 0, 0, 0, 0, 0}};
    float cells = 0.0f;
    for (int i = body.first; i < body.first + body.count; ++i) {
      const int k = sorted.rank[i];
      const float m = 1.0f / particles.inverse_mass[i];
      const Vec3 q = sorted.predicted[k] - c;
      angular += cross(q, sorted.velocity[k] - v) * m;
      add_point_inertia(points, q, m);
      cells += m * cell_inertia;
    }
    Mat3 inertia = points;
    inertia.m[0] += cells, inertia.m[4] += cells, inertia.m[8] += cells;
    // A ball turns as the uniform solid ball of its collision radius
    // (2/5 m R^2), which a lattice of particles inside it underestimates
    // (0.28 m R^2 for 1 cm particles in a 5 cm ball): it rolls on at 5/7 of
    // the speed it landed with, not 0.78.
    const float ball_inertia = 0.4f * mass * body.collision_radius * body.collision_radius;
    if (body.collision_radius > 0.0f) inertia = Mat3{{ball_inertia, 0, 0, 0, ball_inertia, 0, 0, 0, ball_inertia}};
    Mat3 inv_inertia, inv_points;
    if (!inverse_symmetric(inertia, inv_inertia)) inv_inertia = Mat3{{0, 0, 0, 0, 0, 0, 0, 0, 0}};
    const Vec3 w_body = inverse_symmetric(points, inv_points) ? inv_points * angular : inv_inertia * angular;
    // The friction acts at the point of the contact plane under the centre:
    // at the contacts' mean point instead, a lopsided set of contacts (the
    // few a noisy floor happens to touch) would spin the body about the
    // normal, and one point has no torsional friction to stop the spin.
    // A ball touches at the point of its surface along -n, and holds no
    // tipping torque: the torque of its friction is what makes it roll.
    const Vec3 r = ball ? n * -ball_radius : n * dot(point_sum / float(sliding) - c, n);
    const Vec3 slip = contact_slip(v, w_body, r, n);
    const float slip_speed = norm(slip);
    if (!(slip_speed > 0.0f)) return;
    const Vec3 t = slip / slip_speed;
    const ContactFriction mu = contact_friction(sorted.material_of(sorted.rank[body.first]), kPhaseRigid, scene_material, 0u);
    Vec3 dv, dw;
    if (ball) {
      if (!contact_friction_impulse(v, w_body, 1.0f / mass, inv_inertia, r, n, normal_dv, mu.mu_k, 0.0f, 0.0f, dv, dw))
        return;
      for (int i = body.first; i < body.first + body.count; ++i) {
        const int k = sorted.rank[i];
        sorted.velocity[k] = sorted.velocity[k] + dv + cross(dw, sorted.predicted[k] - c);
      }
      return;
    }
    // The contacts' mean distance from the point under the centre (the arm
    // of torsional friction, below), and the lowest of them along n.
    float arm = 0.0f, lowest = 1e30f;
    for (int i = body.first; i < body.first + body.count; ++i) {
      const int k = sorted.rank[i];
      if (contact.push[k] >= 0.0f) continue;
      const Vec3 q = sorted.predicted[k] - c;
      lowest = fminf(lowest, dot(q, n));
      arm += norm(q - n * dot(q, n));
    }
    arm /= float(sliding);
    // How far the face the body rests on reaches ahead of and behind the
    // point under the centre, along the slip: its particles within a radius
    // of the lowest contact, touching or not. The normal force moves along
    // the face to hold friction's tipping torque. On a fused floor, whose
    // relief is a fraction of a millimetre, only a few of them touch in any
    // one substep; the support of those alone left most of the torque
    // unheld, and the box pitched and lost speed in every substep, more the
    // more substeps.
    float ahead = 0.0f, behind = 0.0f;
    for (int i = body.first; i < body.first + body.count; ++i) {
      const Vec3 q = sorted.predicted[sorted.rank[i]] - c;
      if (dot(q, n) > lowest + radius) continue;
      const float along = dot(q, t);
      ahead = fmaxf(ahead, along), behind = fmaxf(behind, -along);
    }
    if (!contact_friction_impulse(v, w_body, 1.0f / mass, inv_inertia, r, n, normal_dv, mu.mu_k, ahead, behind, dv,
                                  dw))
      return;
    // Torsional friction: the spin about the normal slows by what mu times
    // the normal impulse, acting at the contacts' mean distance from the
    // point under the centre, can take out of it.
    const Vec3 w_after = w_body + dw;
    const float spin = dot(w_after, n);
    const float spin_inertia = dot(n, inertia * n);
    if (spin_inertia > 0.0f && mass * normal_dv > 0.0f) {
      const float most = mu.mu_k * mass * normal_dv * arm / spin_inertia;
      dw = dw - n * (spin > 0.0f ? fminf(spin, most) : fmaxf(spin, -most));
    }
    for (int i = body.first; i < body.first + body.count; ++i) {
      const int k = sorted.rank[i];
      sorted.velocity[k] = sorted.velocity[k] + dv + cross(dw, sorted.predicted[k] - c);
    }
  });
}

// on_start: match the start positions instead (after pre-stabilisation moved
// some of a body's particles, the rest must follow, or the body's step would
// turn the push into velocity); the bodies' state is left as it is.
void ParticleSolver::Impl::shape_matching(bool on_start, const int* only_if) {
  if (on_start) start_bodies.resize(bodies.size());
  if (on_start) body_predicted_step.resize(bodies.size());
  const SortedParticles sorted = sorted_view();
  const ParticlesView particles = particles_view();
  const SceneContacts contact = scene_contacts_view();
  const ObjectFlags object = object_flags();
  const BodiesView rigid = bodies_view();
  // What the match moves (the starts or the predictions), the bodies it
  // writes, and which particles lead it: those a stabilisation pushed, or
  // those touching the scene.
  Vec3* matched = on_start ? sorted.start : sorted.predicted;
  RigidBody* matched_bodies = on_start ? rigid.start : rigid.now;
  const float* leading = on_start ? contact.stabilised : contact.push;
  kernel(on_start ? "rigid_match_start" : "rigid_match", int(bodies.size()), [=] ARSIM_DEVICE_LAMBDA(int b) {
    if (only_if && *only_if == 0) return;
    RigidBody body = rigid.now[b];
    if (object.asleep[body.object]) return;
    if (on_start) {
      // The centre's predicted step (every stabilisation moves a start and
      // its prediction together, so it stays what the prediction made it).
      Vec3 step{0, 0, 0};
      float mass = 0.0f;
      for (int i = body.first; i < body.first + body.count; ++i) {
        const float m = 1.0f / particles.inverse_mass[i];
        step += (sorted.predicted[sorted.rank[i]] - matched[sorted.rank[i]]) * m;
        mass += m;
      }
      rigid.predicted_step[b] = step / mass;
    }
    // Particles touching the scene count as much heavier in the match: the
    // body then moves and turns to satisfy its contacts (their push and their
    // friction) instead of diluting them by the average over all its
    // particles, which needs many iterations to converge, lets a box sink
    // and creep down a ramp it should stand on, and weakens its friction by
    // the ratio of contact to other particles (the idea of Macklin 2014's
    // mass scaling, applied to the static scene's contacts; between two
    // bodies it would break the conservation of momentum).
    const ShapeMatch match = match_shape(
        body.first, body.count, body.center, body.rotation, [&](int i) { return matched[sorted.rank[i]]; },
        [&](int i) { return particles.rest[i]; },
        [&](int i) {
          return (leading[sorted.rank[i]] != 0.0f ? kContactWeight : 1.0f) / particles.inverse_mass[i];
        });
    body.rotation = match.rotation;
    body.center = match.center;
    matched_bodies[b] = body;
  });
  kernel(on_start ? "rigid_goal_start" : "rigid_goal", n, [=] ARSIM_DEVICE_LAMBDA(int i) {
    if (only_if && *only_if == 0) return;
    const int b = particles.body[i];
    if (b < 0) return;
    const RigidBody body = matched_bodies[b];
    if (object.asleep[rigid.now[b].object]) return;
    const int k = sorted.rank[i];
    // goal - p as (R q) - (p - c): differences of nearby points round less.
    const Vec3 to_goal = quat_to_mat(body.rotation) * particles.rest[i] - (matched[k] - body.center);
    matched[k] = matched[k] + to_goal * body.stiffness;
    // Moving a start position moves its prediction along: no velocity.
    if (on_start) sorted.predicted[k] = sorted.predicted[k] + to_goal * body.stiffness;
  });
}

}  // namespace arsim::solver
