#pragma once
// The unified particle solver (Macklin, Mueller, Chentanez and Kim 2014):
// rigid bodies, cloth and fluid as particles of one radius in one system,
// colliding with each other and with the fused real scene. Host interface in
// the manner of NVIDIA FleX: describe objects, set parameters, call step(),
// read particles back. Kernels run on whichever backend the build selects.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/math.h"
#include "scene/scene_sdf.h"
#include "solver/pbd.h"
#include "solver/shapes.h"
#include "solver/types.h"

namespace arsim::solver {

// A rigid body: particle centres in the body frame (a voxelised shape), placed
// at pose, moving with velocity and angular_velocity (world frame, rad/s).
struct RigidDesc {
  std::string name;
  std::vector<Vec3> local_points;
  Rigid3 pose = rigid_identity();
  Vec3 velocity{0, 0, 0};
  Vec3 angular_velocity{0, 0, 0};
  Material material;
  float stiffness = 1.0f;  // shape-matching stiffness in (0, 1]; 1 is rigid
  // > 0: the body meets the real scene as a ball of this radius about its
  // centre of mass, not as its particles (a lattice sphere is a polyhedron
  // that lands on a facet and cannot roll). Contacts with other objects stay
  // between particles. 0: its particles collide with the scene.
  float collision_radius = 0.0f;
  TriangleSurface surface;  // its outside in the same body frame, for drawing (may be empty)
};

// A rectangular cloth sheet of nu x nv particles spanning origin + s*edge_u +
// t*edge_v (s, t in [0, 1]). material.density is the areal density (kg/m^2).
struct ClothDesc {
  std::string name;
  Vec3 origin{0, 0, 0}, edge_u{1, 0, 0}, edge_v{0, 0, 1};
  int nu = 20, nv = 20;
  std::vector<int> pinned;  // particle indices i + nu * j that stay where they are
  Vec3 velocity{0, 0, 0};
  Material material{0.6f, 0.5f, 0.2f};
  float stretch_stiffness = 1.0f;
  float bend_stiffness = 0.1f;
  float drag = 1.0f;  // aerodynamic drag coefficient (Keckeisen et al. 2004)
  float lift = 0.5f;  // aerodynamic lift coefficient
  bool self_collision = true;
};

// A block of fluid (particle centres, typically on the fluid lattice).
struct FluidDesc {
  std::string name;
  std::vector<Vec3> positions;
  Vec3 velocity{0, 0, 0};
  Material material{0.0f, 0.0f, 1000.0f};
};

// A nozzle that pours fluid: discs of particles leave `position` along
// `direction` at `speed` from time start_s (seconds of simulation after the
// emitter is added) until stop_s or until max_particles have left it.
struct EmitterDesc {
  std::string name;
  Vec3 position{0, 0, 0};
  Vec3 direction{0, -1, 0};
  float speed = 1.0f;
  float nozzle_radius_m = 0.02f;
  int max_particles = 10000;
  float start_s = 0.0f, stop_s = 1e30f;
  Material material{0.0f, 0.0f, 1000.0f};
};

struct ObjectInfo {
  std::string name;
  ObjectKind kind;
  // Its particles (an emitter's keep coming: see ranges). Indices move when
  // other objects' particles leave (remove()); the object's id does not.
  int first = 0, count = 0;
  std::vector<std::pair<int, int>> ranges;  // [first, first + count) runs of its particles
  bool asleep = false;
  bool removed = false;  // by remove(): it has no particles left, an emitter stops
  int still_frames = 0;
};

struct StageStat {
  std::string name;
  double ms = 0.0;    // on the device, when timed (set_stage_timers), else 0
  int launches = 0;   // kernels and fills it runs (in a replayed frame, as nodes of its graph)
  long long items = 0;  // elements (particles, constraints, bodies, table cells) the launches processed
};

struct StepStats {
  std::vector<StageStat> stages;  // in order of first use this step
  int particles = 0;              // allocated (active) particles
  int awake_particles = 0;
  int retired_particles = 0;  // left the bounds, no longer simulated
  int objects = 0, asleep_objects = 0;
  // What the host issued: kernel launches and fills, the copies of what it
  // learns of the frame, or, where the frame replayed the one captured
  // before it, one graph launch in place of all the stages' launches.
  int host_launches = 0;
  bool replayed = false;  // the frame was a replay of a captured one
  bool timed = false;     // the stages' ms were measured (set_stage_timers)
  double total_ms = 0.0;  // the host's time in step()
  const StageStat* find(const std::string& name) const;
  int launches(const std::string& name) const;
  int total_launches() const;  // the kernels and fills the frame ran, replayed or not
  long long total_items() const;
};

// Particles in a row (particle order) of one label: the object id, its kind
// flag and kPhaseRetired if they left the bounds (no other phase flag).
struct ParticleRun {
  uint32_t label = 0;
  int count = 0;
};

// Host copy of the particle state, in particle order.
struct ParticleSnapshot {
  std::vector<Vec3> positions, velocities;
  std::vector<uint32_t> phases;  // object id and kind flags (types.h)
  std::vector<float> inverse_masses;
};

class ParticleSolver {
 public:
  // capacity: the most particles the solver will ever hold.
  ParticleSolver(const SolverParams& params, int capacity);
  ~ParticleSolver();
  ParticleSolver(const ParticleSolver&) = delete;
  ParticleSolver& operator=(const ParticleSolver&) = delete;

  // Refuses invalid parameters with a message naming the field.
  void set_params(const SolverParams& params);
  const SolverParams& params() const;
  // The real scene to collide with (its storage must outlive the solver's use).
  void set_scene(const scene::SceneSdf& scene);

  // Each returns the new object's id. They throw std::invalid_argument naming
  // the offending field (negative mass, NaN positions, counts beyond
  // capacity...) and leave the solver unchanged.
  int add_rigid(const RigidDesc& desc);
  int add_cloth(const ClothDesc& desc);
  int add_fluid(const FluidDesc& desc);
  int add_emitter(const EmitterDesc& desc);

  // Takes an object out of the simulation: its particles leave the state
  // (the ones after them move down, so other objects' particle indices change
  // and their ObjectInfo says where they are now; ids stay), and an emitter
  // pours no more. Fluid that left the bounds keeps its slots until an add or
  // an emitter needs the room. Throws std::invalid_argument for an unknown or
  // already removed id.
  void remove(int object);

  // Advances the simulation by dt seconds (substeps x iterations as set).
  // Returns once the frame is launched, without waiting for the device; the
  // calls that read the state (objects, last_stats, snapshot ...) wait for
  // it. A frame shaped like the one before it (the same objects awake, the
  // same parameters, scene and dt) replays that one's captured launches.
  void step(float dt);
  // Stage timers (off by default): each stage's time on the device in
  // last_stats(). A timed frame runs its launches one by one, never a replay.
  void set_stage_timers(bool on);

  int particle_count() const;
  int capacity() const;
  double time() const;
  const std::vector<ObjectInfo>& objects() const;
  const StepStats& last_stats() const;
  ParticleSnapshot snapshot() const;
  // Rigid body transform (body frame to world) of an object made by add_rigid.
  Rigid3 rigid_pose(int object) const;
  // What the stream sends every frame, in one copy each: the positions and
  // phases (into buffers the caller keeps, resized to particle_count()), and
  // every rigid body's transform by object id.
  void positions_and_phases(std::vector<Vec3>& positions, std::vector<uint32_t>& phases) const;
  std::vector<std::pair<int, Rigid3>> rigid_poses() const;
  // What the stream sends of the particles, read on the device so that only
  // it crosses to the host: the bounds of the particles that have not
  // retired (false: none), their positions as 16-bit steps over the box
  // from lo with scale steps per metre (core/fixed16.h; 3 per particle,
  // 6 bytes against 16 for positions and phases), and the runs of one label.
  bool live_bounds(Vec3& lo, Vec3& hi) const;
  void quantised_positions(Vec3 lo, Vec3 scale, std::vector<uint16_t>& steps) const;
  std::vector<ParticleRun> particle_runs() const;
  // Fluid density of each particle at the last step, divided by the rest
  // density (0 for non-fluid particles, and for all until the next step once
  // particles have been added or removed).
  std::vector<float> fluid_density_ratios() const;
  // Kinetic + gravitational potential energy of everything that moves (J).
  double energy() const;
  // Fluid lattice spacing and kernel radius implied by the parameters.
  float fluid_spacing() const;
  float kernel_radius() const;

  // Opaque; public only because nvcc refuses device lambdas in the member
  // functions of a private nested class.
  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

// Validation of solver parameters on their own (used by set_params).
void validate(const SolverParams& params);
void validate(const Material& material, const std::string& where);

}  // namespace arsim::solver
