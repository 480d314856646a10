// The unified particle solver's public interface and the step's schedule:
// which stages run, in which order, for the objects present. The stages
// themselves live in the stage_*.cu files, object creation in objects.cu.
#include "solver/solver_impl.h"

namespace arsim::solver {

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

// Which stages the step runs: only those that what is present and awake
// calls for, so a scene without fluid does no fluid work.
StepPlan ParticleSolver::Impl::plan_step() const {
  StepPlan plan;
  bool any_awake = false;
  int solids = 0;
  for (const auto& o : objects) {
    if (o.kind != ObjectKind::Fluid && !o.removed) ++solids;
    if (o.asleep || o.count == 0 || o.removed) continue;
    any_awake = true;
    plan.fluid = plan.fluid || o.kind == ObjectKind::Fluid;
    plan.cloth = plan.cloth || o.kind == ObjectKind::Cloth;
    plan.rigid = plan.rigid || o.kind == ObjectKind::Rigid;
  }
  bool any_fluid = false;
  plan.bodies_only = true;
  for (const auto& o : objects) {
    if (o.count == 0 || o.removed) continue;
    any_fluid = any_fluid || o.kind == ObjectKind::Fluid;
    plan.bodies_only = plan.bodies_only && o.kind == ObjectKind::Rigid;
  }
  plan.simulate = n > 0 && any_awake;
  plan.contacts = solids >= 2 || (solids >= 1 && any_fluid) || (plan.cloth && cloth_self_collision);
  plan.grid = plan.contacts || plan.fluid;
  for (const auto& o : objects) plan.wake_test = plan.wake_test || (o.asleep && !o.removed);
  return plan;
}

// A frame: emission on the host, then the launches of the stages that what
// is present and awake calls for (frame), captured once and replayed while
// nothing that shapes them changes. Nothing here waits for the device: what
// the host learns of the frame (sleep, retired particles, stage times) is
// taken in by settle() before the next step or the next read of the state.
void ParticleSolver::Impl::step(float dt) {
  require(std::isfinite(dt) && dt > 0.0f && dt <= 1.0f, "step: dt must be in (0, 1] seconds");
  settle();
  stats = StepStats{};
  stage_marks.clear();  // of a step that threw
  timeline.clear();
  launches = 0;
  items = 0;
  const auto t0 = std::chrono::steady_clock::now();
  if (!emitters.empty()) stage("emit", [&] { emit(dt); });
  const int host_launches_before = launches;

  const StepPlan plan = plan_step();
  const FrameKey key{version, n, dt, plan};
  bool replay = !stage_timers && key == last_key && !(key == uncapturable_key);
  std::vector<StageStat> host_stages = stats.stages;  // emission's
  if (replay && frame_graph.empty()) {
    stats.stages.clear();
    try {
      frame_graph.capture([&] { frame(plan, dt); });
      graph_stages = stats.stages;
    } catch (const std::exception&) {
      // A frame the device cannot hold as a graph still runs, launch by
      // launch, and is not offered again while its shape stays. The capture
      // ran only host code: what it swapped are the substep's working
      // copies, which every substep rebuilds.
      frame_graph.clear();
      uncapturable_key = key;
      replay = false;
      stats.stages = host_stages;
      launches = host_launches_before;
    }
  }
  if (replay) {
    host_stages.insert(host_stages.end(), graph_stages.begin(), graph_stages.end());
    stats.stages = std::move(host_stages);
    frame_graph.launch();
    stats.host_launches = host_launches_before + 1;
    stats.replayed = true;
  } else {
    // The first frame of a new shape runs launch by launch: its buffers take
    // their sizes, and a capture may not resize them.
    frame_graph.clear();
    frame(plan, dt);
    stats.host_launches = launches;
  }
  last_key = key;
  stats.timed = stage_timers;
  // After the frame: what the host learns of it, queued behind its launches.
  const std::size_t objects_bytes = sizeof(int) * objects.size();
  report.queue(0, retired_count.data(), sizeof(int));
  report.queue(sizeof(int), object_speed.data(), objects_bytes);
  report.queue(sizeof(int) + objects_bytes, object_wake.data(), objects_bytes);
  report.finish();
  object_wake.fill_zero();  // for the next frame's contacts and wake test, after the copy
  stats.host_launches += 4;
  report_simulated = plan.simulate;
  time += dt;

  if (plan.simulate) sorted_valid = true;
  stats.particles = n;
  stats.total_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

// The launches of a frame. Host code here runs once when the frame is
// captured, not at its replays: it decides what to launch from what the
// plan and the host's state say, and never reads the device.
void ParticleSolver::Impl::frame(const StepPlan& plan, float dt) {
  if (plan.simulate) {
    rigid_awake = plan.rigid;
    contacts_on = plan.contacts;
    const float h = dt / float(params.substeps);
    // Friction between bodies, in their match's launch where nothing runs
    // between the contacts and the match.
    const bool pair_friction = plan.contacts && bodies.size() > 1;
    const bool pair_friction_in_match = pair_friction && plan.rigid && !plan.fluid && !plan.cloth;
    for (int s = 0; s < params.substeps; ++s) {
      if (plan.rigid) stage("rigid_motion", [&] { rigid_motion(); });
      stage("predict", [&] { predict(h, plan.grid); });
      stage("grid", [&] { build_grid(plan.grid, plan.contacts && !bodies.empty()); });
      if (scene.present) stage("scene_stabilise", [&] {
          scene_contacts(true);
          if (plan.rigid && any_ball()) rigid_ball_scene(true);
          if (plan.rigid) shape_matching(true);
        });
      // Deep overlap (a spawn into another object) takes passes, each
      // followed by the bodies' match, until nothing moves; they run in the
      // frame's first substep only, and without overlap it is one pass. The
      // device decides when to stop (a loop on moved_count).
      if (plan.contacts && s == 0)
        stage("particle_stabilise", [&] {
          backend::LaunchGraph::loop(kMaxStabilisePasses, moved_count.data(), [&] {
            particle_contacts(true);
            if (plan.rigid) shape_matching(true, moved_count.data());
          });
        });
      for (int it = 0; it < params.iterations; ++it) {
        if (scene.present) stage("scene_contacts", [&] {
            scene_contacts(false, it);
            if (plan.rigid && it == 0) rigid_scene_stick();
          });
        if (plan.contacts) stage("particle_contacts", [&] {
            particle_contacts();
            if (pair_friction && !pair_friction_in_match) rigid_pair_friction();
          });
        if (any_ball() && (plan.fluid || plan.cloth)) stage("ball_particle_contacts", [&] { ball_particle_contacts(); });
        if (plan.fluid) stage("fluid_density", [&] { fluid_density(it == 0); });
        if (plan.cloth) stage("cloth_constraints", [&] { cloth_constraints(); });
        if (plan.rigid) stage("rigid_shape_matching", [&] { shape_matching(false, nullptr, pair_friction_in_match); });
        if (plan.rigid && any_ball() && scene.present) stage("ball_scene_contacts", [&] { rigid_ball_scene(false); });
      }
      // The density push of the last iteration can leave fluid inside the
      // scene, and the velocity update would make that a velocity into it
      // that the next substep's contact turns back: without this pass the
      // fluid by the floor of a tank at rest keeps jittering.
      // Fluid only: bodies and cloth end each iteration on their own
      // constraints, which a last push would break.
      if (plan.fluid && scene.present) stage("fluid_scene_contacts", [&] { scene_contacts(false, params.iterations, true); });
      // Cloth ends each iteration on its own constraints, which pull a sheet
      // draped over a body back into it by what the contacts had resolved:
      // one more pass of its contacts (the sheet's only: a body then ends on
      // its match, and a sheet is too light to move it) leaves the sheet
      // outside every body.
      if (plan.cloth && !bodies.empty() && (plan.contacts || any_ball())) stage("cloth_contacts", [&] {
          if (plan.contacts) particle_contacts(false, true);
          if (any_ball()) ball_particle_contacts(true);
        });
      // The fluid's friction against the scene is part of the velocity update.
      // Where every particle is a body's, the bodies' launch ends their substep.
      const bool fluid_friction = plan.fluid && scene.present && params.fluid.scene_friction > 0.0f;
      const bool bodies_end_substep = plan.rigid && plan.bodies_only;
      if (!bodies_end_substep) stage("velocity_update", [&] { velocity_update(h, fluid_friction); });
      if (plan.rigid) stage("rigid_velocity", [&] { rigid_velocity(h, scene.present, bodies_end_substep); });
      if (plan.fluid && (params.fluid.viscosity > 0 || params.fluid.vorticity > 0 || params.fluid.cohesion > 0 ||
                    params.fluid.surface_tension > 0))
        stage("fluid_velocity", [&] { fluid_velocity_passes(h); });
      if (!bodies_end_substep) stage("write_back", [&] { write_back(); });
      if (plan.cloth && params.air_density > 0.0f) stage("cloth_aerodynamics", [&] { cloth_aerodynamics(h); });
    }
  }
  if (plan.wake_test) stage("wake_test", [&] { wake_test(); });
  stage("sleep", [&] {
    measure_sleep();
    // Particles retire only while simulated: a sleeping scene keeps its count.
    if (plan.simulate) count_retired();
  });
}

// Takes in what the host learns of the last frame: stage times (when timed),
// the retired count, and the sleep decisions, whose changes (phases of the
// particles of objects that fell asleep or woke) are launched here, before
// the next frame, as they were at the end of the frame before.
void ParticleSolver::Impl::settle() {
  if (!report.pending()) return;
  const unsigned char* host = report.wait();
  if (!stage_marks.empty()) {
    timeline.wait();
    for (const StageMarks& m : stage_marks) stats.stages[m.stage].ms += timeline.ms(m.begin, m.end);
    stage_marks.clear();
    timeline.clear();
  }
  if (report_simulated) std::memcpy(&retired, host, sizeof retired);
  const std::size_t count = objects.size();
  std::vector<int> speed_bits(count), wake(count);
  std::memcpy(speed_bits.data(), host + sizeof(int), sizeof(int) * count);
  std::memcpy(wake.data(), host + sizeof(int) * (1 + count), sizeof(int) * count);
  apply_sleep(speed_bits.data(), wake.data());
  stats.objects = stats.asleep_objects = stats.awake_particles = 0;
  for (const auto& o : objects) {
    if (o.removed) continue;
    ++stats.objects;
    if (o.asleep) ++stats.asleep_objects;
    else stats.awake_particles += o.count;
  }
  stats.retired_particles = retired;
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
  impl_->settle();
  impl_->changed();
  const bool stretch_passes_changed = params.cloth_stretch_passes != impl_->params.cloth_stretch_passes;
  impl_->params = params;
  impl_->compute_lattice_sum();
  if (stretch_passes_changed) impl_->build_cloth_phases();
}
const SolverParams& ParticleSolver::params() const { return impl_->params; }
void ParticleSolver::set_scene(const scene::SceneSdf& s) {
  impl_->settle();
  // The same view again (a fused volume updated in place) keeps the
  // captured frame: its launches read the grid where it is.
  if (std::memcmp(&impl_->scene, &s, sizeof s) != 0) impl_->changed();
  impl_->scene = s;
}
void ParticleSolver::set_stage_timers(bool on) {
  impl_->settle();
  impl_->stage_timers = on;
}

void ParticleSolver::step(float dt) { impl_->step(dt); }
int ParticleSolver::particle_count() const { return impl_->n; }
int ParticleSolver::capacity() const { return impl_->capacity; }
double ParticleSolver::time() const { return impl_->time; }
const std::vector<ObjectInfo>& ParticleSolver::objects() const {
  impl_->settle();
  return impl_->objects;
}
const StepStats& ParticleSolver::last_stats() const {
  impl_->settle();
  return impl_->stats;
}
float ParticleSolver::fluid_spacing() const { return impl_->fluid_spacing(); }
float ParticleSolver::kernel_radius() const { return impl_->h_kernel(); }

ParticleSnapshot ParticleSolver::snapshot() const {
  impl_->settle();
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
  impl_->settle();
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
  impl_->settle();
  const Impl& s = *impl_;
  const std::size_t n = std::size_t(s.n);
  positions.resize(n);
  phases.resize(n);
  if (n == 0) return;
  backend::copy_to_host(positions.data(), s.x.data(), n * sizeof(Vec3));
  backend::copy_to_host(phases.data(), s.phase.data(), n * sizeof(uint32_t));
}

std::vector<std::pair<int, Rigid3>> ParticleSolver::rigid_poses() const {
  impl_->settle();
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
  impl_->settle();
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
  impl_->settle();
  const ParticlesView particles = impl_->particles_view();
  const Vec3 g = impl_->params.gravity;
  return transform_reduce(
      "energy", impl_->n,
      [=] ARSIM_DEVICE_LAMBDA(int i) -> double {
        if (particles.inverse_mass[i] <= 0.0f || (particles.phase[i] & kPhaseRetired)) return 0.0;
        const double m = 1.0 / double(particles.inverse_mass[i]);
        const Vec3 v = particles.velocity[i];
        return m * (0.5 * double(dot(v, v)) - double(dot(g, particles.position[i])));
      },
      0.0, thrust::plus<double>());
}

}  // namespace arsim::solver
