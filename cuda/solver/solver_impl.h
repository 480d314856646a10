#pragma once
// Private to the solver: ParticleSolver::Impl (its state, its buffers and the
// stage and kernel bookkeeping), the small structs it keeps, and the helpers
// its stages share. Included by solver.cu, objects.cu and the stage_*.cu files.
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>

#include "core/atomic.h"
#include "core/buffer.h"
#include "core/parallel.h"
#include "solver/grid.h"
#include "solver/neighbours.h"
#include "solver/shapes.h"
#include "solver/solver.h"

namespace arsim::solver {

constexpr int kMaxStabilisePasses = 32;        // particle pre-stabilisation passes per frame, at most
constexpr float kUndecided = 3.0f;             // scene_push: a rigid contact waiting for its body's friction
// Fluid rests half a fluid spacing off a body's faces, held there by the
// body's share of its density; contacts only stop it at a quarter spacing.
// At half a spacing they carried a heavy box's weight through the fluid
// under it as a rigid sandwich instead of letting its pressure build.
constexpr float kFluidRigidMargin = 0.25f;

struct RigidBody {
  int first = 0, count = 0;  // particles, contiguous in particle order
  Vec3 center{0, 0, 0};      // centre of mass (world)
  Quat rotation = quat_identity();
  float stiffness = 1.0f;
  int object = 0;
  float collision_radius = 0.0f;  // > 0: meets the scene, fluid and cloth as a ball (RigidDesc)
  float inverse_mass = 0.0f;
};

// A body's centre of mass and its particles' mean velocity (if velocities is
// not null), its particle i read at index(i); masses are by particle order.
// The sums are of offsets from its last centre: a centroid of positions ~1 m
// from the origin rounds to ~1e-7 m. The sums go through lanes (core/lanes.h).
struct CentreSums {
  Vec3 offset, momentum;
  float mass;
};
ARSIM_HD inline CentreSums operator+(const CentreSums& a, const CentreSums& b) {
  return CentreSums{a.offset + b.offset, a.momentum + b.momentum, a.mass + b.mass};
}
template <class Lanes, class Index>
ARSIM_HD inline void body_centre(const Lanes& lanes, const RigidBody& body, const Vec3* positions,
                                 const Vec3* velocities, const float* inverse_masses, Index index, Vec3& centre,
                                 Vec3& velocity) {
  const CentreSums sums = lanes.template sum<CentreSums>(body.first, body.count, [&](int i) {
    const float m = 1.0f / inverse_masses[i];
    return CentreSums{(positions[index(i)] - body.center) * m, velocities ? velocities[index(i)] * m : Vec3{0, 0, 0},
                      m};
  });
  centre = body.center + sums.offset / sums.mass;
  velocity = sums.momentum / sums.mass;
}
template <class Index>
ARSIM_HD inline void body_centre(const RigidBody& body, const Vec3* positions, const Vec3* velocities,
                                 const float* inverse_masses, Index index, Vec3& centre, Vec3& velocity) {
  body_centre(SerialLanes{}, body, positions, velocities, inverse_masses, index, centre, velocity);
}

// A body's turn about its centre c: the particles' angular momentum, their
// inertia as points, and the sum of their masses times a cell's own inertia.
struct TurnSums {
  Vec3 angular;
  Mat3 points;
  float cells;
};
ARSIM_HD inline TurnSums operator+(const TurnSums& a, const TurnSums& b) {
  return TurnSums{a.angular + b.angular, a.points + b.points, a.cells + b.cells};
}

struct DistanceConstraint {
  int i, j;
  float rest, stiffness;
};

struct BendConstraint {
  int i[4];  // the two opposite vertices, then the shared edge
  float rest, stiffness;
};

// A long-range attachment (Kim, Chentanez and Mueller 2012): particle i may
// be at most `rest` from the pinned particle `pin` (its distance in the rest
// sheet), a unilateral constraint that stops a hanging cloth from stretching
// under its own weight however few iterations pass the load down the sheet.
struct Tether {
  int i, pin;
  float rest;
};

struct AeroTriangle {
  int i[3];
  float drag, lift;
};

struct HostParticles {
  std::vector<Vec3> x, v, rest;
  std::vector<float> w;
  std::vector<uint32_t> phase;
  std::vector<int> material;
  void push(Vec3 xi, Vec3 vi, Vec3 ri, float wi, uint32_t ph, int mat) {
    x.push_back(xi), v.push_back(vi), rest.push_back(ri), w.push_back(wi), phase.push_back(ph), material.push_back(mat);
  }
  int size() const { return int(x.size()); }
};

// Where each particle's own state lives (particle order), as compaction moves it.
struct ParticleState {
  Vec3 *position, *velocity, *rest, *surface_normal;
  float *inverse_mass, *surface_depth;
  uint32_t *phase, *surface_open;
  int* material;
  ARSIM_HD void copy_from(const ParticleState& from, int to_index, int from_index) const {
    position[to_index] = from.position[from_index];
    velocity[to_index] = from.velocity[from_index];
    rest[to_index] = from.rest[from_index];
    surface_normal[to_index] = from.surface_normal[from_index];
    inverse_mass[to_index] = from.inverse_mass[from_index];
    surface_depth[to_index] = from.surface_depth[from_index];
    phase[to_index] = from.phase[from_index];
    surface_open[to_index] = from.surface_open[from_index];
    material[to_index] = from.material[from_index];
  }
};

struct EmitterState {
  EmitterDesc desc;
  int object = 0;
  int material = 0;
  int emitted = 0;
  double age = 0.0;
  float pending_m = 0.0f;  // distance the stream has advanced since the last disc
};

inline bool finite3(Vec3 v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }

inline void require(bool ok, const std::string& message) {
  if (!ok) throw std::invalid_argument(message);
}

inline Quat quat_from_matrix(const Mat3& m) {
  // Shepperd's method: pick the largest of w, x, y, z to divide by.
  const float tr = m.m[0] + m.m[4] + m.m[8];
  Quat q;
  if (tr > 0.0f) {
    const float s = std::sqrt(tr + 1.0f) * 2.0f;
    q = Quat{0.25f * s, (m.m[7] - m.m[5]) / s, (m.m[2] - m.m[6]) / s, (m.m[3] - m.m[1]) / s};
  } else if (m.m[0] > m.m[4] && m.m[0] > m.m[8]) {
    const float s = std::sqrt(1.0f + m.m[0] - m.m[4] - m.m[8]) * 2.0f;
    q = Quat{(m.m[7] - m.m[5]) / s, 0.25f * s, (m.m[1] + m.m[3]) / s, (m.m[2] + m.m[6]) / s};
  } else if (m.m[4] > m.m[8]) {
    const float s = std::sqrt(1.0f + m.m[4] - m.m[0] - m.m[8]) * 2.0f;
    q = Quat{(m.m[2] - m.m[6]) / s, (m.m[1] + m.m[3]) / s, 0.25f * s, (m.m[5] + m.m[7]) / s};
  } else {
    const float s = std::sqrt(1.0f + m.m[8] - m.m[0] - m.m[4]) * 2.0f;
    q = Quat{(m.m[3] - m.m[1]) / s, (m.m[2] + m.m[6]) / s, (m.m[5] + m.m[7]) / s, 0.25f * s};
  }
  return quat_normalized(q);
}

inline uint32_t next_pow2(uint32_t v) {
  uint32_t p = 1;
  while (p < v) p <<= 1;
  return p;
}

ARSIM_HD inline bool is_live_fluid(uint32_t ph) { return (ph & kPhaseFluid) && !(ph & kPhaseRetired); }

// --- views ------------------------------------------------------------------
// What a kernel reads and writes: plain structs of device pointers, built by
// one Impl helper each and captured by value in the kernel's lambda. A view
// holds the buffers' pointers of the moment it is built, so a stage builds
// its views after any resize, sort or swap that moves the buffers it reads.

// The particle state, in particle order.
struct ParticlesView {
  Vec3* position;  // where the last substep left the particle
  Vec3* velocity;
  Vec3* predicted;  // this substep's prediction
  Vec3* rest;       // a rigid particle's offset in its body, a cloth particle's rest place
  float* inverse_mass;
  uint32_t* phase;
  int* material;
  const int* body;  // a rigid particle's body, -1 for the others
  // A rigid particle's place in its body (rigid_surface): the body-frame
  // normal, the depth below the surface and the cell's open faces.
  const Vec3* surface_normal;
  const float* surface_depth;
  const uint32_t* surface_open;
};

// The working copies in neighbour-grid order, rebuilt every substep
// (build_grid): grid slot k holds particle order[k], particle i is at rank[i].
struct SortedParticles {
  Vec3* predicted;
  Vec3* start;  // the substep's start position
  Vec3* velocity;
  Vec3* rest;
  float* inverse_mass;  // 0 for retired and sleeping particles
  uint32_t* phase;
  int* material;
  const Material* materials;  // the solver's table, indexed by material[k]
  int* order;
  int* rank;
  ARSIM_HD Material material_of(int k) const { return materials[material[k]]; }
};

// The end of a particle's substep, at grid slot k: its velocity from the
// substep's motion (the velocity update) and its state back in particle
// order (the write-back), for the passes over all particles and for a body's
// launch that ends its own particles' substep (rigid_velocity).
struct ParticleVelocity {
  SortedParticles sorted;
  float inv_h;
  ARSIM_HD void operator()(int k) const {
    sorted.velocity[k] = sorted.inverse_mass[k] > 0.0f ? (sorted.predicted[k] - sorted.start[k]) * inv_h : Vec3{0, 0, 0};
  }
};
struct WriteBack {
  SortedParticles sorted;
  ParticlesView particles;
  ARSIM_HD void operator()(int k) const {
    if (sorted.phase[k] & kPhaseRetired) return;
    const int i = sorted.order[k];
    particles.position[i] = sorted.predicted[k];
    particles.velocity[i] = sorted.velocity[k];
  }
};

// Per grid slot: the particle's contact with the real scene this substep.
struct SceneContacts {
  // 0 untouched, > 0 sticking, < 0 sliding, kUndecided: a rigid contact
  // waiting for its body's friction (scene_contacts, rigid_scene_stick).
  float* push;
  float* depth;
  Vec3* normal;
  float* stabilised;  // 1 where a stabilisation pass really pushed the particle
};

// Per grid slot: the real scene near the particle this substep, as the
// tangent plane of its distance where the particle starts the substep, found
// by the substep's first pass (scene_contacts on start, with the query its
// pre-stabilisation makes) and read by every later pass of the substep that
// asks how far the scene is: the contacts of each iteration, the scene's
// share of the fluid's density, the fluid's last contacts and its friction.
// Unified particle solvers find contacts against shapes once per step the
// same way (Macklin et al. 2014; FleX's shape collision margin); a query of
// the fused field walks to its zero crossing and reads its gradient twice
// (scene_sdf.h), and a fluid particle by the scene asked for seven of them a
// substep. The plane is found out to a reach beyond any of those passes' by
// the particle's way to its prediction and a particle radius more, the room
// the iterations have to move it; a particle that travels farther than its
// radius in a substep is swept against the field itself (scene_contacts).
struct ScenePlanes {
  Vec3* normal;   // the outward unit normal; zero where the scene is out of reach or unknown
  float* offset;  // the plane's signed distance at p is dot(normal, p) + offset

  // The distance and normal at p, if the scene has a plane here and p is
  // within reach of it (as SceneSdf::query_within).
  ARSIM_HD bool distance(int k, Vec3 p, float reach, float& d, Vec3& nrm) const {
    nrm = normal[k];
    if (nrm.x == 0.0f && nrm.y == 0.0f && nrm.z == 0.0f) return false;
    d = dot(nrm, p) + offset[k];
    return d < reach;
  }
};

// A rigid particle's place in its body (rigid_surface), in grid order: the
// world normal, the depth below the surface, the cell's open faces, the body.
struct SortedSurface {
  Vec3* normal;
  float* depth;
  uint32_t* open;
  int* body;
};

// Per rigid particle in grid order: its contacts with other bodies, for its
// body to take as a whole (rigid_pair_friction).
struct PairFriction {
  Vec3* slip;          // tangential slip, weighted by its body's share of each pair
  float* static_cap;   // mu_s times the push, likewise
  float* kinetic_cap;  // mu_k times the push
  int* contacts;
};

// Per body (d_bodies order).
struct BodiesView {
  RigidBody* now;    // where the constraints have put it
  RigidBody* start;  // where the substep started (rigid_motion, rigid_match_start)
  // At the start of a substep (rigid_motion): its centre, the centre's
  // velocity and its angular velocity, from its particles.
  Vec3* centroid;
  Vec3* velocity;
  Vec3* spin;
  Vec3* predicted_step;  // the centre's predicted displacement over the substep
  Vec3* ball_normal;     // a ball's scene contact normal this substep
  uint8_t* ball_touched;
  // Per ball in the list: its body, and the particles' push back on it this
  // iteration (ball_particle_contacts).
  const int* balls;
  FixedVec3* ball_reaction;
};

// Per object id.
struct ObjectFlags {
  const uint8_t* asleep;
  int* wake;   // set by a kernel: something woke the object
  int* speed;  // its fastest particle's speed (float bits, atomic_max_nonneg)
};

// Per fluid particle in grid order.
struct FluidState {
  float* lambda;       // the density constraint's multiplier
  float* density;      // the density ratio of the last pass
  Vec3* scene_grad;    // the gradient of the scene's share of the density
  Vec3* vorticity;
  Vec3* normal;        // Akinci's surface normal
};

// Contact-line friction of fluid against the scene, in the velocity update
// (velocity_update): a fluid particle touching the scene at the fluid's edge
// (below its rest density: a thin sheet, a puddle's rim) loses tangential
// speed as Coulomb's friction of its own weight's load on the surface would
// take it, mu g cos(slope) h a substep. Fluid in the bulk (at rest density,
// or pressed: a film under a sinking body, a dam break's surge) slides free;
// the edge's friction fades in linearly as the density falls to half its rest
// value.
struct FluidSceneFriction {
  SortedParticles sorted;
  FluidState fluid;
  ScenePlanes planes;
  float reach;  // how far from the scene a particle touches it
  float mu;     // the fluid's friction coefficient against the scene
  Vec3 gravity;
  float h;      // the substep

  ARSIM_HD void apply(int k) const {
    if (!is_live_fluid(sorted.phase[k]) || sorted.inverse_mass[k] <= 0.0f) return;
    const float edge = fminf(fmaxf(2.0f * (1.0f - fluid.density[k]), 0.0f), 1.0f);
    if (!(edge > 0.0f)) return;
    float d;
    Vec3 nrm;
    if (!planes.distance(k, sorted.predicted[k], reach, d, nrm)) return;
    const float load = -dot(gravity, nrm);  // the weight's component into the surface
    if (!(load > 0.0f)) return;
    const Vec3 v = sorted.velocity[k];
    const Vec3 vt = v - nrm * dot(v, nrm);
    const float speed = norm(vt);
    if (!(speed > 0.0f)) return;
    const float dv = fminf(speed, mu * edge * load * h);
    sorted.velocity[k] = v - vt * (dv / speed);
  }
};

// The cloth's constraints (coloured, tethers grouped by pin) and the
// aerodynamic forces accumulated per particle (particle order).
struct ClothView {
  const DistanceConstraint* stretch;
  const Tether* tethers;
  const BendConstraint* bend;
  const AeroTriangle* triangles;
  FixedVec3* aero_force;
};


// Which stages a step runs (Impl::plan_step).
struct StepPlan {
  bool simulate = false;  // particles exist and an object is awake
  bool fluid = false, cloth = false, rigid = false;  // an awake object of the kind
  // Particles meet each other: two solids, a solid and fluid, or a sheet that
  // collides with itself.
  bool contacts = false;
  bool grid = false;  // the neighbour grid is sorted: for contacts or fluid
  bool wake_test = false;  // an object sleeps: test whether the scene reached it
  // Every particle is a rigid body's (no fluid, cloth or static object, awake
  // or not): the bodies' launch ends every particle's substep.
  bool bodies_only = false;
  bool operator==(const StepPlan& o) const {
    return simulate == o.simulate && fluid == o.fluid && cloth == o.cloth && rigid == o.rigid &&
           contacts == o.contacts && grid == o.grid && wake_test == o.wake_test && bodies_only == o.bodies_only;
  }
};

// What shapes a frame's launches: while it stays the same, the frame
// captured once is replayed (ParticleSolver::Impl::step).
struct FrameKey {
  long long version = -1;  // ParticleSolver::Impl::version
  int n = 0;
  float dt = 0.0f;
  StepPlan plan;
  bool operator==(const FrameKey& o) const { return version == o.version && n == o.n && dt == o.dt && plan == o.plan; }
};

struct FluidNeighbours;
struct BodyPairFriction;
struct BodySceneFriction;

struct ParticleSolver::Impl {
  SolverParams params;
  int capacity = 0;
  int n = 0;
  double time = 0.0;
  scene::SceneSdf scene;

  // Particle state, in particle order.
  DeviceBuffer<Vec3> x, v, p, rest;
  DeviceBuffer<float> w;
  DeviceBuffer<uint32_t> phase;
  DeviceBuffer<int> material;

  // Working copies in neighbour-grid order, rebuilt every substep.
  DeviceBuffer<Vec3> sp, sp_next, sx, sv, sv_next, srest;
  DeviceBuffer<FixedVec3> aero_force;
  DeviceBuffer<float> sw, lambda, density, scene_push, contact_depth, stabilised;
  DeviceBuffer<Vec3> contact_normal;
  DeviceBuffer<Vec3> plane_normal;  // ScenePlanes
  DeviceBuffer<float> plane_offset;
  // Rigid particles' place in their body (rigid_surface): body-frame normal,
  // depth and open cell faces per particle; in grid order for the contacts,
  // the world normal, the depth, the open faces and the particle's body.
  DeviceBuffer<Vec3> surface_normal, ssurface_normal;
  DeviceBuffer<float> surface_depth, ssurface_depth;
  DeviceBuffer<uint32_t> surface_open, ssurface_open;
  DeviceBuffer<int> sbody;
  DeviceBuffer<int> moved_count;  // one counter: particles a stabilisation pass moved
  DeviceBuffer<int> retired_count;  // one counter: particles out of the bounds, counted at a frame's end
  // Friction between bodies, per rigid particle in grid order, for its body
  // to take as a whole (rigid_pair_friction): the tangential slip of its
  // contacts with other bodies and their Coulomb capacities (mu times the
  // push), each weighted by its body's share of the pair, and how many.
  DeviceBuffer<Vec3> pair_slip;
  DeviceBuffer<float> pair_static_cap, pair_kinetic_cap;
  DeviceBuffer<int> pair_contacts;
  DeviceBuffer<uint32_t> sphase, keys;
  DeviceBuffer<int> smat, order, rank, cell_start, cell_end, contact_count;
  DeviceBuffer<Vec3> omega, fluid_normal;
  DeviceBuffer<Vec3> scene_density_grad;  // per fluid particle: the gradient of the scene's share of its density
  uint32_t table_size = 0;
  DeviceBuffer<int> neighbour_index, neighbour_count;  // found by the first density pass of each substep
  SortScratch sort_scratch;

  std::vector<Material> materials;
  DeviceBuffer<Material> d_materials;

  std::vector<ObjectInfo> objects;
  DeviceBuffer<int> object_speed, object_wake;
  DeviceBuffer<uint8_t> object_asleep;

  std::vector<RigidBody> bodies;
  std::vector<Vec3> body_com_local;  // centre of mass in the description's body frame
  std::vector<int> object_body;      // object -> body index (-1 if not rigid)
  DeviceBuffer<RigidBody> d_bodies, start_bodies;
  // Per body: its centre's displacement over the substep as predicted, before
  // any constraint (the velocity its contacts' impulses are measured from).
  DeviceBuffer<Vec3> body_predicted_step;
  // Per ball (a body with a collision radius): the scene's normal at its
  // contact this substep, and whether it touched (rigid_ball_scene).
  // Per body at the start of a substep (rigid_motion): its centre, the
  // velocity of the centre and its angular velocity, from its particles.
  DeviceBuffer<Vec3> body_centroid, body_velocity, body_spin;
  DeviceBuffer<Vec3> ball_contact_normal;
  DeviceBuffer<uint8_t> ball_touched;
  std::vector<int> ball_list_host;  // the bodies that are balls
  DeviceBuffer<int> ball_list;
  DeviceBuffer<FixedVec3> ball_reaction;  // per ball in the list: the particles' push back, this iteration
  bool any_ball() const { return !ball_list_host.empty(); }
  bool rigid_awake = false;  // this step: a rigid body is awake (predict turns bodies)
  bool contacts_on = false;  // this step: particles meet each other (contact_count is this substep's)
  std::vector<int> rigid_particle_body_host;
  DeviceBuffer<int> rigid_particle_body;  // per particle: its body, or -1
  DeviceBuffer<int> compact_map;          // compaction: each survivor's old index
  // The stream's readout (readout.cu): quantised positions, the runs' first
  // particles and their labels.
  DeviceBuffer<uint16_t> readout_steps;
  DeviceBuffer<int> readout_run_starts;
  DeviceBuffer<uint32_t> readout_run_labels;

  std::vector<DistanceConstraint> stretch_host;
  std::vector<BendConstraint> bend_host;
  std::vector<int> stretch_colours, bend_colours;  // offsets of each colour's run
  std::vector<Tether> tether_host;
  std::vector<int> tether_groups;  // offsets of each pin's run (a phase each: no particle twice)
  PhaseTable cloth_phases;          // an iteration's constraints, phase by phase (build_cloth_phases)
  StagedSpan cloth_span;            // the particles they touch, by particle order
  DeviceBuffer<Tether> tethers;
  std::vector<AeroTriangle> aero_host;
  DeviceBuffer<DistanceConstraint> stretch;
  DeviceBuffer<BendConstraint> bend;
  DeviceBuffer<AeroTriangle> aero;
  bool cloth_self_collision = false;

  std::vector<EmitterState> emitters;

  StepStats stats;
  int launches = 0;
  long long items = 0;  // elements processed by kernels, summed
  int capacity_dropped = 0;  // emitted particles that found no room
  int retired = 0;           // particles that left the bounds so far
  bool asleep_dirty = false;  // object sleep flags changed: refresh the particles' phases
  float lattice_sum = 1.0f;    // kernel sum of a particle in a full fluid lattice
  float lattice_grad2 = 1.0f;  // sum of squared density-constraint gradients there
  // A rigid cell adds boundary_weight * cell_weight to a fluid particle's
  // density ratio: calibrated so that a particle of the lattice beside a
  // solid face, half a spacing from it, is at rest density.
  float boundary_weight = 0.0f;

  // --- derived sizes ----------------------------------------------------------
  float h_kernel() const { return 2.0f * params.radius; }
  float fluid_spacing() const { return solver::fluid_spacing(params); }
  // The real scene's surface as a material, for contact_friction.
  Material scene_surface() const { return Material{params.scene_static_friction, params.scene_dynamic_friction, 0.0f}; }
  float solid_mass_of(const Material& m) const {
    const float d = 2.0f * params.radius;
    return m.density * d * d * d;
  }
  float fluid_mass() const {
    const float s = fluid_spacing();
    return params.fluid.rest_density * s * s * s;
  }

  // The lattice sums the density constraint is normalised by (lattice_sum,
  // lattice_grad2, boundary_weight), from the parameters.
  void compute_lattice_sum();

  // --- views (built where a stage starts, after the resizes it makes) ----------
  ParticlesView particles_view() {
    return ParticlesView{x.data(),           v.data(),              p.data(),
                         rest.data(),        w.data(),              phase.data(),
                         material.data(),    rigid_particle_body.data(), surface_normal.data(),
                         surface_depth.data(), surface_open.data()};
  }
  SortedParticles sorted_view() {
    return SortedParticles{sp.data(),    sx.data(),   sv.data(),           srest.data(), sw.data(),
                           sphase.data(), smat.data(), d_materials.data(), order.data(), rank.data()};
  }
  SceneContacts scene_contacts_view() {
    return SceneContacts{scene_push.data(), contact_depth.data(), contact_normal.data(), stabilised.data()};
  }
  ScenePlanes scene_planes_view() { return ScenePlanes{plane_normal.data(), plane_offset.data()}; }
  // How far from the scene ScenePlanes are found: the farthest any pass
  // reads them (the contacts' 1.1 contact distances, the fluid density's
  // face of the scene plus its radius), and a particle radius more.
  float scene_plane_reach() const {
    const float contact = params.radius + params.collision_margin;
    return std::max(1.1f * contact, scene_share_face() + params.radius) + params.radius;
  }
  // Where the scene's share of a fluid particle's density sits as a face of
  // solid cells (SceneShare): half a fluid spacing beyond the contact distance.
  float scene_share_face() const { return params.radius + params.collision_margin - 0.5f * fluid_spacing(); }
  SortedSurface sorted_surface() {
    return SortedSurface{ssurface_normal.data(), ssurface_depth.data(), ssurface_open.data(), sbody.data()};
  }
  PairFriction pair_friction_view() {
    return PairFriction{pair_slip.data(), pair_static_cap.data(), pair_kinetic_cap.data(), pair_contacts.data()};
  }
  BodiesView bodies_view() {
    return BodiesView{d_bodies.data(),      start_bodies.data(),        body_centroid.data(),
                      body_velocity.data(), body_spin.data(),           body_predicted_step.data(),
                      ball_contact_normal.data(), ball_touched.data(),    ball_list.data(),
                      ball_reaction.data()};
  }
  ObjectFlags object_flags() { return ObjectFlags{object_asleep.data(), object_wake.data(), object_speed.data()}; }
  FluidState fluid_state() {
    return FluidState{lambda.data(), density.data(), scene_density_grad.data(), omega.data(), fluid_normal.data()};
  }
  ClothView cloth_view() { return ClothView{stretch.data(), tethers.data(), bend.data(), aero.data(), aero_force.data()}; }
  GridView grid_view() const;

  // --- stage bookkeeping ------------------------------------------------------
  // Stage timers are opt-in (set_stage_timers): marks on the device's
  // timeline around each stage, read after the frame (settle), never inside
  // step(). A timed frame runs its launches one by one; an untimed one
  // replays the frame captured before when nothing that shapes it changed.
  bool stage_timers = false;
  backend::Timeline timeline;
  struct StageMarks {
    std::size_t stage;
    int begin, end;
  };
  std::vector<StageMarks> stage_marks;

  template <class F>
  void stage(const char* name, F&& body) {
    const int before = launches;
    const long long items_before = items;
    const int begin = stage_timers ? timeline.mark() : -1;
    body();
    std::size_t i = 0;
    while (i < stats.stages.size() && stats.stages[i].name != name) ++i;
    if (i == stats.stages.size()) stats.stages.push_back(StageStat{name, 0.0, 0});
    StageStat& s = stats.stages[i];
    s.launches += launches - before;
    s.items += items - items_before;
    if (stage_timers) stage_marks.push_back(StageMarks{i, begin, timeline.mark()});
  }
  // A launch over count elements, counted (none for none).
  bool count_launch(int count) {
    if (count <= 0) return false;
    ++launches;
    items += count;
    return true;
  }
  // One launch of f(i) over elements (parallel_for).
  template <class F>
  void kernel(const char* name, int count, F f) {
    if (count_launch(count)) parallel_for(name, count, f);
  }
  // One launch of f(g, lanes) over groups (parallel_groups).
  template <class F>
  void groups(const char* name, int count, F f) {
    if (count_launch(count)) parallel_groups(name, count, f);
  }
  // One launch of f(k, lanes) over items (parallel_for_lanes), each with at
  // most most_lanes lanes.
  template <class F>
  void lanes_kernel(const char* name, int count, F f, int most_lanes = kWarpLanes) {
    if (count_launch(count)) parallel_for_lanes(name, count, f, most_lanes);
  }
  // Phases over a staged span (parallel_staged_phases), counted by the launches they take.
  template <class F>
  void staged_phases(const char* name, const PhaseTable& table, StagedSpan span, F f) {
    launches += parallel_staged_phases(name, table, span, f);
    items += table.items();
  }
  // A fill of device memory, counted as a launch (it is one on the GPU).
  template <class T>
  void zero(DeviceBuffer<T>& buffer) {
    if (buffer.size() == 0) return;
    ++launches;
    buffer.fill_zero();
  }

  // --- the frame as one launch ------------------------------------------------
  // Anything that changes what a frame launches (objects, parameters, the
  // scene, which objects sleep, the buffers' places) bumps the version; a
  // frame whose key (the version, n, dt, the plan) is its predecessor's
  // replays the graph captured from it.
  long long version = 0;
  void changed() { ++version; }
  FrameKey last_key;
  FrameKey uncapturable_key;  // a frame whose capture failed: run launch by launch
  backend::LaunchGraph frame_graph;
  std::vector<StageStat> graph_stages;  // the captured frame's stages (launches, items)
  // What the host learns of a frame (sleep speeds, wake flags, retired
  // particles) arrives in `report` after it; settle() takes it in before
  // anything reads or changes the state, so step() never waits for it.
  backend::Readback report;
  bool report_simulated = false;  // the reported frame was simulated (its retired count holds)
  void settle();

  // --- allocation -------------------------------------------------------------
  void allocate();

  // Objects of one material share its entry (objects.cu).
  int add_material(const Material& m);

  void require_room(int count, const std::string& what);

  // Appends particles (already validated) to the end of the state.
  void append(const HostParticles& h);

  int new_object(const std::string& name, ObjectKind kind, int count);

  // --- slots ------------------------------------------------------------------
  // Particles leave the state by compaction: the survivors move down in
  // order, so every object stays the runs of particles it was and only the
  // indices change (object ids do not). remove() compacts at once; fluid
  // that left the bounds keeps its slots (and its place in the statistics)
  // until an object or an emitter needs the room.
  void compact(const std::vector<char>& drop);
  void reclaim_retired_fluid();
  void upload_cloth_constraints();
  void build_cloth_phases();
  std::vector<uint8_t> object_self_collide;  // per object id: a cloth that collides with itself
  bool sorted_valid = false;  // the grid-order arrays (density, order) describe the particles now present

  // --- the step -----------------------------------------------------------------
  void step(float dt);
  void frame(const StepPlan& plan, float dt);  // a frame's launches
  StepPlan plan_step() const;
  void emit(float dt);
  void predict(float h, bool key_cells);
  void size_grid_table();
  void build_grid(bool sort, bool rigid_frames);
  void scene_contacts(bool stabilise, int iteration = 0, bool fluid_only = false);
  void rigid_scene_stick();
  void rigid_pair_friction();
  BodyPairFriction pair_friction();
  BodySceneFriction scene_sliding_friction(float h);
  void rigid_ball_scene(bool on_start);
  void ball_particle_contacts(bool cloth_only = false);
  void rigid_motion();
  void rigid_velocity(float h, bool scene_friction, bool end_substep);
  // When stabilising, moved_count is how many particles the pass moved.
  void particle_contacts(bool stabilise = false, bool cloth_only = false);
  FluidNeighbours fluid_neighbours();  // valid until sp is swapped
  void fluid_density(bool find_neighbours);
  template <bool kBodies, bool kFind>
  void fluid_density_pass();
  void cloth_constraints();
  // only_if: with on_start, a device counter: the match runs where it is non-zero.
  void shape_matching(bool on_start = false, const int* only_if = nullptr, bool pair_friction_first = false);
  // fluid_friction: with the fluid's contact-line friction against the scene (FluidSceneFriction).
  void velocity_update(float h, bool fluid_friction);
  void fluid_velocity_passes(float h);
  void write_back();
  void cloth_aerodynamics(float h);
  void measure_sleep();  // each object's fastest particle, for settle()
  void apply_sleep(const int* speed_bits, const int* wake);
  void count_retired();  // into retired_count: particles that left the bounds, of those present
  void wake_test();
};

}  // namespace arsim::solver
