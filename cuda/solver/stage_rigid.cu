// Rigid body stages: the bodies' motion at the start of a substep, their
// shape matching, their friction against the scene and between bodies, and
// the velocities they leave the substep with.
#include "solver/solver_impl.h"

namespace arsim::solver {

// What the per-body passes below sum over a body's particles (through
// GroupLanes: in order on the CPU, shared by a block's threads on the GPU).
// The scene contacts waiting for their body's friction: their tangential motion and depth.
struct ContactSums {
  Vec3 tangent;
  float depth;
  int contacts;
};
ARSIM_HD inline ContactSums operator+(const ContactSums& a, const ContactSums& b) {
  return ContactSums{a.tangent + b.tangent, a.depth + b.depth, a.contacts + b.contacts};
}
// The body's contacts with other bodies.
struct PairSums {
  Vec3 slip;
  float cap_s, cap_k;
  int pairs;
};
ARSIM_HD inline PairSums operator+(const PairSums& a, const PairSums& b) {
  return PairSums{a.slip + b.slip, a.cap_s + b.cap_s, a.cap_k + b.cap_k, a.pairs + b.pairs};
}
// The contacts that stuck (at points q from an origin), and whether
// anything else touched the body.
struct StuckSums {
  Vec3 points, normals;
  Mat3 squares;
  int stuck, touched;
};
ARSIM_HD inline StuckSums operator+(const StuckSums& a, const StuckSums& b) {
  return StuckSums{a.points + b.points, a.normals + b.normals, a.squares + b.squares, a.stuck + b.stuck,
                   a.touched + b.touched};
}
// The body's mass, momentum and first moment, and its sliding contacts.
struct SlideSums {
  Vec3 momentum, moment, normals, points;
  float mass;
  int sliding;
};
ARSIM_HD inline SlideSums operator+(const SlideSums& a, const SlideSums& b) {
  return SlideSums{a.momentum + b.momentum, a.moment + b.moment, a.normals + b.normals, a.points + b.points,
                   a.mass + b.mass, a.sliding + b.sliding};
}
// The sliding contacts' summed arm and their lowest point along the normal.
struct ArmReach {
  float arm, lowest;
};
struct ArmReachOp {
  ARSIM_HD ArmReach operator()(const ArmReach& a, const ArmReach& b) const {
    return ArmReach{a.arm + b.arm, fminf(a.lowest, b.lowest)};
  }
};
// How far the resting face reaches ahead of and behind the centre.
struct FaceReach {
  float ahead, behind;
};
struct FaceReachOp {
  ARSIM_HD FaceReach operator()(const FaceReach& a, const FaceReach& b) const {
    return FaceReach{fmaxf(a.ahead, b.ahead), fmaxf(a.behind, b.behind)};
  }
};
// The centre's step predicted for a body, mass-weighted.
struct StepSums {
  Vec3 step;
  float mass;
};
ARSIM_HD inline StepSums operator+(const StepSums& a, const StepSums& b) {
  return StepSums{a.step + b.step, a.mass + b.mass};
}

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
  groups("rigid_motion", int(bodies.size()), [=] ARSIM_DEVICE_LAMBDA(int b, const GroupLanes& lanes) {
    const RigidBody body = rigid.now[b];
    // Where the step starts from unless a stabilisation moves the start
    // (rigid_match_start then writes its own).
    if (lanes.leader()) rigid.start[b] = body;
    if (particles.phase[body.first] & (kPhaseRetired | kPhaseAsleep)) return;
    Vec3 c, vc;
    body_centre(lanes, body, particles.position, particles.velocity, particles.inverse_mass, [](int i) { return i; }, c,
                vc);
    const TurnSums turn = lanes.sum<TurnSums>(body.first, body.count, [&](int i) {
      const float m = 1.0f / particles.inverse_mass[i];
      const Vec3 q = particles.position[i] - c;
      return TurnSums{cross(q, particles.velocity[i] - vc) * m, point_inertia(q, m), 0.0f};
    });
    Mat3 inv;
    // A body of collinear particles has no inertia about its line: it turns
    // about the others only.
    const bool solid = inverse_symmetric(turn.points, inv);
    if (!lanes.leader()) return;
    rigid.centroid[b] = c;
    rigid.velocity[b] = vc;
    rigid.spin[b] = solid ? inv * turn.angular : Vec3{0, 0, 0};
  });
}

// Static friction of rigid bodies against the scene, per body, at the
// position level (where a velocity-level one would let a box creep down a
// ramp by gravity's displacement every substep): the body sticks if the mean
// tangential motion of its new contacts is below mu_s times their mean push,
// and then its contacts' tangential motion is cancelled. Deciding per
// particle would let the most-pressed corner of a sliding box stick and
// anchor the rest. A body that slides meets its friction at the velocity
// level, after the substep (BodySceneFriction).
void ParticleSolver::Impl::rigid_scene_stick() {
  const SortedParticles sorted = sorted_view();
  const SceneContacts contact = scene_contacts_view();
  const ObjectFlags object = object_flags();
  const BodiesView rigid = bodies_view();
  const Material scene_material = scene_surface();
  groups("rigid_scene_stick", int(bodies.size()), [=] ARSIM_DEVICE_LAMBDA(int b, const GroupLanes& lanes) {
    const RigidBody body = rigid.now[b];
    if (object.asleep[body.object]) return;
    const ContactSums sums = lanes.sum<ContactSums>(body.first, body.count, [&](int i) {
      const int k = sorted.rank[i];
      if (contact.push[k] != kUndecided) return ContactSums{};
      const Vec3 rel = sorted.predicted[k] - sorted.start[k], nrm = contact.normal[k];
      return ContactSums{rel - nrm * dot(rel, nrm), contact.depth[k], 1};
    });
    if (sums.contacts == 0) return;
    const ContactFriction mu = contact_friction(sorted.material_of(sorted.rank[body.first]), kPhaseRigid, scene_material, 0u);
    const bool sticks = norm(sums.tangent) < mu.mu_s * sums.depth;
    lanes.for_each(body.first, body.count, [&](int i) {
      const int k = sorted.rank[i];
      if (contact.push[k] != kUndecided) return;
      if (sticks) {
        const Vec3 rel = sorted.predicted[k] - sorted.start[k], nrm = contact.normal[k];
        sorted.predicted[k] = sorted.predicted[k] - (rel - nrm * dot(rel, nrm));
      }
      contact.push[k] = sticks ? 1.0f : -1.0f;
    });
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
struct BodyPairFriction {
  SortedParticles sorted;
  PairFriction pair;
  ObjectFlags object;
  BodiesView rigid;

  ARSIM_HD void operator()(int b, const GroupLanes& lanes) const {
    const RigidBody body = rigid.now[b];
    if (object.asleep[body.object]) return;  // a ball's particles hold no pairs (particle_contacts)
    const PairSums sums = lanes.sum<PairSums>(body.first, body.count, [&](int i) {
      const int k = sorted.rank[i];
      if (pair.contacts[k] == 0) return PairSums{};
      return PairSums{pair.slip[k], pair.static_cap[k], pair.kinetic_cap[k], pair.contacts[k]};
    });
    if (sums.pairs == 0) return;
    const Vec3 correction = body_friction_translation(sums.slip, sums.cap_s, sums.cap_k, sums.pairs);
    lanes.for_each(body.first, body.count,
                   [&](int i) { sorted.predicted[sorted.rank[i]] = sorted.predicted[sorted.rank[i]] + correction; });
  }
};

BodyPairFriction ParticleSolver::Impl::pair_friction() {
  return BodyPairFriction{sorted_view(), pair_friction_view(), object_flags(), bodies_view()};
}

void ParticleSolver::Impl::rigid_pair_friction() {
  const BodyPairFriction friction = pair_friction();
  groups("rigid_pair_friction", int(bodies.size()),
         [=] ARSIM_DEVICE_LAMBDA(int b, const GroupLanes& lanes) { friction(b, lanes); });
}

// Sliding friction of rigid bodies against the scene (pbd.h,
// contact_friction_impulse), once a substep after the velocity update: along
// the mean normal of the body's sliding contacts, from the change of its
// centre's velocity along that normal since the prediction (the contacts'
// normal impulse; a push that only resolved penetration present at the start
// of the substep moved the start as well, and is no impulse).
struct BodySceneFriction {
  SortedParticles sorted;
  ParticlesView particles;
  SceneContacts contact;
  ObjectFlags object;
  BodiesView rigid;
  Material scene_material;
  float radius, particle_radius;
  const int* touches;  // this substep's contact counts, null without particle contacts
  float cell_inertia;  // a lattice cube's own, per mass
  float inv_h;

  ARSIM_HD void operator()(int b, const GroupLanes& lanes) const {
    const RigidBody body = rigid.now[b];
    if (object.asleep[body.object]) return;
    // A body whose contacts stick was held at the position level
    // (rigid_scene_stick). Pinned by them (contacts_pin_the_body) and touched
    // by nothing else, it is at rest: three points of a rigid body that do
    // not move and are not on one line hold all of it. Something else that
    // touches it (a body spawned into it, one leaning on it, fluid) moves it
    // through contacts of its own, whose motion is real.
    const Vec3 origin = sorted.predicted[sorted.rank[body.first]];
    const StuckSums stuck = lanes.sum<StuckSums>(body.first, body.count, [&](int i) {
      const int k = sorted.rank[i];
      StuckSums term{};
      term.touched = touches && touches[k] > 0 ? 1 : 0;
      if (!(contact.push[k] > 0.0f)) return term;
      const Vec3 q = sorted.predicted[k] - contact.normal[k] * radius - origin;
      term.points = q;
      term.normals = contact.normal[k];
      term.squares = outer_product(q);
      term.stuck = 1;
      return term;
    });
    if (stuck.stuck > 0) {
      // A ball touches at a point, and rolls (its own contact, rigid_ball_scene).
      if (body.collision_radius <= 0.0f && stuck.touched == 0 && norm(stuck.normals) > 0.0f &&
          contacts_pin_the_body(stuck.points, stuck.squares, stuck.stuck, normalized(stuck.normals),
                                2.0f * particle_radius))
        lanes.for_each(body.first, body.count, [&](int i) { sorted.velocity[sorted.rank[i]] = Vec3{0, 0, 0}; });
      return;
    }
    const SlideSums slide = lanes.sum<SlideSums>(body.first, body.count, [&](int i) {
      const int k = sorted.rank[i];
      const float m = 1.0f / particles.inverse_mass[i];
      SlideSums term{sorted.velocity[k] * m, sorted.predicted[k] * m, Vec3{0, 0, 0}, Vec3{0, 0, 0}, m, 0};
      if (contact.push[k] < 0.0f) {
        term.normals = contact.normal[k];
        term.points = sorted.predicted[k] - contact.normal[k] * radius;
        term.sliding = 1;
      }
      return term;
    });
    const float mass = slide.mass;
    const int sliding = slide.sliding;
    const Vec3 normal_sum = slide.normals, point_sum = slide.points, momentum = slide.momentum, moment = slide.moment;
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
    const TurnSums turn = lanes.sum<TurnSums>(body.first, body.count, [&](int i) {
      const int k = sorted.rank[i];
      const float m = 1.0f / particles.inverse_mass[i];
      const Vec3 q = sorted.predicted[k] - c;
      return TurnSums{cross(q, sorted.velocity[k] - v) * m, point_inertia(q, m), m * cell_inertia};
    });
    const Vec3 angular = turn.angular;
    const Mat3 points = turn.points;
    Mat3 inertia = points;
    inertia.m[0] += turn.cells, inertia.m[4] += turn.cells, inertia.m[8] += turn.cells;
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
      lanes.for_each(body.first, body.count, [&](int i) {
        const int k = sorted.rank[i];
        sorted.velocity[k] = sorted.velocity[k] + dv + cross(dw, sorted.predicted[k] - c);
      });
      return;
    }
    // The contacts' mean distance from the point under the centre (the arm
    // of torsional friction, below), and the lowest of them along n.
    const ArmReach reach = lanes.reduce(body.first, body.count, ArmReach{0.0f, 1e30f}, [&](int i) {
      const int k = sorted.rank[i];
      if (contact.push[k] >= 0.0f) return ArmReach{0.0f, 1e30f};
      const Vec3 q = sorted.predicted[k] - c;
      return ArmReach{norm(q - n * dot(q, n)), dot(q, n)};
    }, ArmReachOp{});
    const float arm = reach.arm / float(sliding), lowest = reach.lowest;
    // How far the face the body rests on reaches ahead of and behind the
    // point under the centre, along the slip: its particles within a radius
    // of the lowest contact, touching or not. The normal force moves along
    // the face to hold friction's tipping torque. On a fused floor, whose
    // relief is a fraction of a millimetre, only a few of them touch in any
    // one substep; the support of those alone left most of the torque
    // unheld, and the box pitched and lost speed in every substep, more the
    // more substeps.
    const FaceReach face = lanes.reduce(body.first, body.count, FaceReach{0.0f, 0.0f}, [&](int i) {
      const Vec3 q = sorted.predicted[sorted.rank[i]] - c;
      if (dot(q, n) > lowest + radius) return FaceReach{0.0f, 0.0f};
      const float along = dot(q, t);
      return FaceReach{along, -along};
    }, FaceReachOp{});
    if (!contact_friction_impulse(v, w_body, 1.0f / mass, inv_inertia, r, n, normal_dv, mu.mu_k, face.ahead,
                                  face.behind, dv, dw))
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
    lanes.for_each(body.first, body.count, [&](int i) {
      const int k = sorted.rank[i];
      sorted.velocity[k] = sorted.velocity[k] + dv + cross(dw, sorted.predicted[k] - c);
    });
  }
};

BodySceneFriction ParticleSolver::Impl::scene_sliding_friction(float h) {
  return BodySceneFriction{sorted_view(),
                           particles_view(),
                           scene_contacts_view(),
                           object_flags(),
                           bodies_view(),
                           scene_surface(),
                           params.radius + params.collision_margin,
                           params.radius,
                           contacts_on ? contact_count.data() : nullptr,
                           (2.0f * params.radius) * (2.0f * params.radius) / 6.0f,
                           1.0f / h};
}

// The velocities a rigid body's particles leave the substep with: the motion
// that carries the body from where the substep started (start_bodies) to where
// its constraints put it, its centre's displacement over h and its turn's
// rotation vector over h, not each particle's chord, which is short of the arc
// by (w h)^2 / 6 of the turn in every substep. Deformable bodies (stiffness
// under 1) keep their particles' own.
struct BodyVelocity {
  SortedParticles sorted;
  ParticlesView particles;
  ObjectFlags object;
  BodiesView rigid;
  float inv_h;

  ARSIM_HD void operator()(int b, const GroupLanes& lanes) const {
    const RigidBody body = rigid.now[b];
    if (body.stiffness < 1.0f || object.asleep[body.object] || (sorted.phase[sorted.rank[body.first]] & kPhaseRetired)) return;
    Vec3 c, vc;
    body_centre(lanes, body, sorted.predicted, sorted.velocity, particles.inverse_mass,
                [=](int i) { return sorted.rank[i]; }, c, vc);
    const Vec3 spin = quat_rotation_vector(quat_normalized(body.rotation * quat_conjugate(rigid.start[b].rotation))) * inv_h;
    lanes.for_each(body.first, body.count, [&](int i) {
      const int k = sorted.rank[i];
      sorted.velocity[k] = vc + cross(spin, sorted.predicted[k] - c);
    });
  }
};

// scene_friction: the body's sliding friction against the scene follows in
// the same launch (BodySceneFriction reads only the body's own particles,
// which this pass has just written): one launch a substep fewer.
// end_substep: where every particle is a body's, the launch also ends its
// particles' substep, before and after the body's passes: their velocity
// update, which the body's velocity starts from, and their write-back (two
// launches a substep fewer; velocity_update and write_back are not run).
void ParticleSolver::Impl::rigid_velocity(float h, bool scene_friction, bool end_substep) {
  const SortedParticles sorted = sorted_view();
  const ParticlesView particles = particles_view();
  const BodiesView rigid = bodies_view();
  const BodyVelocity velocity{sorted, particles, object_flags(), rigid, 1.0f / h};
  if (!scene_friction && !end_substep) {
    groups("rigid_velocity", int(bodies.size()),
           [=] ARSIM_DEVICE_LAMBDA(int b, const GroupLanes& lanes) { velocity(b, lanes); });
    return;
  }
  const BodySceneFriction friction = scene_sliding_friction(h);
  const ParticleVelocity particle_velocity{sorted, 1.0f / h};
  const WriteBack write{sorted, particles};
  const int* rank = sorted.rank;
  groups(end_substep ? "rigid_end_substep" : "rigid_velocity_friction", int(bodies.size()),
         [=] ARSIM_DEVICE_LAMBDA(int b, const GroupLanes& lanes) {
           const RigidBody body = rigid.now[b];
           if (end_substep) {
             lanes.for_each(body.first, body.count, [&](int i) { particle_velocity(rank[i]); });
             lanes.sync();  // the particles' velocities, for the body's
           }
           velocity(b, lanes);
           if (scene_friction) {
             lanes.sync();  // the velocities every lane wrote, for the friction's sums
             friction(b, lanes);
           }
           if (end_substep) {
             lanes.sync();  // the velocities the friction changed
             lanes.for_each(body.first, body.count, [&](int i) { write(rank[i]); });
           }
         });
}

// on_start: match the start positions instead (after pre-stabilisation moved
// some of a body's particles, the rest must follow, or the body's step would
// turn the push into velocity); the bodies' state is left as it is.
// pair_friction_first: each body's friction against the others
// (rigid_pair_friction) runs first in the same launch, where nothing else
// runs between the contacts and the match: it moves only the body's own
// particles, which the match then reads.
void ParticleSolver::Impl::shape_matching(bool on_start, const int* only_if, bool pair_friction_first) {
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
  const BodyPairFriction friction = pair_friction();
  const char* name = on_start ? "rigid_match_start" : pair_friction_first ? "rigid_friction_match" : "rigid_match";
  groups(name, int(bodies.size()), [=] ARSIM_DEVICE_LAMBDA(int b, const GroupLanes& lanes) {
    if (pair_friction_first) {
      friction(b, lanes);
      lanes.sync();  // the positions every lane moved, for the match's sums
    }
    if (only_if && *only_if == 0) return;
    RigidBody body = rigid.now[b];
    if (object.asleep[body.object]) return;
    if (on_start) {
      // The centre's predicted step (every stabilisation moves a start and
      // its prediction together, so it stays what the prediction made it).
      const StepSums sums = lanes.sum<StepSums>(body.first, body.count, [&](int i) {
        const float m = 1.0f / particles.inverse_mass[i];
        return StepSums{(sorted.predicted[sorted.rank[i]] - matched[sorted.rank[i]]) * m, m};
      });
      if (lanes.leader()) rigid.predicted_step[b] = sums.step / sums.mass;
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
        lanes, body.first, body.count, body.center, body.rotation, [&](int i) { return matched[sorted.rank[i]]; },
        [&](int i) { return particles.rest[i]; },
        [&](int i) {
          return (leading[sorted.rank[i]] != 0.0f ? kContactWeight : 1.0f) / particles.inverse_mass[i];
        });
    body.rotation = match.rotation;
    body.center = match.center;
    if (lanes.leader()) matched_bodies[b] = body;
    // Each particle toward its goal, by the lanes that matched the body: the
    // body's particles are its run [first, first + count).
    const Mat3 rotation = quat_to_mat(body.rotation);
    lanes.for_each(body.first, body.count, [&](int i) {
      const int k = sorted.rank[i];
      // goal - p as (R q) - (p - c): differences of nearby points round less.
      const Vec3 to_goal = rotation * particles.rest[i] - (matched[k] - body.center);
      matched[k] = matched[k] + to_goal * body.stiffness;
      // Moving a start position moves its prediction along: no velocity.
      if (on_start) sorted.predicted[k] = sorted.predicted[k] + to_goal * body.stiffness;
    });
  });
}

}  // namespace arsim::solver
