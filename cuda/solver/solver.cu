// The unified particle solver: host orchestration and the kernels it launches.
// Every kernel is a lambda over particles (or constraints, or bodies) launched
// through core/parallel.h, so the same code runs under CUDA and OpenMP.
#include "solver/solver.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstring>
#include <stdexcept>

#include "core/atomic.h"
#include "core/buffer.h"
#include "core/parallel.h"
#include "solver/grid.h"
#include "solver/neighbours.h"
#include "solver/shapes.h"

namespace arsim::solver {

namespace {

constexpr float kContactWeight = 1e4f;         // shape-matching weight of a particle touching the scene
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

// A body's centre of mass and its particles' mean velocity (if V is not
// null), its particle i read at index(i). The sums are of offsets from its
// last centre: a centroid of positions ~1 m from the origin rounds to ~1e-7 m.
template <class Index>
ARSIM_HD inline void body_centre(const RigidBody& body, const Vec3* P, const Vec3* V, const float* W, Index index,
                                 Vec3& centre, Vec3& velocity) {
  Vec3 off{0, 0, 0}, momentum{0, 0, 0};
  float mass = 0.0f;
  for (int i = body.first; i < body.first + body.count; ++i) {
    const float m = 1.0f / W[i];
    off += (P[index(i)] - body.center) * m;
    if (V) momentum += V[index(i)] * m;
    mass += m;
  }
  centre = body.center + off / mass;
  velocity = momentum / mass;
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

bool finite3(Vec3 v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }

void require(bool ok, const std::string& message) {
  if (!ok) throw std::invalid_argument(message);
}

Quat quat_from_matrix(const Mat3& m) {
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

uint32_t next_pow2(uint32_t v) {
  uint32_t p = 1;
  while (p < v) p <<= 1;
  return p;
}

ARSIM_HD inline bool is_live_fluid(uint32_t ph) { return (ph & kPhaseFluid) && !(ph & kPhaseRetired); }

}  // namespace

const StageStat* StepStats::find(const std::string& name) const {
  for (const auto& s : stages)
    if (s.name == name) return &s;
  return nullptr;
}
int StepStats::launches(const std::string& name) const {
  const StageStat* s = find(name);
  return s ? s->launches : 0;
}
int StepStats::total_launches() const {
  int n = 0;
  for (const auto& s : stages) n += s.launches;
  return n;
}
long long StepStats::total_items() const {
  long long n = 0;
  for (const auto& s : stages) n += s.items;
  return n;
}

void validate(const Material& m, const std::string& where) {
  require(std::isfinite(m.static_friction) && m.static_friction >= 0.0f,
          where + ".static_friction: must be a finite number >= 0");
  require(std::isfinite(m.dynamic_friction) && m.dynamic_friction >= 0.0f,
          where + ".dynamic_friction: must be a finite number >= 0");
  require(std::isfinite(m.density) && m.density > 0.0f, where + ".density: must be > 0 (a positive mass)");
}

void validate(const SolverParams& p) {
  require(std::isfinite(p.radius) && p.radius > 0.0f, "solver.radius: must be > 0");
  require(finite3(p.gravity), "solver.gravity: must be finite");
  require(p.substeps >= 1 && p.substeps <= 64, "solver.substeps: 1 to 64");
  require(p.iterations >= 1 && p.iterations <= 100, "solver.iterations: 1 to 100");
  require(p.cloth_stretch_passes >= 1 && p.cloth_stretch_passes <= 16, "solver.cloth_stretch_passes: 1 to 16");
  require(std::isfinite(p.sor) && p.sor > 0.0f && p.sor < 2.0f, "solver.sor: between 0 and 2");
  require(std::isfinite(p.max_speed) && p.max_speed > 0.0f, "solver.max_speed: must be > 0");
  require(std::isfinite(p.sleep_speed) && p.sleep_speed >= 0.0f, "solver.sleep_speed: must be >= 0");
  require(p.sleep_frames >= 1, "solver.sleep_frames: must be >= 1");
  require(std::isfinite(p.damping) && p.damping >= 0.0f, "solver.damping: must be >= 0");
  require(std::isfinite(p.scene_static_friction) && p.scene_static_friction >= 0.0f,
          "solver.scene_static_friction: must be >= 0");
  require(std::isfinite(p.scene_dynamic_friction) && p.scene_dynamic_friction >= 0.0f,
          "solver.scene_dynamic_friction: must be >= 0");
  require(std::isfinite(p.collision_margin) && p.collision_margin >= 0.0f, "solver.collision_margin: must be >= 0");
  require(std::isfinite(p.mass_scaling_k) && p.mass_scaling_k >= 0.0f, "solver.mass_scaling_k: must be >= 0");
  require(finite3(p.bounds_min) && finite3(p.bounds_max) && p.bounds_min.x < p.bounds_max.x &&
              p.bounds_min.y < p.bounds_max.y && p.bounds_min.z < p.bounds_max.z,
          "solver.bounds: min must be below max on every axis");
  require(finite3(p.wind), "solver.wind: must be finite");
  require(std::isfinite(p.air_density) && p.air_density >= 0.0f, "solver.air_density: must be >= 0");
  const FluidParams& f = p.fluid;
  require(std::isfinite(f.rest_density) && f.rest_density > 0.0f, "fluid.rest_density: must be > 0");
  require(std::isfinite(f.rest_distance_ratio) && f.rest_distance_ratio >= 0.3f && f.rest_distance_ratio <= 1.0f,
          "fluid.rest_distance_ratio: 0.3 to 1");
  require(std::isfinite(f.relaxation) && f.relaxation > 0.0f, "fluid.relaxation: must be > 0");
  require(std::isfinite(f.artificial_pressure_k) && f.artificial_pressure_k >= 0.0f,
          "fluid.artificial_pressure_k: must be >= 0");
  require(std::isfinite(f.artificial_pressure_dq) && f.artificial_pressure_dq > 0.0f &&
              f.artificial_pressure_dq < 1.0f,
          "fluid.artificial_pressure_dq: between 0 and 1");
  require(f.artificial_pressure_n >= 1 && f.artificial_pressure_n <= 8, "fluid.artificial_pressure_n: 1 to 8");
  require(std::isfinite(f.viscosity) && f.viscosity >= 0.0f && f.viscosity <= 1.0f, "fluid.viscosity: 0 to 1");
  require(std::isfinite(f.vorticity) && f.vorticity >= 0.0f, "fluid.vorticity: must be >= 0");
  require(std::isfinite(f.cohesion) && f.cohesion >= 0.0f, "fluid.cohesion: must be >= 0");
  require(std::isfinite(f.surface_tension) && f.surface_tension >= 0.0f, "fluid.surface_tension: must be >= 0");
  require(std::isfinite(f.scene_friction) && f.scene_friction >= 0.0f, "fluid.scene_friction: must be >= 0");
}

struct FluidNeighbours;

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
  DeviceBuffer<Vec3> sp, sp_next, sx, sv, sv_next, srest, aero_force;
  DeviceBuffer<float> sw, lambda, density, scene_push, contact_depth, stabilised;
  DeviceBuffer<Vec3> contact_normal;
  // Rigid particles' place in their body (rigid_surface): body-frame normal,
  // depth and open cell faces per particle; in grid order for the contacts,
  // the world normal, the depth, the open faces and the particle's body.
  DeviceBuffer<Vec3> surface_normal, ssurface_normal;
  DeviceBuffer<float> surface_depth, ssurface_depth;
  DeviceBuffer<uint32_t> surface_open, ssurface_open;
  DeviceBuffer<int> sbody;
  DeviceBuffer<int> moved_count;  // one counter: particles a stabilisation pass moved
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
  DeviceBuffer<Vec3> ball_reaction;  // per ball in the list: the particles' push back, this iteration
  bool any_ball() const { return !ball_list_host.empty(); }
  bool rigid_awake = false;  // this step: a rigid body is awake (predict turns bodies)
  bool contacts_on = false;  // this step: particles meet each other (contact_count is this substep's)
  std::vector<int> rigid_particle_body_host;
  DeviceBuffer<int> rigid_particle_body;  // per particle: its body, or -1
  DeviceBuffer<int> compact_map;          // compaction: each survivor's old index

  std::vector<DistanceConstraint> stretch_host;
  std::vector<BendConstraint> bend_host;
  std::vector<int> stretch_colours, bend_colours;  // offsets of each colour's run
  std::vector<Tether> tether_host;
  std::vector<int> tether_groups;  // offsets of each pin's run (one launch each: no particle twice)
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

  void compute_lattice_sum() {
    const float h = h_kernel(), s = fluid_spacing();
    const int r = int(std::ceil(h / s));
    double sum = 0.0;
    for (int i = -r; i <= r; ++i)
      for (int j = -r; j <= r; ++j)
        for (int k = -r; k <= r; ++k) sum += poly6(s * s * float(i * i + j * j + k * k), h);
    lattice_sum = float(sum);
    // sum_k |grad_k C|^2 of a particle in the full lattice (C = rho/rho0 - 1).
    Vec3 self{0, 0, 0};
    double others = 0.0;
    for (int i = -r; i <= r; ++i)
      for (int j = -r; j <= r; ++j)
        for (int k = -r; k <= r; ++k) {
          if (i == 0 && j == 0 && k == 0) continue;
          const Vec3 d{s * float(i), s * float(j), s * float(k)};
          const Vec3 g = spiky_gradient(d, norm(d), h) * (1.0f / lattice_sum);
          self += g;
          others += double(dot(g, g));
        }
    lattice_grad2 = float(others + double(dot(self, self)));
    double half = 0.0;  // the lattice on the particle's side of the face: layers k >= 0
    for (int i = -r; i <= r; ++i)
      for (int j = -r; j <= r; ++j)
        for (int k = 0; k <= r; ++k) half += poly6(s * s * float(i * i + j * j + k * k), h);
    boundary_weight = float((sum - half) / sum / double(face_weight(0.5f * s, params.radius)));
  }

  // --- stage bookkeeping ------------------------------------------------------
  // Stages are timed by marks on the device's timeline, read once the step
  // has finished: waiting for each stage to time it left the GPU idle while
  // the host launched the next (at 10,000 particles most of a frame).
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
    const int begin = timeline.mark();
    body();
    const int end = timeline.mark();
    std::size_t i = 0;
    while (i < stats.stages.size() && stats.stages[i].name != name) ++i;
    if (i == stats.stages.size()) stats.stages.push_back(StageStat{name, 0.0, 0});
    StageStat& s = stats.stages[i];
    s.launches += launches - before;
    s.items += items - items_before;
    stage_marks.push_back(StageMarks{i, begin, end});
  }
  void read_stage_times() {
    timeline.wait();
    for (const StageMarks& m : stage_marks) stats.stages[m.stage].ms += timeline.ms(m.begin, m.end);
    stage_marks.clear();
    timeline.clear();
  }
  template <class F>
  void kernel(const char* name, int count, F f) {
    if (count <= 0) return;
    ++launches;
    items += count;
    parallel_for(name, count, f);
  }

  // --- allocation -------------------------------------------------------------
  void allocate() {
    const std::size_t c = std::size_t(capacity);
    for (auto* b : {&x, &v, &p, &rest, &sp, &sp_next, &sx, &sv, &sv_next, &srest, &aero_force, &omega, &fluid_normal,
                    &surface_normal, &ssurface_normal, &scene_density_grad, &pair_slip})
      b->resize(c);
    for (auto* b : {&w, &sw, &lambda, &density, &scene_push, &contact_depth, &stabilised, &surface_depth,
                    &ssurface_depth, &pair_static_cap, &pair_kinetic_cap})
      b->resize(c);
    contact_normal.resize(c);
    moved_count.resize(1);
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
  int add_material(const Material& m) {
    for (std::size_t i = 0; i < materials.size(); ++i)
      if (std::memcmp(&materials[i], &m, sizeof m) == 0) return int(i);
    materials.push_back(m);
    d_materials.upload(materials);
    return int(materials.size()) - 1;
  }

  void require_room(int count, const std::string& what) {
    require(count > 0, what + ": has no particles");
    if (count > capacity - n) reclaim_retired_fluid();
    require(count <= capacity - n, what + ": " + std::to_string(count) + " particles exceed the remaining capacity " +
                                       std::to_string(capacity - n) + " (capacity " + std::to_string(capacity) + ")");
  }

  // Appends particles (already validated) to the end of the state.
  void append(const HostParticles& h) {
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
  }

  int new_object(const std::string& name, ObjectKind kind, int count) {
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

  // --- slots ------------------------------------------------------------------
  // Particles leave the state by compaction: the survivors move down in
  // order, so every object stays the runs of particles it was and only the
  // indices change (object ids do not). remove() compacts at once; fluid
  // that left the bounds keeps its slots (and its place in the statistics)
  // until an object or an emitter needs the room.
  void compact(const std::vector<char>& drop);
  void reclaim_retired_fluid();
  void upload_cloth_constraints();
  std::vector<uint8_t> object_self_collide;  // per object id: a cloth that collides with itself
  bool sorted_valid = false;  // the grid-order arrays (density, order) describe the particles now present

  // --- the step -----------------------------------------------------------------
  void step(float dt);
  void emit(float dt);
  void predict(float h);
  void build_grid(bool sort, bool rigid_frames);
  void scene_contacts(bool stabilise, int iteration = 0, bool fluid_only = false);
  void rigid_scene_stick();
  void rigid_pair_friction();
  void rigid_ball_scene(bool on_start);
  void ball_particle_contacts(bool cloth_only = false);
  void rigid_motion();
  void rigid_velocity(float h);
  void rigid_scene_sliding_friction(float h);
  // Returns, when stabilising, how many particles the pass moved.
  int particle_contacts(bool stabilise = false, bool cloth_only = false);
  FluidNeighbours fluid_neighbours();  // valid until sp is swapped
  GridView grid_view() const { return GridView{cell_start.data(), cell_end.data(), table_size - 1, 1.0f / h_kernel()}; }
  void fluid_density(bool find_neighbours);
  template <bool kBodies, bool kFind>
  void fluid_density_pass();
  void cloth_constraints();
  void shape_matching(bool on_start = false);
  void velocity_update(float h);
  void fluid_velocity_passes(float h);
  void fluid_scene_friction(float h);
  void write_back();
  void cloth_aerodynamics(float h);
  void update_sleep();
  void wake_test();
};

// ---------------------------------------------------------------------------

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

// A rigid body's motion at the start of a substep, from its particles'
// velocities (which rigid_velocity left those of a rigid motion): its centre's
// velocity, and its angular velocity, the angular momentum over the
// particles' inertia. predict() turns the particles with it.
void ParticleSolver::Impl::rigid_motion() {
  body_centroid.resize(bodies.size());
  body_velocity.resize(bodies.size());
  body_spin.resize(bodies.size());
  start_bodies.resize(bodies.size());
  const Vec3* X = x.data();
  const Vec3* V = v.data();
  const float* W = w.data();
  const uint32_t* PH = phase.data();
  const RigidBody* B = d_bodies.data();
  RigidBody* START = start_bodies.data();
  Vec3* BC = body_centroid.data();
  Vec3* BV = body_velocity.data();
  Vec3* BW = body_spin.data();
  kernel("rigid_motion", int(bodies.size()), [=] ARSIM_DEVICE_LAMBDA(int b) {
    const RigidBody body = B[b];
    // Where the step starts from unless a stabilisation moves the start
    // (rigid_match_start then writes its own).
    START[b] = body;
    if (PH[body.first] & (kPhaseRetired | kPhaseAsleep)) return;
    Vec3 c, vc;
    body_centre(body, X, V, W, [](int i) { return i; }, c, vc);
    Vec3 angular{0, 0, 0};
    Mat3 inertia{{0, 0, 0, 0, 0, 0, 0, 0, 0}};
    for (int i = body.first; i < body.first + body.count; ++i) {
      const float m = 1.0f / W[i];
      const Vec3 q = X[i] - c;
      angular += cross(q, V[i] - vc) * m;
      add_point_inertia(inertia, q, m);
    }
    Mat3 inv;
    // A body of collinear particles has no inertia about its line: it turns
    // about the others only.
    const bool solid = inverse_symmetric(inertia, inv);
    BC[b] = c;
    BV[b] = vc;
    BW[b] = solid ? inv * angular : Vec3{0, 0, 0};
  });
}

// The velocities a rigid body's particles leave the substep with: the motion
// that carries the body from where the substep started (start_bodies) to where
// its constraints put it, its centre's displacement over h and its turn's
// rotation vector over h, not each particle's chord, which is short of the arc
// by (w h)^2 / 6 of the turn in every substep. Deformable bodies (stiffness
// under 1) keep their particles' own.
void ParticleSolver::Impl::rigid_velocity(float h) {
  const Vec3* SP = sp.data();
  Vec3* SV = sv.data();
  const int* RK = rank.data();
  const float* W = w.data();
  const uint32_t* SPH = sphase.data();
  const uint8_t* ASLEEP = object_asleep.data();
  const RigidBody* B = d_bodies.data();
  const RigidBody* START = start_bodies.data();
  const float inv_h = 1.0f / h;
  kernel("rigid_velocity", int(bodies.size()), [=] ARSIM_DEVICE_LAMBDA(int b) {
    const RigidBody body = B[b];
    if (body.stiffness < 1.0f || ASLEEP[body.object] || (SPH[RK[body.first]] & kPhaseRetired)) return;
    Vec3 c, vc;
    body_centre(body, SP, SV, W, [=](int i) { return RK[i]; }, c, vc);
    const Vec3 spin = quat_rotation_vector(quat_normalized(body.rotation * quat_conjugate(START[b].rotation))) * inv_h;
    for (int i = body.first; i < body.first + body.count; ++i) {
      const int k = RK[i];
      SV[k] = vc + cross(spin, SP[k] - c);
    }
  });
}

void ParticleSolver::Impl::predict(float h) {
  Vec3* X = x.data();
  Vec3* V = v.data();
  Vec3* P = p.data();
  float* W = w.data();
  uint32_t* PH = phase.data();
  const Vec3 g = params.gravity;
  const float damp = fmaxf(0.0f, 1.0f - params.damping * h);
  const float vmax = params.max_speed;
  const Vec3 lo = params.bounds_min, hi = params.bounds_max;
  const int* PB = rigid_particle_body.data();
  const RigidBody* B = d_bodies.data();
  const bool turn = rigid_awake;
  const Vec3* BC = body_centroid.data();
  const Vec3* BV = body_velocity.data();
  const Vec3* BW = body_spin.data();
  kernel("predict", n, [=] ARSIM_DEVICE_LAMBDA(int i) {
    const uint32_t ph = PH[i];
    if ((ph & (kPhaseRetired | kPhaseAsleep)) || W[i] <= 0.0f) {
      V[i] = Vec3{0, 0, 0};
      P[i] = X[i];
      return;
    }
    Vec3 vi = (V[i] + g * h) * damp;
    Vec3 pi = X[i] + vi * h;
    // A rigid particle turns with its body over the substep, on the arc,
    // not along its tangent: a straight step matched back onto the body
    // turns it by atan(w h) instead of w h, and a spinning ball lost a third
    // of its spin every 60 substeps.
    const int body = PB[i];
    if (turn && body >= 0 && B[body].stiffness >= 1.0f) {
      const Vec3 centre_v = (BV[body] + g * h) * damp;
      const Vec3 q = X[i] - BC[body];
      pi = BC[body] + centre_v * h + rotate_by(BW[body] * (h * damp), q);
      vi = (pi - X[i]) * (1.0f / h);
    }
    const float s = norm(vi);
    if (s > vmax) {
      vi = vi * (vmax / s);
      pi = X[i] + vi * h;
    }
    // A rigid body leaves as a whole, when its centre does.
    const Vec3 q = PB[i] >= 0 ? B[PB[i]].center : pi;
    if (!is_finite(pi) || !is_finite(q) || q.x < lo.x || q.y < lo.y || q.z < lo.z || q.x > hi.x || q.y > hi.y ||
        q.z > hi.z) {
      // Left the simulated region (or was fed a non-finite state): retire it
      // where it is rather than let it wander the neighbour grid forever.
      PH[i] = ph | kPhaseRetired;
      V[i] = Vec3{0, 0, 0};
      P[i] = is_finite(X[i]) ? X[i] : lo;
      if (!is_finite(X[i])) X[i] = lo;
      return;
    }
    V[i] = vi;
    P[i] = pi;
  });
}

// rigid_frames: also turn the rigid particles' surface normals into world
// space for contacts between bodies.
void ParticleSolver::Impl::build_grid(bool sort, bool rigid_frames) {
  const Vec3* P = p.data();
  const Vec3* X = x.data();
  const Vec3* R = rest.data();
  const float* W = w.data();
  const uint32_t* PH = phase.data();
  const int* M = material.data();
  uint32_t* K = keys.data();
  int* O = order.data();
  // The hash table follows the particles present, not the capacity, so an
  // almost empty solver clears an almost empty table.
  // At least 2^9 entries: the neighbour loops rely on the 27 cells around a
  // cell having distinct keys (grid.h).
  const uint32_t wanted = next_pow2(std::max<uint32_t>(1024u, 2u * uint32_t(n)));
  if (wanted != table_size) {
    table_size = wanted;
    cell_start.resize(table_size);
    cell_end.resize(table_size);
  }
  const GridView gv = grid_view();
  kernel("grid_hash", n, [=] ARSIM_DEVICE_LAMBDA(int i) {
    K[i] = sort ? gv.hash(gv.cell_of(P[i])) : 0u;
    O[i] = i;
  });
  if (sort) {
    ++launches;
    items += n;
    int key_bits = 0;
    while ((1u << key_bits) < table_size) ++key_bits;
    sort_pairs("grid_sort", keys, order, n, key_bits, sort_scratch);
    K = keys.data();
    O = order.data();
    backend::fill_bytes(cell_start.data(), 0xff, sizeof(int) * table_size);
    items += table_size;
    int* CS = cell_start.data();
    int* CE = cell_end.data();
    const int count = n;
    kernel("grid_cells", n, [=] ARSIM_DEVICE_LAMBDA(int k) {
      const uint32_t key = K[k];
      if (k == 0 || K[k - 1] != key) CS[key] = k;
      if (k == count - 1 || K[k + 1] != key) CE[key] = k + 1;
    });
  }
  Vec3* SP = sp.data();
  Vec3* SX = sx.data();
  Vec3* SR = srest.data();
  float* SW = sw.data();
  uint32_t* SPH = sphase.data();
  int* SM = smat.data();
  int* RK = rank.data();
  float* PUSH = scene_push.data();
  float* MOVED = stabilised.data();
  const int* PB = rigid_particle_body.data();
  const RigidBody* B = d_bodies.data();
  const Vec3* N = surface_normal.data();
  const float* D = surface_depth.data();
  const uint32_t* OPEN = surface_open.data();
  Vec3* SN = ssurface_normal.data();
  float* SD = ssurface_depth.data();
  uint32_t* SOPEN = ssurface_open.data();
  int* SB = sbody.data();
  kernel("grid_gather", n, [=] ARSIM_DEVICE_LAMBDA(int k) {
    PUSH[k] = 0.0f;
    MOVED[k] = 0.0f;
    const int i = O[k];
    SP[k] = P[i];
    SX[k] = X[i];
    SR[k] = R[i];
    const uint32_t ph = PH[i];
    SPH[k] = ph;
    SW[k] = (ph & (kPhaseRetired | kPhaseAsleep)) ? 0.0f : W[i];
    SM[k] = M[i];
    RK[i] = k;
    if (rigid_frames && PB[i] >= 0) {
      SN[k] = quat_to_mat(B[PB[i]].rotation) * N[i];
      SD[k] = D[i];
      SOPEN[k] = OPEN[i];
      SB[k] = PB[i];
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
  Vec3* SP = sp.data();
  const Vec3* SX = sx.data();
  float* PUSH = scene_push.data();
  const float* DEPTH = contact_depth.data();
  const Vec3* NRM = contact_normal.data();
  const int* RK = rank.data();
  const int* SM = smat.data();
  const Material* MAT = d_materials.data();
  const uint8_t* ASLEEP = object_asleep.data();
  const RigidBody* B = d_bodies.data();
  const Material scene_material = scene_surface();
  kernel("rigid_scene_stick", int(bodies.size()), [=] ARSIM_DEVICE_LAMBDA(int b) {
    const RigidBody body = B[b];
    if (ASLEEP[body.object]) return;
    Vec3 t_sum{0, 0, 0};
    float depth_sum = 0.0f;
    int contacts = 0;
    for (int i = body.first; i < body.first + body.count; ++i) {
      const int k = RK[i];
      if (PUSH[k] != kUndecided) continue;
      const Vec3 rel = SP[k] - SX[k], nrm = NRM[k];
      t_sum += rel - nrm * dot(rel, nrm);
      depth_sum += DEPTH[k];
      ++contacts;
    }
    if (contacts == 0) return;
    const ContactFriction mu = contact_friction(MAT[SM[RK[body.first]]], kPhaseRigid, scene_material, 0u);
    const bool sticks = norm(t_sum) < mu.mu_s * depth_sum;
    for (int i = body.first; i < body.first + body.count; ++i) {
      const int k = RK[i];
      if (PUSH[k] != kUndecided) continue;
      if (sticks) {
        const Vec3 rel = SP[k] - SX[k], nrm = NRM[k];
        SP[k] = SP[k] - (rel - nrm * dot(rel, nrm));
      }
      PUSH[k] = sticks ? 1.0f : -1.0f;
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
  Vec3* SP = sp.data();
  const Vec3* SLIP = pair_slip.data();
  const float* CAP_S = pair_static_cap.data();
  const float* CAP_K = pair_kinetic_cap.data();
  const int* PAIRS = pair_contacts.data();
  const int* RK = rank.data();
  const uint8_t* ASLEEP = object_asleep.data();
  const RigidBody* B = d_bodies.data();
  kernel("rigid_pair_friction", int(bodies.size()), [=] ARSIM_DEVICE_LAMBDA(int b) {
    const RigidBody body = B[b];
    if (ASLEEP[body.object]) return;  // a ball's particles hold no pairs (particle_contacts)
    Vec3 slip{0, 0, 0};
    float cap_s = 0.0f, cap_k = 0.0f;
    int pairs = 0;
    for (int i = body.first; i < body.first + body.count; ++i) {
      const int k = RK[i];
      if (PAIRS[k] == 0) continue;
      slip += SLIP[k];
      cap_s += CAP_S[k];
      cap_k += CAP_K[k];
      pairs += PAIRS[k];
    }
    if (pairs == 0) return;
    const Vec3 correction = body_friction_translation(slip, cap_s, cap_k, pairs);
    for (int i = body.first; i < body.first + body.count; ++i) SP[RK[i]] = SP[RK[i]] + correction;
  });
}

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
  Vec3* SP = sp.data();
  Vec3* SX = sx.data();
  const int* RK = rank.data();
  const float* W = w.data();
  const uint32_t* SPH = sphase.data();
  const uint8_t* ASLEEP = object_asleep.data();
  const RigidBody* B = d_bodies.data();
  Vec3* NORMAL = ball_contact_normal.data();
  uint8_t* TOUCHED = ball_touched.data();
  const scene::SceneSdf sdf = scene;
  const float margin = params.collision_margin, tolerance = 0.1f * params.radius;
  const float gl = norm(params.gravity);
  const Vec3 up = gl > 0.0f ? params.gravity * (-1.0f / gl) : Vec3{0, 1, 0};
  kernel(on_start ? "ball_scene_stabilise" : "ball_scene_contacts", int(bodies.size()), [=] ARSIM_DEVICE_LAMBDA(int b) {
    const RigidBody body = B[b];
    const float radius = body.collision_radius;
    if (!(radius > 0.0f) || ASLEEP[body.object] || (SPH[RK[body.first]] & kPhaseRetired)) return;
    if (on_start) TOUCHED[b] = 0;
    Vec3* P = on_start ? SX : SP;
    Vec3 c, unused;
    body_centre(body, P, nullptr, W, [=](int i) { return RK[i]; }, c, unused);
    const Vec3 last = NORMAL[b];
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
    if (depth > -tolerance) TOUCHED[b] = 1, NORMAL[b] = normal;
    if (depth <= 0.0f) return;
    const Vec3 push = normal * depth;
    for (int i = body.first; i < body.first + body.count; ++i) {
      const int k = RK[i];
      P[k] = P[k] + push;
      if (on_start) SP[k] = SP[k] + push;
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
  Vec3* SP = sp.data();
  const Vec3* SX = sx.data();
  const float* SW = sw.data();
  const uint32_t* SPH = sphase.data();
  const int* SM = smat.data();
  const Material* MAT = d_materials.data();
  const int* LIST = ball_list.data();
  const int balls = int(ball_list_host.size());
  const RigidBody* B = d_bodies.data();
  const RigidBody* START = start_bodies.data();
  const uint8_t* ASLEEP = object_asleep.data();
  const int* RK = rank.data();
  Vec3* REACTION = ball_reaction.data();
  int* WAKE = object_wake.data();
  ball_reaction.fill_zero();
  const float cloth_margin = params.radius, fluid_margin = kFluidRigidMargin * fluid_spacing();
  kernel("ball_particle_contacts", n, [=] ARSIM_DEVICE_LAMBDA(int k) {
    const uint32_t phk = SPH[k];
    const float wk = SW[k];
    if (!(phk & (cloth_only ? kPhaseCloth : kPhaseFluid | kPhaseCloth)) || (phk & kPhaseRetired) || wk <= 0.0f) return;
    Vec3 pk = SP[k];
    const Vec3 xk = SX[k];
    const float margin = (phk & kPhaseFluid) ? fluid_margin : cloth_margin;
    for (int l = 0; l < balls; ++l) {
      const RigidBody ball = B[LIST[l]];
      if (SPH[RK[ball.first]] & kPhaseRetired) continue;  // removed
      Vec3 nrm;
      float depth;
      if (!ball_contact(pk, ball.center, ball.collision_radius, margin, nrm, depth)) continue;
      // A sleeping ball holds still, and wakes when pressed.
      const bool asleep = ASLEEP[ball.object] != 0;
      if (asleep && depth > 0.05f * margin) WAKE[ball.object] = 1;
      const float wb = asleep ? 0.0f : ball.inverse_mass;
      const ContactFriction mu = contact_friction(MAT[SM[k]], phk, MAT[SM[RK[ball.first]]], kPhaseRigid);
      const Vec3 ball_step = asleep ? Vec3{0, 0, 0} : ball.center - START[LIST[l]].center;
      pk = pk + contact_response(nrm, depth, (pk - xk) - ball_step, wk / (wk + wb), mu.mu_s, mu.mu_k);
      if (wb > 0.0f) atomic_add(&REACTION[l], nrm * (-depth * wb / (wk + wb)));
    }
    SP[k] = pk;
  });
  if (cloth_only) return;  // the last pass of a sheet's contacts moves the sheet only
  const float* W = w.data();
  kernel("ball_reaction", balls, [=] ARSIM_DEVICE_LAMBDA(int l) {
    const RigidBody ball = B[LIST[l]];
    const Vec3 push = REACTION[l];
    if (dot(push, push) == 0.0f || ASLEEP[ball.object]) return;
    for (int i = ball.first; i < ball.first + ball.count; ++i)
      if (W[i] > 0.0f) SP[RK[i]] = SP[RK[i]] + push;
  });
}

// Sliding friction of rigid bodies against the scene (pbd.h,
// contact_friction_impulse), once a substep after the velocity update: along
// the mean normal of the body's sliding contacts, from the change of its
// centre's velocity along that normal since the prediction (the contacts'
// normal impulse; a push that only resolved penetration present at the start
// of the substep moved the start as well, and is no impulse).
void ParticleSolver::Impl::rigid_scene_sliding_friction(float h) {
  const Vec3* SP = sp.data();
  Vec3* SV = sv.data();
  const float* PUSH = scene_push.data();
  const Vec3* NRM = contact_normal.data();
  const int* RK = rank.data();
  const int* SM = smat.data();
  const float* W = w.data();
  const Material* MAT = d_materials.data();
  const uint8_t* ASLEEP = object_asleep.data();
  const RigidBody* B = d_bodies.data();
  const Vec3* PREDICTED = body_predicted_step.data();
  const Vec3* BALL_NORMAL = ball_contact_normal.data();
  const uint8_t* TOUCHED = ball_touched.data();
  const Material scene_material = scene_surface();
  const float radius = params.radius + params.collision_margin;
  const float particle_radius = params.radius;
  const int* TOUCHES = contacts_on ? contact_count.data() : nullptr;
  const float cell_inertia = (2.0f * params.radius) * (2.0f * params.radius) / 6.0f;  // a lattice cube's own, per mass
  const float inv_h = 1.0f / h;
  kernel("rigid_scene_friction", int(bodies.size()), [=] ARSIM_DEVICE_LAMBDA(int b) {
    const RigidBody body = B[b];
    if (ASLEEP[body.object]) return;
    Vec3 normal_sum{0, 0, 0}, point_sum{0, 0, 0}, momentum{0, 0, 0}, moment{0, 0, 0};
    // A body whose contacts stick was held at the position level
    // (rigid_scene_stick). Pinned by them (contacts_pin_the_body) and touched
    // by nothing else, it is at rest: three points of a rigid body that do
    // not move and are not on one line hold all of it. Something else that
    // touches it (a body spawned into it, one leaning on it, fluid) moves it
    // through contacts of its own, whose motion is real.
    const Vec3 origin = SP[RK[body.first]];
    Vec3 stuck_sum{0, 0, 0}, stuck_normal{0, 0, 0};
    Mat3 stuck_sq{{0, 0, 0, 0, 0, 0, 0, 0, 0}};
    int stuck = 0;
    bool touched = false;
    for (int i = body.first; i < body.first + body.count; ++i) {
      const int k = RK[i];
      if (TOUCHES && TOUCHES[k] > 0) touched = true;
      if (!(PUSH[k] > 0.0f)) continue;
      const Vec3 q = SP[k] - NRM[k] * radius - origin;
      stuck_sum += q;
      stuck_normal += NRM[k];
      add_outer_product(stuck_sq, q);
      ++stuck;
    }
    if (stuck > 0) {
      // A ball touches at a point, and rolls (its own contact, rigid_ball_scene).
      if (body.collision_radius <= 0.0f && !touched && norm(stuck_normal) > 0.0f &&
          contacts_pin_the_body(stuck_sum, stuck_sq, stuck, normalized(stuck_normal), 2.0f * particle_radius))
        for (int i = body.first; i < body.first + body.count; ++i) SV[RK[i]] = Vec3{0, 0, 0};
      return;
    }
    float mass = 0.0f;
    int sliding = 0;
    for (int i = body.first; i < body.first + body.count; ++i) {
      const int k = RK[i];
      const float m = 1.0f / W[i];
      mass += m;
      momentum += SV[k] * m;
      moment += SP[k] * m;
      if (PUSH[k] < 0.0f) {
        normal_sum += NRM[k];
        point_sum += SP[k] - NRM[k] * radius;
        ++sliding;
      }
    }
    const float ball_radius = body.collision_radius;
    const bool ball = ball_radius > 0.0f;
    if (ball ? !TOUCHED[b] : sliding == 0) return;
    const float len = norm(normal_sum);
    if (!ball && !(len > 0.0f)) return;
    const Vec3 n = ball ? BALL_NORMAL[b] : normal_sum / len;
    const Vec3 v = momentum / mass, c = moment / mass;
    const float normal_dv = dot(v - PREDICTED[b] * inv_h, n);
    // Angular momentum about the centre, and the inertia of the particles as
    // points (what the angular velocity carried by their velocities is
    // measured against) and as the body's (each particle a lattice cube of
    // its own inertia besides: what an impulse turns).
    Vec3 angular{0, 0, 0};
    Mat3 points{{0, 0, 0, 0, 0, 0, 0, 0, 0}};
    float cells = 0.0f;
    for (int i = body.first; i < body.first + body.count; ++i) {
      const int k = RK[i];
      const float m = 1.0f / W[i];
      const Vec3 q = SP[k] - c;
      angular += cross(q, SV[k] - v) * m;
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
    const ContactFriction mu = contact_friction(MAT[SM[RK[body.first]]], kPhaseRigid, scene_material, 0u);
    Vec3 dv, dw;
    if (ball) {
      if (!contact_friction_impulse(v, w_body, 1.0f / mass, inv_inertia, r, n, normal_dv, mu.mu_k, 0.0f, 0.0f, dv, dw))
        return;
      for (int i = body.first; i < body.first + body.count; ++i) {
        const int k = RK[i];
        SV[k] = SV[k] + dv + cross(dw, SP[k] - c);
      }
      return;
    }
    // The contacts' mean distance from the point under the centre (the arm
    // of torsional friction, below), and the lowest of them along n.
    float arm = 0.0f, lowest = 1e30f;
    for (int i = body.first; i < body.first + body.count; ++i) {
      const int k = RK[i];
      if (PUSH[k] >= 0.0f) continue;
      const Vec3 q = SP[k] - c;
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
      const Vec3 q = SP[RK[i]] - c;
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
      const int k = RK[i];
      SV[k] = SV[k] + dv + cross(dw, SP[k] - c);
    }
  });
}

void ParticleSolver::Impl::scene_contacts(bool stabilise, int iteration, bool fluid_only) {
  Vec3* SP = sp.data();
  Vec3* SX = sx.data();
  const float* SW = sw.data();
  const int* SM = smat.data();
  const Material* MAT = d_materials.data();
  const scene::SceneSdf sdf = scene;
  const float r = params.radius + params.collision_margin;
  const Material scene_material = scene_surface();
  float* MOVED = stabilised.data();
  const uint32_t* SPH = sphase.data();
  if (stabilise) {
    // Pre-stabilisation (Macklin 2014, 4.4): penetration already present at
    // the start of the step (a spawn into the scene, the scene moving) is
    // resolved by moving both the start and the predicted position, so the
    // push-out adds no velocity.
    kernel("scene_stabilise", n, [=] ARSIM_DEVICE_LAMBDA(int k) {
      if (SW[k] <= 0.0f || (SPH[k] & kPhaseSceneAsBody)) return;
      float d;
      Vec3 nrm;
      if (!sdf.query_within(SX[k], r, d, nrm)) return;
      const Vec3 push = nrm * (r - d);
      SX[k] = SX[k] + push;
      SP[k] = SP[k] + push;
      // Only a real push makes the particle lead its body's match: one that
      // merely rests on the surface (quantisation puts it a hair inside)
      // would otherwise pull the body back down as hard as the sunk ones
      // push it up.
      if (r - d > 0.01f * r) MOVED[k] = 1.0f;
    });
    return;
  }
  float* PUSH = scene_push.data();
  float* DEPTH = contact_depth.data();
  Vec3* NRM = contact_normal.data();
  const bool rigid_friction = !bodies.empty();
  const bool first_iteration = iteration == 0;
  kernel("scene_contacts", n, [=] ARSIM_DEVICE_LAMBDA(int k) {
    if (SW[k] <= 0.0f || (fluid_only && !(SPH[k] & kPhaseFluid)) || (SPH[k] & kPhaseSceneAsBody)) return;
    Vec3 pk = SP[k];
    const Vec3 xk = SX[k];
    float d;
    Vec3 nrm;
    // A step longer than the radius could pass a thin wall between two
    // samples: sweep it and stop where the particle first touches. Only an
    // approach counts: a particle sliding along a surface it rests on keeps
    // its motion.
    const Vec3 travel = pk - xk;
    const float len = norm(travel);
    if (len > r) {
      float d_start = 1e30f;
      // Beyond 1.1 r, d_start - 0.1 r exceeds any d < r that the test below sees.
      if (!sdf.query_within(xk, 1.1f * r, d_start, nrm)) d_start = 1e30f;
      const int samples = int(ceilf(len / (0.5f * r)));
      for (int s = 1; s <= samples; ++s) {
        const Vec3 q = xk + travel * (float(s) / float(samples));
        if (sdf.query_within(q, r, d, nrm) && d < d_start - 0.1f * r) {
          pk = q;
          break;
        }
      }
    }
    // Beyond 1.1 r neither a new contact nor a kept one (below) acts.
    if (!sdf.query_within(pk, 1.1f * r, d, nrm)) {
      SP[k] = pk;
      return;
    }
    const ContactFriction mu = contact_friction(MAT[SM[k]], SPH[k], scene_material, 0u);
    const float mu_s = mu.mu_s, mu_k = mu.mu_k;
    // Friction is decided once per substep, by the first iteration that
    // touches: stick (below mu_s times the push) or slide (reduced by mu_k
    // times the push), as in Macklin 2014 6.1. Later iterations see the
    // contact already resolved; a sticking contact then re-cancels the
    // tangential motion that other constraints (a rigid body's shape
    // matching) put back, and a sliding one is left alone: applying mu_k in
    // every iteration would multiply the friction. PUSH holds the decision:
    // 0 untouched, > 0 sticking, < 0 sliding.
    const float state = PUSH[k];
    const float depth = r - d;
    const Vec3 rel = pk - xk;
    const Vec3 t = rel - nrm * dot(rel, nrm);
    if (state == 0.0f) {
      if (depth > 0.0f && rigid_friction && (SPH[k] & kPhaseRigid)) {
        // A rigid body sticks or slides as a whole: rigid_scene_stick()
        // decides from all the contacts of the first iteration together; a
        // contact that only appears later gets its push, and friction only
        // if the body slides (rigid_scene_sliding_friction, after the step).
        pk = pk + nrm * depth;
        PUSH[k] = first_iteration ? kUndecided : -1.0f;
        DEPTH[k] = depth;
        NRM[k] = nrm;
      } else if (depth > 0.0f) {
        const bool sticks = norm(t) < mu_s * depth;
        pk = pk + nrm * depth - friction_correction(rel, nrm, depth, mu_s, mu_k);
        PUSH[k] = sticks ? 1.0f : -1.0f;
        // A particle that starts the substep where the camera never looked
        // (a hole in the fused floor: the shadow of a desk leg) can come out
        // of it behind a surface, deeper than any step could have taken it
        // across that surface; pushed out as a velocity, that depth over one
        // substep shot water up at 4-9 m/s. It is resolved as penetration
        // present at the start is: the start moves too.
        float start_tsdf;
        if (!sdf.grid.trilinear(xk, start_tsdf)) SX[k] = xk + nrm * depth;
      }
    } else if (depth > -0.1f * r) {
      pk = pk + nrm * fmaxf(depth, 0.0f);
      if (state > 0.0f) pk = pk - t;
    }
    SP[k] = pk;
  });
}

// Which neighbour pairs touch and how, shared by the two contact kernels.
struct ContactFilter {
  const Vec3* SR;
  const uint32_t* SPH;
  const Vec3* SN;        // rigid particles' world surface normals (sorted order)
  const float* SD;       // their depths below their body's surface
  const uint32_t* OPEN;  // their cells' faces on the surface
  const int* SB;         // their bodies
  const RigidBody* B;
  float radius, solid_d, fluid_solid_d;
  float fluid_rigid_margin;  // how far beyond a body's faces contacts keep fluid

  // The contact distance of the pair (k, j), or 0 if they do not interact.
  ARSIM_HD float distance(int k, int j, uint32_t phk) const {
    if (j == k) return 0.0f;
    const uint32_t phj = SPH[j];
    if (phj & kPhaseRetired) return 0.0f;
    const bool fluid_k = (phk & kPhaseFluid) != 0, fluid_j = (phj & kPhaseFluid) != 0;
    if (fluid_k && fluid_j) return 0.0f;  // fluid against fluid is the density constraint's job
    const float dist = (fluid_k || fluid_j) ? fluid_solid_d : solid_d;
    if (phase_object(phj) == phase_object(phk)) {
      if ((phk & (kPhaseRigid | kPhaseFluid)) || !(phk & kPhaseSelfCollide)) return 0.0f;
      // Cloth neighbours closer than the contact distance at rest are held by
      // the cloth's own constraints, not by contacts.
      const Vec3 dr = SR[k] - SR[j];
      if (dot(dr, dr) < dist * dist * 1.2f) return 0.0f;
    }
    return dist;
  }

  // Whether k at pk touches j at pj (contact distance dist), and if so the
  // way k moves (n) and the penetration: two bodies and fluid against a
  // body through the bodies' surface fields, everything else as spheres.
  ARSIM_HD bool touch(int k, int j, uint32_t phk, Vec3 pk, Vec3 pj, float dist, Vec3& n, float& depth) const {
    const uint32_t phj = SPH[j];
    const uint32_t both = phk & phj;
    if (both & kPhaseRigid) {
      const bool k_ref = rigid_contact_reference(SD[k], SD[j], phase_object(phk), phase_object(phj));
      const int ref = k_ref ? k : j, other = k_ref ? j : k;
      const RigidBody& ref_body = B[SB[ref]];
      // Surfaces that face each other meet at their faces (rigid_face_contact);
      // balls keep their spheres.
      if (!(SD[ref] > 0.0f) && ref_body.collision_radius <= 0.0f && B[SB[other]].collision_radius <= 0.0f) {
        const Vec3 d = k_ref ? pj - pk : pk - pj;
        const FaceContact face =
            rigid_face_contact(d, quat_to_mat(ref_body.rotation), OPEN[ref], SN[ref], SN[other], radius, n, depth);
        if (face == FaceContact::Apart) return false;
        if (face == FaceContact::Touch) {
          if (k_ref) n = n * -1.0f;
          return true;
        }
      }
      return rigid_contact_frame(pk, pj, SN[k], SD[k], SN[j], SD[j], k_ref, dist, n, depth);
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
    const RigidBody& body = B[SB[j]];
    if (body.collision_radius > 0.0f) return false;  // a ball meets them as a ball (ball_particle_contacts)
    const float margin = (ph & kPhaseFluid) ? fluid_rigid_margin : radius;
    return body_cell_contact(p - pj, quat_to_mat(body.rotation), OPEN[j], SN[j], SD[j], radius, margin, n, depth);
  }
};

// stabilise: Macklin 2014 4.4 for contacts between particles: overlap present
// at the start of the step (objects spawned into each other) is resolved by
// moving the start and the predicted positions together, so it adds no
// velocity; without it a half-overlapping spawn leaves at the clamp speed.
int ParticleSolver::Impl::particle_contacts(bool stabilise, bool cloth_only) {
  Vec3* SPW = sp.data();
  const Vec3* SP = stabilise ? sx.data() : sp.data();
  Vec3* OUT = sp_next.data();
  const Vec3* SX = sx.data();
  const float* SW = sw.data();
  const uint32_t* SPH = sphase.data();
  const int* SM = smat.data();
  const Material* MAT = d_materials.data();
  int* WAKE = object_wake.data();
  int* CC = contact_count.data();
  float* MOVED = stabilised.data();
  int* MOVED_COUNT = moved_count.data();
  Vec3* SLIP = pair_slip.data();
  float* CAP_S = pair_static_cap.data();
  float* CAP_K = pair_kinetic_cap.data();
  int* PAIRS = pair_contacts.data();
  const bool body_friction = !stabilise && !cloth_only;
  const RigidBody* BODIES = d_bodies.data();
  const int* SBODY = sbody.data();
  if (stabilise) moved_count.fill_zero();
  const float r_particle = params.radius;
  const GridView gv = grid_view();
  const ContactFilter filter{srest.data(),         SPH,           ssurface_normal.data(), ssurface_depth.data(),
                             ssurface_open.data(), sbody.data(), d_bodies.data(),        params.radius,
                             2.0f * params.radius, params.radius + 0.5f * fluid_spacing(),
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
  kernel(stabilise ? "stabilise_counts" : "contact_counts", n, [=] ARSIM_DEVICE_LAMBDA(int k) {
    const uint32_t phk = SPH[k];
    int count = 0;
    if (!(phk & kPhaseRetired)) {
      const Vec3 pk = SP[k];
      gv.for_each_candidate(pk, [&](int j) {
        const float dist = filter.distance(k, j, phk);
        Vec3 nrm;
        float depth;
        if (dist > 0.0f && filter.touch(k, j, phk, pk, SP[j], dist, nrm, depth)) ++count;
      });
    }
    CC[k] = count;
  });
  kernel(stabilise ? "particle_stabilise" : "particle_contacts", n, [=] ARSIM_DEVICE_LAMBDA(int k) {
    const Vec3 pk = SP[k];
    const uint32_t phk = SPH[k];
    OUT[k] = pk;
    if (body_friction) PAIRS[k] = 0;
    if ((phk & kPhaseRetired) || CC[k] == 0 || (cloth_only && !(phk & kPhaseCloth))) return;
    const float wk = SW[k];
    const bool asleep = (phk & kPhaseAsleep) != 0;
    if (wk <= 0.0f && !asleep) return;
    const Material mk = MAT[SM[k]];
    const Vec3 xk = stabilise ? pk : SX[k];
    const float hk = dot(pk, up);
    const int ck = CC[k];
    // A body's particle (not a ball's) takes its friction against other
    // bodies through its body (rigid_pair_friction).
    const bool body_k = body_friction && (phk & kPhaseRigid) && BODIES[SBODY[k]].collision_radius <= 0.0f;
    const float inv_k = body_k ? BODIES[SBODY[k]].inverse_mass : 0.0f;
    Vec3 sum{0, 0, 0}, slip{0, 0, 0};
    float cap_s = 0.0f, cap_k = 0.0f;
    int pairs = 0;
    bool woken = false;
    gv.for_each_candidate(pk, [&](int j) {
      const float dist = filter.distance(k, j, phk);
      if (dist <= 0.0f) return;
      const Vec3 pj = SP[j];
      float wj = SW[j];
      if (asleep) {
        // A sleeping particle does not move; it wakes when something awake
        // presses into it.
        if (wj > 0.0f) {
          const Vec3 d = pk - pj;
          if (dot(d, d) < 0.95f * 0.95f * dist * dist) woken = true;
        }
        return;
      }
      const uint32_t phj = SPH[j];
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
      const ContactFriction mu = contact_friction(mk, phk, MAT[SM[j]], phj);
      const float mu_s = mu.mu_s, mu_k = mu.mu_k;
      const Vec3 xj = stabilise ? pj : SX[j];
      Vec3 nrm;
      float depth;
      if (wk > 0.0f && filter.touch(k, j, phk, pk, pj, dist, nrm, depth)) {
        const Vec3 relative = (pk - xk) - (pj - xj);
        // Two bodies (neither a ball): the push here, the friction by the
        // body as a whole (rigid_pair_friction), each body taking its share
        // of the pair's slip by the bodies' masses, so the pair keeps its
        // momentum.
        const bool pair_of_bodies = body_k && (phj & kPhaseRigid) && BODIES[SBODY[j]].collision_radius <= 0.0f;
        if (pair_of_bodies) {
          const float inv_j = wj > 0.0f ? BODIES[SBODY[j]].inverse_mass : 0.0f;
          if (inv_k + inv_j > 0.0f) {
            const float share = inv_k / (inv_k + inv_j);
            slip += (relative - nrm * dot(relative, nrm)) * share;
            cap_s += mu_s * depth * share;
            cap_k += mu_k * depth * share;
            ++pairs;
          }
        }
        const Vec3 c = contact_response(nrm, depth, relative, wk_pair / (wk_pair + wj), pair_of_bodies ? 0.0f : mu_s,
                                        pair_of_bodies ? 0.0f : mu_k);
        // The last pass of a sheet's contacts moves the sheet alone: each of
        // its particles averages over its own contacts only.
        const int pair_count = cloth_only ? ck : (ck > CC[j] ? ck : CC[j]);
        sum += c * (1.0f / float(pair_count));
      }
    });
    if (woken) WAKE[phase_object(phk)] = 1;
    OUT[k] = pk + sum * omega;
    if (body_friction) {
      SLIP[k] = slip, CAP_S[k] = cap_s, CAP_K[k] = cap_k;
      PAIRS[k] = pairs;
    }
    if (stabilise) {
      SPW[k] = SPW[k] + sum * omega;
      if (norm(sum * omega) > 0.01f * r_particle) {
        MOVED[k] = 1.0f;
        atomic_add(MOVED_COUNT, 1);
      }
    }
  });
  if (!stabilise) {
    std::swap(sp, sp_next);
    return 0;
  }
  std::swap(sx, sp_next);
  int moved = 0;
  moved_count.download(&moved);
  return moved;
}

// The real scene's share of a fluid particle's density, as a face of solid
// cells (face_weight) at `face` from the scene's surface: half a fluid
// spacing beyond where the scene's contacts keep the particles, as for a body.
struct SceneShare {
  scene::SceneSdf sdf;
  float face, radius, weight;

  ARSIM_HD float operator()(Vec3 p, Vec3& grad) const {
    float d;
    Vec3 nrm;
    if (!sdf.query_within(p, face + radius, d, nrm)) return 0.0f;
    grad = nrm * (-weight * biweight((d - face) / radius) / radius);
    return weight * face_weight(d - face, radius);
  }
};

// What goes into a fluid particle's neighbour list (neighbours.h): live
// fluid within the kernel radius plus the skin, rigid cells within their
// reach. The list is built before anything retires in the substep.
struct ListedNeighbour {
  const Vec3* SP;
  const uint32_t* SPH;
  float fluid_r2, rigid_r2;
  ARSIM_HD bool operator()(Vec3 pk, int j) const {
    const uint32_t phj = SPH[j];
    if ((phj & kPhaseRetired) || !(phj & (kPhaseFluid | kPhaseRigid))) return false;
    const Vec3 d = pk - SP[j];
    return dot(d, d) < ((phj & kPhaseFluid) ? fluid_r2 : rigid_r2);
  }
};

// The fluid passes' view of their neighbours: the lists, the grid behind
// them and the rule that admits a neighbour, so a pass names only k.
struct FluidNeighbours {
  NeighbourList list;
  GridView grid;
  ListedNeighbour listed;

  template <class F>
  ARSIM_HD void for_each(int k, Vec3 pk, F&& f) const {
    list.for_each(k, pk, grid, [&](int j) { return listed(pk, j); }, f);
  }
  template <class F>
  ARSIM_HD void build(int k, Vec3 pk, F&& visit) const {
    list.build(k, pk, grid, [&](int j) { return listed(pk, j); }, visit);
  }
};

FluidNeighbours ParticleSolver::Impl::fluid_neighbours() {
  const float reach = h_kernel() * (1.0f + NeighbourList::kSkin);
  return FluidNeighbours{NeighbourList{neighbour_index.data(), neighbour_count.data(), n}, grid_view(),
                         ListedNeighbour{sp.data(), sphase.data(), reach * reach, 3.0f * reach * reach}};
}

void ParticleSolver::Impl::fluid_density(bool find_neighbours) {
  if (find_neighbours) {
    const std::size_t slots = std::size_t(n) * NeighbourList::kMaxNeighbours;
    if (neighbour_index.size() < slots) neighbour_index.resize(slots);
  }
  if (bodies.empty()) {
    if (find_neighbours) fluid_density_pass<false, true>();
    else fluid_density_pass<false, false>();
  } else {
    if (find_neighbours) fluid_density_pass<true, true>();
    else fluid_density_pass<true, false>();
  }
}

// kBodies: whether rigid bodies exist. Without them the rigid branches are
// compiled out, and the fluid passes need fewer registers per thread.
// kFind: the substep's first pass, which finds the neighbour lists as it
// visits the grid.
template <bool kBodies, bool kFind>
void ParticleSolver::Impl::fluid_density_pass() {
  const Vec3* SP = sp.data();
  Vec3* OUT = sp_next.data();
  const uint32_t* SPH = sphase.data();
  const float* SW = sw.data();
  float* L = lambda.data();
  float* D = density.data();
  Vec3* SG = scene_density_grad.data();
  const int* SB = sbody.data();
  const RigidBody* B = d_bodies.data();
  const GridView gv = grid_view();
  const FluidNeighbours nb = fluid_neighbours();
  const float h = h_kernel();
  const SphKernels sph(h);
  const float r_particle = params.radius;
  const float inv_lattice = 1.0f / lattice_sum;
  const float bw = boundary_weight;
  const float eps = params.fluid.relaxation / (h * h);
  const SceneShare scene_share{scene, params.radius + params.collision_margin - 0.5f * fluid_spacing(),
                               params.radius, bw};
  kernel(kFind ? "fluid_lambda_neighbours" : "fluid_lambda", n, [=] ARSIM_DEVICE_LAMBDA(int k) {
    const uint32_t phk = SPH[k];
    if (!(phk & kPhaseFluid) || (phk & kPhaseRetired)) {
      L[k] = 0.0f;
      if (kFind) nb.list.skip(k);
      return;
    }
    const Vec3 pk = SP[k];
    float sum_w = 0.0f, grad2 = 0.0f;
    Vec3 grad_k{0, 0, 0};
    const float wk = SW[k];
    float solid = 0.0f;
    // Only what the list admits comes here (live fluid, and rigid cells
    // where bodies exist): without bodies, no phase to read.
    auto visit = [&](int j) {
      if (kBodies && (SPH[j] & kPhaseRigid)) {
        const Mat3 R = quat_to_mat(B[SB[j]].rotation);
        Vec3 gu;
        const float c = cell_weight(transpose(R) * (pk - SP[j]), r_particle, gu);
        if (c <= 0.0f) return;
        solid += c;
        const Vec3 g = R * gu * bw;
        grad_k += g;
        if (wk > 0.0f) grad2 += SW[j] / wk * dot(g, g);
        return;
      }
      const Vec3 d = pk - SP[j];
      const float r2 = dot(d, d);
      if (r2 >= h * h) return;
      sum_w += sph.poly6(r2);
      if (j == k) return;
      const Vec3 g = sph.spiky_gradient(d, sqrtf(r2)) * inv_lattice;
      grad_k += g;
      grad2 += dot(g, g);
    };
    if (kFind) nb.build(k, pk, visit);
    else nb.for_each(k, pk, visit);
    Vec3 g_scene{0, 0, 0};
    const float ratio = sum_w * inv_lattice + bw * solid + scene_share(pk, g_scene);
    grad_k += g_scene;
    SG[k] = g_scene;
    grad2 += dot(grad_k, grad_k);
    D[k] = ratio;
    // Unilateral: the constraint only resists compression, so a free surface
    // neither pulls particles together nor forms clumps (cohesion is a
    // separate, explicit force).
    const float c = fmaxf(ratio - 1.0f, 0.0f);
    L[k] = SW[k] > 0.0f ? -c / (grad2 + eps) : 0.0f;
  });
  const float dq = params.fluid.artificial_pressure_dq * h;
  const float inv_w_dq = 1.0f / poly6(dq * dq, h);
  const float ap_k = params.fluid.artificial_pressure_k;
  // s_corr enters beside the lambdas, so it is measured in their unit: the
  // lambda of a unit density error in a full neighbourhood. Taken raw
  // (Macklin and Mueller's k = 0.1) it would outweigh lambdas by ~1e4 at a
  // 2 cm kernel and blow the fluid apart.
  const float inv_lattice_grad2 = 1.0f / lattice_grad2;
  const int ap_n = params.fluid.artificial_pressure_n;
  kernel("fluid_position_delta", n, [=] ARSIM_DEVICE_LAMBDA(int k) {
    const Vec3 pk = SP[k];
    OUT[k] = pk;
    const uint32_t phk = SPH[k];
    if ((phk & kPhaseRetired) || SW[k] <= 0.0f) return;
    if (kBodies && (phk & kPhaseRigid)) {
      // The fluid's pressure on this cell, back onto the body: the mirror of
      // the push the cell's share of density gives each fluid neighbour.
      const Mat3 R = quat_to_mat(B[SB[k]].rotation);
      const Mat3 Rt = transpose(R);
      const float wk = SW[k];
      Vec3 dp{0, 0, 0};
      gv.for_each_candidate(pk, [&](int j) {
        const uint32_t phj = SPH[j];
        if (!(phj & kPhaseFluid) || (phj & kPhaseRetired) || SW[j] <= 0.0f || L[j] == 0.0f) return;
        Vec3 gu;
        if (cell_weight(Rt * (SP[j] - pk), r_particle, gu) <= 0.0f) return;
        dp -= R * gu * (bw * L[j] * wk / SW[j]);
      });
      OUT[k] = pk + dp;
      return;
    }
    if (!(phk & kPhaseFluid)) return;
    const float lk = L[k];
    Vec3 dp{0, 0, 0};
    if (lk != 0.0f) dp += SG[k] * lk;
    nb.for_each(k, pk, [&](int j) {
      if (j == k) return;
      if (kBodies && (SPH[j] & kPhaseRigid)) {  // listed: live fluid or rigid cells
        if (lk == 0.0f) return;
        const Mat3 R = quat_to_mat(B[SB[j]].rotation);
        Vec3 gu;
        if (cell_weight(transpose(R) * (pk - SP[j]), r_particle, gu) > 0.0f) dp += R * gu * (bw * lk);
        return;
      }
      const Vec3 d = pk - SP[j];
      const float r2 = dot(d, d);
      if (r2 >= h * h) return;
      float scorr = 0.0f;
      if (ap_k > 0.0f) {
        float ratio = sph.poly6(r2) * inv_w_dq;
        float pw = 1.0f;
        for (int e = 0; e < ap_n; ++e) pw *= ratio;
        scorr = -ap_k * pw * inv_lattice_grad2;
      }
      dp += sph.spiky_gradient(d, sqrtf(r2)) * ((lk + L[j] + scorr) * inv_lattice);
    });
    OUT[k] = pk + dp;
  });
  std::swap(sp, sp_next);
}

void ParticleSolver::Impl::cloth_constraints() {
  // Gauss-Seidel by colour: the constraints of one colour share no particle,
  // so each colour is projected in place in one launch, at full strength. A
  // Jacobi average over a particle's ~10 constraints would make the cloth
  // ten times softer for the same iterations.
  Vec3* SP = sp.data();
  const float* SW = sw.data();
  const int* RK = rank.data();
  const DistanceConstraint* ST = stretch.data();
  for (int pass = 0; pass < params.cloth_stretch_passes; ++pass) {
    for (std::size_t c = 0; c + 1 < stretch_colours.size(); ++c) {
      const int first = stretch_colours[c];
      kernel("cloth_stretch", stretch_colours[c + 1] - first, [=] ARSIM_DEVICE_LAMBDA(int e) {
        const DistanceConstraint dc = ST[first + e];
        const int i = RK[dc.i], j = RK[dc.j];
        const float wi = SW[i], wj = SW[j];
        if (wi + wj <= 0.0f) return;
        const Vec3 pi = SP[i], pj = SP[j];
        SP[i] = pi + distance_correction(pi, pj, wi, wj, dc.rest, dc.stiffness);
        SP[j] = pj + distance_correction(pj, pi, wj, wi, dc.rest, dc.stiffness);
      });
    }
  }
  const Tether* TE = tethers.data();
  for (std::size_t g = 0; g + 1 < tether_groups.size(); ++g) {
    const int first = tether_groups[g];
    kernel("cloth_tethers", tether_groups[g + 1] - first, [=] ARSIM_DEVICE_LAMBDA(int e) {
      const Tether t = TE[first + e];
      const int i = RK[t.i];
      if (SW[i] <= 0.0f) return;
      const Vec3 d = SP[i] - SP[RK[t.pin]];
      const float len = norm(d);
      if (len > t.rest) SP[i] = SP[i] - d * ((len - t.rest) / len);
    });
  }
  const BendConstraint* BE = bend.data();
  for (std::size_t c = 0; c + 1 < bend_colours.size(); ++c) {
    const int first = bend_colours[c];
    kernel("cloth_bend", bend_colours[c + 1] - first, [=] ARSIM_DEVICE_LAMBDA(int e) {
      const BendConstraint bc = BE[first + e];
      int idx[4];
      Vec3 q[4];
      float wq[4];
      for (int a = 0; a < 4; ++a) {
        idx[a] = RK[bc.i[a]];
        q[a] = SP[idx[a]];
        wq[a] = SW[idx[a]];
      }
      Vec3 dp[4];
      if (!bending_corrections(q, wq, bc.rest, bc.stiffness, dp)) return;
      for (int a = 0; a < 4; ++a) SP[idx[a]] = q[a] + dp[a];
    });
  }
}

// Greedy colouring of constraints so that no two of one colour share a
// particle; reorders `items` by colour and returns the colour offsets.
template <class C, class Particles>
std::vector<int> colour_constraints(std::vector<C>& items, int particle_count, Particles particles_of) {
  std::vector<std::vector<uint64_t>> used(static_cast<std::size_t>(particle_count));  // colour bitsets per particle
  std::vector<int> colour(items.size());
  int colours = 0;
  for (std::size_t e = 0; e < items.size(); ++e) {
    const auto ps = particles_of(items[e]);
    int c = 0;
    for (;; ++c) {
      bool free = true;
      for (int pidx : ps) {
        const auto& u = used[std::size_t(pidx)];
        if (std::size_t(c / 64) < u.size() && (u[std::size_t(c / 64)] >> (c % 64)) & 1u) free = false;
      }
      if (free) break;
    }
    for (int pidx : ps) {
      auto& u = used[std::size_t(pidx)];
      if (u.size() <= std::size_t(c / 64)) u.resize(std::size_t(c / 64) + 1, 0);
      u[std::size_t(c / 64)] |= uint64_t(1) << (c % 64);
    }
    colour[e] = c;
    colours = std::max(colours, c + 1);
  }
  std::vector<int> offsets(std::size_t(colours) + 1, 0);
  for (int c : colour) ++offsets[std::size_t(c) + 1];
  for (int c = 0; c < colours; ++c) offsets[std::size_t(c) + 1] += offsets[std::size_t(c)];
  std::vector<C> sorted(items.size());
  std::vector<int> fill(offsets.begin(), offsets.end() - 1);
  for (std::size_t e = 0; e < items.size(); ++e) sorted[std::size_t(fill[std::size_t(colour[e])]++)] = items[e];
  items.swap(sorted);
  return offsets;
}

// on_start: match the start positions instead (after pre-stabilisation moved
// some of a body's particles, the rest must follow, or the body's step would
// turn the push into velocity); the bodies' state is left as it is.
void ParticleSolver::Impl::shape_matching(bool on_start) {
  Vec3* SP = on_start ? sx.data() : sp.data();
  Vec3* PRED = sp.data();
  if (on_start) start_bodies.resize(bodies.size());
  const RigidBody* BIN = d_bodies.data();
  RigidBody* B = on_start ? start_bodies.data() : d_bodies.data();
  const float* MOVED = stabilised.data();
  const Vec3* R = rest.data();
  const float* W = w.data();
  const int* RK = rank.data();
  const uint8_t* ASLEEP = object_asleep.data();
  const float* STICK = on_start ? MOVED : scene_push.data();
  if (on_start) body_predicted_step.resize(bodies.size());
  Vec3* PREDICTED = body_predicted_step.data();
  kernel(on_start ? "rigid_match_start" : "rigid_match", int(bodies.size()), [=] ARSIM_DEVICE_LAMBDA(int b) {
    RigidBody body = BIN[b];
    if (ASLEEP[body.object]) return;
    if (on_start) {
      // The centre's predicted step (every stabilisation moves a start and
      // its prediction together, so it stays what the prediction made it).
      Vec3 step{0, 0, 0};
      float mass = 0.0f;
      for (int i = body.first; i < body.first + body.count; ++i) {
        const float m = 1.0f / W[i];
        step += (PRED[RK[i]] - SP[RK[i]]) * m;
        mass += m;
      }
      PREDICTED[b] = step / mass;
    }
    // Particles touching the scene count as much heavier in the match: the
    // body then moves and turns to satisfy its contacts (their push and their
    // friction) instead of diluting them by the average over all its
    // particles, which needs many iterations to converge, lets a box sink
    // and creep down a ramp it should stand on, and weakens its friction by
    // the ratio of contact to other particles (the idea of Macklin 2014's
    // mass scaling, applied to the static scene's contacts; between two
    // bodies it would break the conservation of momentum).
    // Sums of offsets from the last centre rather than of positions: the
    // float rounding of a centroid at ~1 m from the origin is a bias of
    // ~1e-7 m per iteration, which becomes a velocity error of 1e-5 m/s.
    const Vec3 ref = body.center;
    Vec3 off{0, 0, 0}, rest_off{0, 0, 0};
    float msum = 0.0f;
    for (int i = body.first; i < body.first + body.count; ++i) {
      const int k = RK[i];
      const float m = (STICK[k] != 0.0f ? kContactWeight : 1.0f) / W[i];
      off += (SP[k] - ref) * m;
      rest_off += R[i] * m;
      msum += m;
    }
    off = off / msum;
    rest_off = rest_off / msum;
    // A = sum m (p - c) (q - q_c)^T, q the rest offsets (Mueller et al. 2005, eq. 7).
    Mat3 A{{0, 0, 0, 0, 0, 0, 0, 0, 0}};
    for (int i = body.first; i < body.first + body.count; ++i) {
      const int k = RK[i];
      const float m = (STICK[k] != 0.0f ? kContactWeight : 1.0f) / W[i];
      const Vec3 d = (SP[k] - ref - off) * m, q = R[i] - rest_off;
      A.m[0] += d.x * q.x, A.m[1] += d.x * q.y, A.m[2] += d.x * q.z;
      A.m[3] += d.y * q.x, A.m[4] += d.y * q.y, A.m[5] += d.y * q.z;
      A.m[6] += d.z * q.x, A.m[7] += d.z * q.y, A.m[8] += d.z * q.z;
    }
    body.rotation = extract_rotation(A, body.rotation, 8);
    // The centre of mass itself follows from the weighted match.
    body.center = ref + off - quat_to_mat(body.rotation) * rest_off;
    B[b] = body;
  });
  const int* PB = rigid_particle_body.data();
  kernel(on_start ? "rigid_goal_start" : "rigid_goal", n, [=] ARSIM_DEVICE_LAMBDA(int i) {
    const int b = PB[i];
    if (b < 0) return;
    const RigidBody body = B[b];
    if (ASLEEP[BIN[b].object]) return;
    const int k = RK[i];
    // goal - p as (R q) - (p - c): differences of nearby points round less.
    const Vec3 to_goal = quat_to_mat(body.rotation) * R[i] - (SP[k] - body.center);
    SP[k] = SP[k] + to_goal * body.stiffness;
    // Moving a start position moves its prediction along: no velocity.
    if (on_start) PRED[k] = PRED[k] + to_goal * body.stiffness;
  });
}

void ParticleSolver::Impl::velocity_update(float h) {
  const Vec3* SP = sp.data();
  const Vec3* SX = sx.data();
  const float* SW = sw.data();
  Vec3* SV = sv.data();
  const float inv_h = 1.0f / h;
  kernel("velocity_update", n, [=] ARSIM_DEVICE_LAMBDA(int k) {
    SV[k] = SW[k] > 0.0f ? (SP[k] - SX[k]) * inv_h : Vec3{0, 0, 0};
  });
}

// Contact-line friction of fluid against the scene, after the velocity
// update: a fluid particle touching the scene at the fluid's edge (below its
// rest density: a thin sheet, a puddle's rim) loses tangential speed as
// Coulomb's friction of its own weight's load on the surface would take it,
// mu g cos(slope) h a substep. Fluid in the bulk (at rest density, or pressed:
// a film under a sinking body, a dam break's surge) slides free; the edge's
// friction fades in linearly as the density falls to half its rest value.
void ParticleSolver::Impl::fluid_scene_friction(float h) {
  const Vec3* SP = sp.data();
  Vec3* SV = sv.data();
  const uint32_t* SPH = sphase.data();
  const float* SW = sw.data();
  const float* D = density.data();
  const scene::SceneSdf sdf = scene;
  const float reach = 1.1f * (params.radius + params.collision_margin);
  const float mu = params.fluid.scene_friction;
  const Vec3 g = params.gravity;
  kernel("fluid_scene_friction", n, [=] ARSIM_DEVICE_LAMBDA(int k) {
    if (!is_live_fluid(SPH[k]) || SW[k] <= 0.0f) return;
    const float edge = fminf(fmaxf(2.0f * (1.0f - D[k]), 0.0f), 1.0f);
    if (!(edge > 0.0f)) return;
    float d;
    Vec3 nrm;
    if (!sdf.query_within(SP[k], reach, d, nrm)) return;
    const float load = -dot(g, nrm);  // the weight's component into the surface
    if (!(load > 0.0f)) return;
    const Vec3 v = SV[k];
    const Vec3 vt = v - nrm * dot(v, nrm);
    const float speed = norm(vt);
    if (!(speed > 0.0f)) return;
    const float dv = fminf(speed, mu * edge * load * h);
    SV[k] = v - vt * (dv / speed);
  });
}

void ParticleSolver::Impl::fluid_velocity_passes(float h) {
  const Vec3* SP = sp.data();
  const uint32_t* SPH = sphase.data();
  const float* SW = sw.data();
  const float* D = density.data();
  const FluidNeighbours nb = fluid_neighbours();
  const float hk = h_kernel();
  // The lists hold live fluid and, where bodies exist, rigid cells.
  const bool with_bodies = !bodies.empty();
  const SphKernels sph(hk);
  const float inv_lattice = 1.0f / lattice_sum;
  const FluidParams fp = params.fluid;
  if (fp.vorticity > 0.0f) {
    const Vec3* SV = sv.data();
    Vec3* OM = omega.data();
    kernel("fluid_vorticity", n, [=] ARSIM_DEVICE_LAMBDA(int k) {
      Vec3 om{0, 0, 0};
      if (is_live_fluid(SPH[k])) {
        const Vec3 pk = SP[k], vk = SV[k];
        nb.for_each(k, pk, [&](int j) {
          if (j == k || (with_bodies && !is_live_fluid(SPH[j]))) return;
          const Vec3 d = pk - SP[j];
          const float r = norm(d);
          if (r >= hk) return;
          // curl v = sum_j (v_j - v_i) x grad_j W_ij, grad_j W = -grad_i W.
          om += cross(SV[j] - vk, -sph.spiky_gradient(d, r)) * inv_lattice;
        });
      }
      OM[k] = om;
    });
    Vec3* SVW = sv.data();
    const float eps = fp.vorticity;
    kernel("fluid_confinement", n, [=] ARSIM_DEVICE_LAMBDA(int k) {
      if (!is_live_fluid(SPH[k]) || SW[k] <= 0.0f) return;
      const Vec3 pk = SP[k];
      const float mk = norm(OM[k]);
      Vec3 eta{0, 0, 0};
      nb.for_each(k, pk, [&](int j) {
        if (j == k || (with_bodies && !is_live_fluid(SPH[j]))) return;
        const Vec3 d = pk - SP[j];
        const float r = norm(d);
        if (r >= hk) return;
        eta += sph.spiky_gradient(d, r) * ((norm(OM[j]) - mk) * inv_lattice);
      });
      const float el = norm(eta);
      if (el < 1e-9f) return;
      // f = eps (N x omega), N = eta / |eta| (Fedkiw et al. 2001).
      SVW[k] = SVW[k] + cross(eta / el, OM[k]) * (eps * h);
    });
  }
  if (fp.cohesion > 0.0f || fp.surface_tension > 0.0f) {
    Vec3* FN = fluid_normal.data();
    kernel("fluid_normals", n, [=] ARSIM_DEVICE_LAMBDA(int k) {
      Vec3 nk{0, 0, 0};
      if (is_live_fluid(SPH[k])) {
        const Vec3 pk = SP[k];
        nb.for_each(k, pk, [&](int j) {
          if (j == k || (with_bodies && !is_live_fluid(SPH[j]))) return;
          const Vec3 d = pk - SP[j];
          const float r = norm(d);
          if (r >= hk) return;
          // Akinci 2013 eq. 6: n_i = h sum_j (m_j / rho_j) grad W_ij.
          nk += sph.spiky_gradient(d, r) * (hk * inv_lattice / fmaxf(D[j], 0.1f));
        });
      }
      FN[k] = nk;
    });
    Vec3* SVW = sv.data();
    const float gc = fp.cohesion, gs = fp.surface_tension;
    const float h3 = hk * hk * hk;
    kernel("fluid_cohesion", n, [=] ARSIM_DEVICE_LAMBDA(int k) {
      if (!is_live_fluid(SPH[k]) || SW[k] <= 0.0f) return;
      const Vec3 pk = SP[k], nk = FN[k];
      const float dk = D[k];
      Vec3 acc{0, 0, 0};
      nb.for_each(k, pk, [&](int j) {
        if (j == k || (with_bodies && !is_live_fluid(SPH[j]))) return;
        const Vec3 d = pk - SP[j];
        const float r = norm(d);
        if (r >= hk || r < 1e-9f) return;
        // Akinci 2013 eq. 1-4, per unit mass, volumes in lattice units;
        // K corrects the particle deficiency at the surface.
        const float kij = 2.0f / fmaxf(dk + D[j], 0.1f);
        const Vec3 coh = d * (-gc * akinci_cohesion(r, hk) * h3 * inv_lattice / r);
        const Vec3 curv = (nk - FN[j]) * (-gs);
        acc += (coh + curv) * kij;
      });
      SVW[k] = SVW[k] + acc * h;
    });
  }
  if (fp.viscosity > 0.0f) {
    const Vec3* SV = sv.data();
    Vec3* OUT = sv_next.data();
    const float c = fp.viscosity;
    kernel("fluid_viscosity", n, [=] ARSIM_DEVICE_LAMBDA(int k) {
      const Vec3 vk = SV[k];
      OUT[k] = vk;
      if (!is_live_fluid(SPH[k]) || SW[k] <= 0.0f) return;
      const Vec3 pk = SP[k];
      Vec3 dv{0, 0, 0};
      nb.for_each(k, pk, [&](int j) {
        if (j == k || (with_bodies && !is_live_fluid(SPH[j]))) return;
        const Vec3 d = pk - SP[j];
        const float r2 = dot(d, d);
        if (r2 >= hk * hk) return;
        // XSPH (Schechter and Bridson 2012 as used by Macklin and Mueller 2013).
        dv += (SV[j] - vk) * (sph.poly6(r2) * inv_lattice);
      });
      OUT[k] = vk + dv * c;
    });
    std::swap(sv, sv_next);
  }
}

void ParticleSolver::Impl::write_back() {
  const Vec3* SP = sp.data();
  const Vec3* SV = sv.data();
  const int* O = order.data();
  const uint32_t* SPH = sphase.data();
  Vec3* X = x.data();
  Vec3* V = v.data();
  kernel("write_back", n, [=] ARSIM_DEVICE_LAMBDA(int k) {
    if (SPH[k] & kPhaseRetired) return;
    const int i = O[k];
    X[i] = SP[k];
    V[i] = SV[k];
  });
}

void ParticleSolver::Impl::cloth_aerodynamics(float h) {
  const Vec3* X = x.data();
  Vec3* V = v.data();
  const float* W = w.data();
  const AeroTriangle* T = aero.data();
  const Vec3 wind = params.wind;
  const float rho = params.air_density;
  // Per-triangle forces from the velocities at the start of the pass.
  Vec3* F = aero_force.data();  // particle order, zeroed again as it is applied
  kernel("cloth_aero_forces", int(aero_host.size()), [=] ARSIM_DEVICE_LAMBDA(int t) {
    const AeroTriangle tri = T[t];
    const Vec3 a = X[tri.i[0]], b = X[tri.i[1]], c = X[tri.i[2]];
    const Vec3 vrel = (V[tri.i[0]] + V[tri.i[1]] + V[tri.i[2]]) * (1.0f / 3.0f) - wind;
    const float speed = norm(vrel);
    if (speed < 1e-6f) return;
    Vec3 nrm = cross(b - a, c - a);
    const float twice_area = norm(nrm);
    if (twice_area < 1e-12f) return;
    nrm = nrm / twice_area;
    const Vec3 vhat = vrel / speed;
    float cos_t = dot(nrm, vhat);
    if (cos_t < 0.0f) nrm = -nrm, cos_t = -cos_t;
    // Keckeisen et al. 2004: drag against the motion, lift across it, both
    // growing with the projected area A cos(theta).
    const float q = 0.5f * rho * speed * speed * 0.5f * twice_area * cos_t;
    const Vec3 f = vhat * (-q * tri.drag) + (vhat * cos_t - nrm) * (q * tri.lift);
    for (int e = 0; e < 3; ++e) atomic_add(&F[tri.i[e]], f * (1.0f / 3.0f));
  });
  kernel("cloth_aero_apply", n, [=] ARSIM_DEVICE_LAMBDA(int i) {
    const Vec3 f = F[i];
    if (f.x == 0.0f && f.y == 0.0f && f.z == 0.0f) return;
    if (W[i] > 0.0f) V[i] = V[i] + f * (W[i] * h);
    F[i] = Vec3{0, 0, 0};
  });
}

void ParticleSolver::Impl::wake_test() {
  // Sleeping particles the scene now reaches into (the fused model moved or
  // grew under them) wake their object.
  if (!scene.present) return;
  const Vec3* X = x.data();
  const uint32_t* PH = phase.data();
  int* WAKE = object_wake.data();
  const scene::SceneSdf sdf = scene;
  const float r = params.radius;
  kernel("wake_test", n, [=] ARSIM_DEVICE_LAMBDA(int i) {
    const uint32_t ph = PH[i];
    if (!(ph & kPhaseAsleep) || (ph & kPhaseRetired)) return;
    float d;
    Vec3 nrm;
    if (sdf.query_within(X[i], 0.8f * r, d, nrm)) WAKE[phase_object(ph)] = 1;
  });
}

void ParticleSolver::Impl::update_sleep() {
  const int nobj = int(objects.size());
  if (nobj == 0) return;
  object_speed.fill_zero();
  const Vec3* V = v.data();
  const float* W = w.data();
  const uint32_t* PH = phase.data();
  int* SPEED = object_speed.data();
  bool any_awake = false;
  for (const auto& o : objects) any_awake = any_awake || !o.asleep;
  // With everything asleep there is nothing to measure: only wake flags
  // count; with sleeping switched off no speed can put anything to sleep.
  if (any_awake && params.sleep_speed > 0.0f)
    kernel("sleep_speeds", n, [=] ARSIM_DEVICE_LAMBDA(int i) {
      const uint32_t ph = PH[i];
      if ((ph & (kPhaseRetired | kPhaseAsleep)) || W[i] <= 0.0f) return;
      atomic_max_nonneg(&SPEED[phase_object(ph)], norm(V[i]));
    });
  std::vector<int> speed_bits = object_speed.download();
  std::vector<int> wake = object_wake.download();
  for (int o = 0; o < nobj; ++o) {
    ObjectInfo& obj = objects[std::size_t(o)];
    if (obj.removed) continue;
    if (obj.asleep) {
      if (wake[std::size_t(o)]) {
        obj.asleep = false;
        obj.still_frames = 0;
        asleep_dirty = true;
      }
      continue;
    }
    float speed;
    std::memcpy(&speed, &speed_bits[std::size_t(o)], sizeof speed);
    obj.still_frames = speed < params.sleep_speed ? obj.still_frames + 1 : 0;
    if (params.sleep_speed > 0.0f && obj.still_frames >= params.sleep_frames) {
      obj.asleep = true;
      asleep_dirty = true;
    }
  }
  object_wake.fill_zero();
  if (!asleep_dirty) return;
  asleep_dirty = false;
  std::vector<uint8_t> flags(static_cast<std::size_t>(nobj));
  for (int o = 0; o < nobj; ++o) flags[std::size_t(o)] = objects[std::size_t(o)].asleep ? 1 : 0;
  object_asleep.upload(flags);
  const uint8_t* A = object_asleep.data();
  uint32_t* PHW = phase.data();
  Vec3* VW = v.data();
  kernel("sleep_flags", n, [=] ARSIM_DEVICE_LAMBDA(int i) {
    const uint32_t ph = PHW[i];
    if (A[phase_object(ph)]) {
      PHW[i] = ph | kPhaseAsleep;
      VW[i] = Vec3{0, 0, 0};
    } else {
      PHW[i] = ph & ~kPhaseAsleep;
    }
  });
}

void ParticleSolver::Impl::step(float dt) {
  require(std::isfinite(dt) && dt > 0.0f && dt <= 1.0f, "step: dt must be in (0, 1] seconds");
  stats = StepStats{};
  stage_marks.clear();  // of a step that threw
  timeline.clear();
  const auto t0 = std::chrono::steady_clock::now();
  if (!emitters.empty()) stage("emit", [&] { emit(dt); });

  bool any_awake = false, fluid = false, cloth = false, rigid = false;
  int solids = 0;
  for (const auto& o : objects) {
    if (o.kind != ObjectKind::Fluid && !o.removed) ++solids;
    if (o.asleep || o.count == 0 || o.removed) continue;
    any_awake = true;
    fluid = fluid || o.kind == ObjectKind::Fluid;
    cloth = cloth || o.kind == ObjectKind::Cloth;
    rigid = rigid || o.kind == ObjectKind::Rigid;
  }
  bool any_fluid = false;
  for (const auto& o : objects) any_fluid = any_fluid || (o.kind == ObjectKind::Fluid && o.count > 0 && !o.removed);
  if (n > 0 && any_awake) {
    // Only the stages that what is present and awake calls for.
    const bool contacts = solids >= 2 || (solids >= 1 && any_fluid) || (cloth && cloth_self_collision);
    const bool grid = contacts || fluid;
    rigid_awake = rigid;
    contacts_on = contacts;
    const float h = dt / float(params.substeps);
    for (int s = 0; s < params.substeps; ++s) {
      if (rigid) stage("rigid_motion", [&] { rigid_motion(); });
      stage("predict", [&] { predict(h); });
      stage("grid", [&] { build_grid(grid, contacts && !bodies.empty()); });
      if (scene.present) stage("scene_stabilise", [&] {
          scene_contacts(true);
          if (rigid && any_ball()) rigid_ball_scene(true);
          if (rigid) shape_matching(true);
        });
      // Deep overlap (a spawn into another object) takes passes, each
      // followed by the bodies' match, until nothing moves; they run in the
      // frame's first substep only, and without overlap it is one pass.
      if (contacts && s == 0)
        stage("particle_stabilise", [&] {
          for (int pass = 0; pass < kMaxStabilisePasses; ++pass) {
            if (particle_contacts(true) == 0) break;
            if (rigid) shape_matching(true);
          }
        });
      for (int it = 0; it < params.iterations; ++it) {
        if (scene.present) stage("scene_contacts", [&] {
            scene_contacts(false, it);
            if (rigid && it == 0) rigid_scene_stick();
          });
        if (contacts) stage("particle_contacts", [&] {
            particle_contacts();
            if (bodies.size() > 1) rigid_pair_friction();
          });
        if (any_ball() && (fluid || cloth)) stage("ball_particle_contacts", [&] { ball_particle_contacts(); });
        if (fluid) stage("fluid_density", [&] { fluid_density(it == 0); });
        if (cloth) stage("cloth_constraints", [&] { cloth_constraints(); });
        if (rigid) stage("rigid_shape_matching", [&] { shape_matching(); });
        if (rigid && any_ball() && scene.present) stage("ball_scene_contacts", [&] { rigid_ball_scene(false); });
      }
      // The density push of the last iteration can leave fluid inside the
      // scene, and the velocity update would make that a velocity into it
      // that the next substep's contact turns back: without this pass the
      // fluid by the floor of a tank at rest keeps jittering.
      // Fluid only: bodies and cloth end each iteration on their own
      // constraints, which a last push would break.
      if (fluid && scene.present) stage("fluid_scene_contacts", [&] { scene_contacts(false, params.iterations, true); });
      // Cloth ends each iteration on its own constraints, which pull a sheet
      // draped over a body back into it by what the contacts had resolved:
      // one more pass of its contacts (the sheet's only: a body then ends on
      // its match, and a sheet is too light to move it) leaves the sheet
      // outside every body.
      if (cloth && !bodies.empty() && (contacts || any_ball())) stage("cloth_contacts", [&] {
          if (contacts) particle_contacts(false, true);
          if (any_ball()) ball_particle_contacts(true);
        });
      stage("velocity_update", [&] { velocity_update(h); });
      if (rigid) stage("rigid_velocity", [&] { rigid_velocity(h); });
      if (rigid && scene.present) stage("rigid_scene_friction", [&] { rigid_scene_sliding_friction(h); });
      if (fluid && scene.present && params.fluid.scene_friction > 0.0f)
        stage("fluid_scene_friction", [&] { fluid_scene_friction(h); });
      if (fluid && (params.fluid.viscosity > 0 || params.fluid.vorticity > 0 || params.fluid.cohesion > 0 ||
                    params.fluid.surface_tension > 0))
        stage("fluid_velocity", [&] { fluid_velocity_passes(h); });
      stage("write_back", [&] { write_back(); });
      if (cloth && params.air_density > 0.0f) stage("cloth_aerodynamics", [&] { cloth_aerodynamics(h); });
    }
  }
  for (const auto& o : objects)
    if (o.asleep) {
      stage("wake_test", [&] { wake_test(); });
      break;
    }
  stage("sleep", [&] { update_sleep(); });
  time += dt;

  if (n > 0 && any_awake) sorted_valid = true;
  stats.particles = n;
  for (const auto& o : objects) {
    if (o.removed) continue;
    ++stats.objects;
    if (o.asleep) ++stats.asleep_objects;
    else stats.awake_particles += o.count;
  }
  // Particles retire only while simulated: a sleeping scene keeps its count.
  if (n > 0 && any_awake) {
    const uint32_t* PH = phase.data();
    retired = transform_reduce(
        "count_retired", n, [=] ARSIM_DEVICE_LAMBDA(int i) -> int { return (PH[i] & kPhaseRetired) ? 1 : 0; }, 0,
        thrust::plus<int>());
  }
  stats.retired_particles = retired;
  read_stage_times();
  stats.total_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

// --- public interface ---------------------------------------------------------

ParticleSolver::ParticleSolver(const SolverParams& params, int capacity) : impl_(std::make_unique<Impl>()) {
  validate(params);
  require(capacity > 0 && capacity <= (1 << 26), "solver.capacity: 1 to 67108864 particles");
  impl_->params = params;
  impl_->capacity = capacity;
  impl_->allocate();
  impl_->compute_lattice_sum();
}

ParticleSolver::~ParticleSolver() = default;

void ParticleSolver::set_params(const SolverParams& params) {
  validate(params);
  require(params.radius == impl_->params.radius || impl_->n == 0,
          "solver.radius: cannot change once particles exist (every object is built at one radius)");
  require(params.fluid.rest_distance_ratio == impl_->params.fluid.rest_distance_ratio || impl_->n == 0,
          "fluid.rest_distance_ratio: cannot change once particles exist");
  impl_->params = params;
  impl_->compute_lattice_sum();
}
const SolverParams& ParticleSolver::params() const { return impl_->params; }
void ParticleSolver::set_scene(const scene::SceneSdf& s) { impl_->scene = s; }

int ParticleSolver::add_rigid(const RigidDesc& d) {
  Impl& s = *impl_;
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

// The cloth's constraints on the device, coloured (no two of a colour share
// a particle) and the tethers grouped by pin (one launch each: no particle
// twice), from the host's lists.
void ParticleSolver::Impl::upload_cloth_constraints() {
  stretch_colours = colour_constraints(stretch_host, n, [](const DistanceConstraint& c) {
    return std::array<int, 2>{c.i, c.j};
  });
  bend_colours = colour_constraints(bend_host, n, [](const BendConstraint& c) {
    return std::array<int, 4>{c.i[0], c.i[1], c.i[2], c.i[3]};
  });
  if (stretch_host.empty()) stretch_colours.clear();
  if (bend_host.empty()) bend_colours.clear();
  std::stable_sort(tether_host.begin(), tether_host.end(), [](const Tether& a, const Tether& b) { return a.pin < b.pin; });
  tether_groups.clear();
  for (std::size_t e = 0; e < tether_host.size(); ++e)
    if (e == 0 || tether_host[e].pin != tether_host[e - 1].pin) tether_groups.push_back(int(e));
  if (!tether_host.empty()) tether_groups.push_back(int(tether_host.size()));
  tethers.upload(tether_host);
  stretch.upload(stretch_host);
  bend.upload(bend_host);
  aero.upload(aero_host);
  cloth_self_collision = false;
  for (std::size_t o = 0; o < objects.size(); ++o)
    cloth_self_collision = cloth_self_collision || (object_self_collide[o] && !objects[o].removed);
}

void ParticleSolver::Impl::compact(const std::vector<char>& drop) {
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
  const uint32_t* PH = phase.data();
  retired = n == 0 ? 0
                   : transform_reduce(
                         "count_retired", n,
                         [=] ARSIM_DEVICE_LAMBDA(int i) -> int { return (PH[i] & kPhaseRetired) ? 1 : 0; }, 0,
                         thrust::plus<int>());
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

void ParticleSolver::step(float dt) { impl_->step(dt); }
int ParticleSolver::particle_count() const { return impl_->n; }
int ParticleSolver::capacity() const { return impl_->capacity; }
double ParticleSolver::time() const { return impl_->time; }
const std::vector<ObjectInfo>& ParticleSolver::objects() const { return impl_->objects; }
const StepStats& ParticleSolver::last_stats() const { return impl_->stats; }
float ParticleSolver::fluid_spacing() const { return impl_->fluid_spacing(); }
float ParticleSolver::kernel_radius() const { return impl_->h_kernel(); }

ParticleSnapshot ParticleSolver::snapshot() const {
  const Impl& s = *impl_;
  ParticleSnapshot out;
  const std::size_t n = std::size_t(s.n);
  out.positions.resize(n), out.velocities.resize(n), out.phases.resize(n), out.inverse_masses.resize(n);
  if (n == 0) return out;
  backend::copy_to_host(out.positions.data(), s.x.data(), n * sizeof(Vec3));
  backend::copy_to_host(out.velocities.data(), s.v.data(), n * sizeof(Vec3));
  backend::copy_to_host(out.phases.data(), s.phase.data(), n * sizeof(uint32_t));
  backend::copy_to_host(out.inverse_masses.data(), s.w.data(), n * sizeof(float));
  return out;
}

Rigid3 ParticleSolver::rigid_pose(int object) const {
  const Impl& s = *impl_;
  require(object >= 0 && object < int(s.objects.size()) && s.object_body[std::size_t(object)] >= 0,
          "rigid_pose: object " + std::to_string(object) + " is not a rigid body");
  const int b = s.object_body[std::size_t(object)];
  RigidBody body;
  backend::copy_to_host(&body, s.d_bodies.data() + b, sizeof body);
  const Mat3 R = quat_to_mat(body.rotation);
  return Rigid3{R, body.center - R * s.body_com_local[std::size_t(b)]};
}

void ParticleSolver::positions_and_phases(std::vector<Vec3>& positions, std::vector<uint32_t>& phases) const {
  const Impl& s = *impl_;
  const std::size_t n = std::size_t(s.n);
  positions.resize(n);
  phases.resize(n);
  if (n == 0) return;
  backend::copy_to_host(positions.data(), s.x.data(), n * sizeof(Vec3));
  backend::copy_to_host(phases.data(), s.phase.data(), n * sizeof(uint32_t));
}

std::vector<std::pair<int, Rigid3>> ParticleSolver::rigid_poses() const {
  const Impl& s = *impl_;
  std::vector<std::pair<int, Rigid3>> out;
  if (s.bodies.empty()) return out;
  std::vector<RigidBody> bodies(s.bodies.size());
  backend::copy_to_host(bodies.data(), s.d_bodies.data(), bodies.size() * sizeof(RigidBody));
  for (std::size_t obj = 0; obj < s.objects.size(); ++obj) {
    const int b = s.object_body[obj];
    if (b < 0) continue;
    const Mat3 R = quat_to_mat(bodies[std::size_t(b)].rotation);
    out.emplace_back(int(obj), Rigid3{R, bodies[std::size_t(b)].center - R * s.body_com_local[std::size_t(b)]});
  }
  return out;
}

std::vector<float> ParticleSolver::fluid_density_ratios() const {
  const Impl& s = *impl_;
  // density[] is in grid order; map it back to particle order.
  std::vector<float> sorted(std::size_t(s.n)), out(std::size_t(s.n), 0.0f);
  std::vector<int> order(std::size_t(s.n));
  std::vector<uint32_t> phase(std::size_t(s.n));
  if (s.n == 0 || !s.sorted_valid) return out;  // particles came or went since the last step
  backend::copy_to_host(sorted.data(), s.density.data(), sizeof(float) * std::size_t(s.n));
  backend::copy_to_host(order.data(), s.order.data(), sizeof(int) * std::size_t(s.n));
  backend::copy_to_host(phase.data(), s.sphase.data(), sizeof(uint32_t) * std::size_t(s.n));
  for (int k = 0; k < s.n; ++k)
    if (phase[std::size_t(k)] & kPhaseFluid) out[std::size_t(order[std::size_t(k)])] = sorted[std::size_t(k)];
  return out;
}

double ParticleSolver::energy() const {
  const Impl& s = *impl_;
  const Vec3* X = s.x.data();
  const Vec3* V = s.v.data();
  const float* W = s.w.data();
  const uint32_t* PH = s.phase.data();
  const Vec3 g = s.params.gravity;
  return transform_reduce(
      "energy", s.n,
      [=] ARSIM_DEVICE_LAMBDA(int i) -> double {
        if (W[i] <= 0.0f || (PH[i] & kPhaseRetired)) return 0.0;
        const double m = 1.0 / double(W[i]);
        return m * (0.5 * double(dot(V[i], V[i])) - double(dot(g, X[i])));
      },
      0.0, thrust::plus<double>());
}

}  // namespace arsim::solver
