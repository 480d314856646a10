#include "solver/validate/solver_cases.h"

#include <algorithm>
#include <cmath>
#include <memory>
#include <optional>
#include <sstream>
#include <stdexcept>

#include "scene/sdf_grid.h"
#include "solver/shapes.h"
#include "solver/solver.h"
#include "solver/validate/fused_scenes.h"
#include "synthetic/room.h"

namespace arsim::validate {

using namespace arsim::solver;

namespace {

constexpr double kG = 9.81;
constexpr float kFrame = 1.0f / 60.0f;

struct SceneBox {
  synthetic::Shape shape;
  Vec3 center, half;
};

synthetic::SceneDesc scene_of(const std::vector<SceneBox>& boxes) {
  synthetic::SceneBuilder b;
  const int m = b.material(Vec3{0.5f, 0.5f, 0.5f});
  b.begin_group();
  for (const auto& s : boxes) b.add(s.shape, s.center, s.half, m);
  b.end_group(false);
  return b.scene();
}

// A solver with (optionally) a scene of boxes baked into an SDF grid; the
// boxes' exact description stays for measuring penetration against.
struct World {
  std::optional<synthetic::SceneDesc> scene;
  std::unique_ptr<scene::SdfGrid> grid;
  std::unique_ptr<ParticleSolver> solver;
};

// The scene's exact distance field over [lo, hi], truncated at 3 voxels.
std::unique_ptr<scene::SdfGrid> bake(const synthetic::SceneDesc& scene, Vec3 lo, Vec3 hi, float voxel) {
  const Vec3 ext = hi - lo;
  const Int3 dims{int(std::ceil(ext.x / voxel)), int(std::ceil(ext.y / voxel)), int(std::ceil(ext.z / voxel))};
  return std::make_unique<scene::SdfGrid>(scene, dims, voxel, lo, 3.0f * voxel);
}

World make_world(const SolverParams& p, int capacity, const std::vector<SceneBox>& boxes = {}, Vec3 lo = {},
                 Vec3 hi = {}, float voxel = 0.01f) {
  World w;
  w.solver = std::make_unique<ParticleSolver>(p, capacity);
  if (!boxes.empty()) {
    w.scene = scene_of(boxes);
    w.grid = bake(*w.scene, lo, hi, voxel);
    w.solver->set_scene(w.grid->view());
  }
  return w;
}

SceneBox floor_box() { return SceneBox{synthetic::Shape::Box, Vec3{0, -0.5f, 0}, Vec3{5, 0.5f, 5}}; }

Rigid3 at(Vec3 t) { return Rigid3{mat3_identity(), t}; }

Vec3 momentum(const ParticleSnapshot& s) {
  Vec3 p{0, 0, 0};
  for (std::size_t i = 0; i < s.positions.size(); ++i)
    if (s.inverse_masses[i] > 0) p += s.velocities[i] * (1.0f / s.inverse_masses[i]);
  return p;
}

bool all_finite(const ParticleSnapshot& s) {
  for (std::size_t i = 0; i < s.positions.size(); ++i)
    if (!is_finite(s.positions[i]) || !is_finite(s.velocities[i])) return false;
  return true;
}

std::string fmt(double v, int digits = 3) {
  std::ostringstream o;
  o.precision(digits);
  o << v;
  return o.str();
}

// --- validation cases ---------------------------------------------------------

CaseResult free_fall() {
  SolverParams p;
  p.sleep_speed = 0.0f;
  World w = make_world(p, 64);
  RigidDesc d;
  d.name = "ball";
  d.local_points = box_points(Vec3{0.02f, 0.02f, 0.02f}, 2 * p.radius);
  d.pose = at(Vec3{0, 1, 0});
  const int obj = w.solver->add_rigid(d);
  const double h = kFrame / p.substeps;
  double worst_discrete = 0, worst_continuous = 0, t_end = 0;
  for (int f = 1; f <= 30; ++f) {
    w.solver->step(kFrame);
    const double t = f * kFrame, n = f * p.substeps;
    const double y = w.solver->rigid_pose(obj).t.y;
    // Symplectic Euler's exact discrete answer, and the continuous one.
    const double y_discrete = 1.0 - kG * h * h * n * (n + 1) / 2;
    const double y_exact = 1.0 - 0.5 * kG * t * t;
    worst_discrete = std::max(worst_discrete, std::fabs(y - y_discrete));
    worst_continuous = std::max(worst_continuous, std::fabs(y - y_exact));
    t_end = t;
  }
  CaseResult r{"free_fall", {}, "a body dropped for 0.5 s, no scene"};
  r.metrics.push_back({"deviation from the integrator's exact discrete trajectory", worst_discrete, 1e-4, true, "m"});
  // First-order integrator: |error| = g h t / 2.
  r.metrics.push_back({"deviation from y0 - g t^2 / 2", worst_continuous, 1.01 * kG * h * t_end / 2 + 1e-5, true, "m"});
  return r;
}

CaseResult two_body_momentum() {
  SolverParams p;
  p.gravity = Vec3{0, 0, 0};
  p.sleep_speed = 0.0f;
  World w = make_world(p, 256);
  RigidDesc a, b;
  a.name = "a";
  a.local_points = box_points(Vec3{0.04f, 0.04f, 0.04f}, 2 * p.radius);
  a.pose = at(Vec3{-0.2f, 0, 0});
  a.velocity = Vec3{1.0f, 0, 0};
  a.material.density = 800;
  b.name = "b";
  b.local_points = box_points(Vec3{0.03f, 0.03f, 0.03f}, 2 * p.radius);
  b.pose = at(Vec3{0.1f, 0.025f, 0.01f});  // off centre: the collision also spins them
  b.material.density = 300;
  w.solver->add_rigid(a);
  const int ob = w.solver->add_rigid(b);
  const Vec3 p0 = momentum(w.solver->snapshot());
  for (int f = 0; f < 40; ++f) w.solver->step(kFrame);
  const ParticleSnapshot s = w.solver->snapshot();
  const Vec3 p1 = momentum(s);
  Vec3 vb{0, 0, 0};
  int nb = 0;
  for (std::size_t i = 0; i < s.phases.size(); ++i)
    if (int(phase_object(s.phases[i])) == ob) vb += s.velocities[i], ++nb;
  vb = vb / float(nb);
  CaseResult r{"two_body_momentum", {}, "two boxes of different size and density collide off centre, no gravity"};
  r.metrics.push_back({"relative change of total momentum", norm(p1 - p0) / norm(p0), 1e-4, true, ""});
  r.metrics.push_back({"speed the struck body gained", norm(vb), 0.3, false, "m/s"});
  return r;
}

// A box released at rest on one edge, tilted 0.3 rad, its centre of mass 2 cm
// beside the edge: gravity's torque must tip it back onto its face. (Before
// the shape match's rotation step was Newton's, it balanced on the edge.)
CaseResult box_on_edge() {
  SolverParams p;
  World w = make_world(p, 128, {floor_box()}, Vec3{-0.3f, -0.1f, -0.3f}, Vec3{0.3f, 0.3f, 0.3f});
  RigidDesc d;
  d.name = "box";
  d.local_points = box_points(Vec3{0.04f, 0.04f, 0.04f}, 2 * p.radius);
  const float t = 0.3f, c = std::cos(t), s = std::sin(t);
  // The lowest particle centres (local x = y = -3 cm) one radius above the floor.
  d.pose = Rigid3{Mat3{{c, -s, 0, s, c, 0, 0, 0, 1}}, Vec3{0, p.radius + 0.03f * (c + s), 0}};
  const int obj = w.solver->add_rigid(d);
  for (int f = 0; f < 60; ++f) w.solver->step(kFrame);
  const Rigid3 pose = w.solver->rigid_pose(obj);
  double upright = 0;
  for (int col = 0; col < 3; ++col) upright = std::max(upright, double(std::fabs(pose.R.m[3 + col])));
  CaseResult r{"box_on_edge", {}, "a box released at rest on one edge, tilted 0.3 rad, 1 s"};
  r.metrics.push_back({"tilt of its faces from level after 1 s", std::acos(std::min(upright, 1.0)) * 180.0 / M_PI,
                       1.0, true, "deg"});
  r.metrics.push_back({"height of its centre above lying flat", std::fabs(pose.t.y - 0.04), 0.1 * p.radius, true, "m"});
  return r;
}

// The stretch a sheet may reach, held or hit hard (SolverParams's
// cloth_stretch_passes is set for it).
constexpr double kClothStretch = 0.05;

// The largest relative stretch of the edges between a sheet's grid
// neighbours, both ways (the sheet made by add_cloth as the first particles).
double largest_edge_stretch(const ParticleSnapshot& s, const ClothDesc& d) {
  const double rest_u = norm(d.edge_u) / float(d.nu - 1), rest_v = norm(d.edge_v) / float(d.nv - 1);
  auto q = [&](int i, int j) { return s.positions[std::size_t(i + d.nu * j)]; };
  double worst = 0;
  for (int j = 0; j < d.nv; ++j)
    for (int i = 0; i < d.nu; ++i) {
      if (i + 1 < d.nu) worst = std::max(worst, norm(q(i + 1, j) - q(i, j)) / rest_u - 1);
      if (j + 1 < d.nv) worst = std::max(worst, norm(q(i, j + 1) - q(i, j)) / rest_v - 1);
    }
  return worst;
}

CaseResult cloth_hang() {
  SolverParams p;
  World w = make_world(p, 2048);
  ClothDesc d;
  d.name = "sheet";
  d.nu = d.nv = 26;
  d.origin = Vec3{-0.25f, 1.0f, 0};
  d.edge_u = Vec3{0.5f, 0, 0};
  d.edge_v = Vec3{0, 0, 0.5f};  // horizontal: it falls, swings and hangs
  d.pinned = {0, d.nu - 1};      // two corners of one edge
  w.solver->add_cloth(d);
  for (int f = 0; f < 180; ++f) w.solver->step(kFrame);
  const ParticleSnapshot s = w.solver->snapshot();
  CaseResult r{"cloth_hang", {}, "a horizontal 26x26 sheet pinned at two corners falls, swings and hangs for 3 s"};
  r.metrics.push_back({"largest edge stretch", largest_edge_stretch(s, d), kClothStretch, true, ""});
  float lowest = 1e30f;
  for (const Vec3& q : s.positions) lowest = std::min(lowest, q.y);
  // It must really hang: the free edge ends up about its 0.5 m width below the pins.
  r.metrics.push_back({"depth the sheet hangs below its pins", 1.0 - lowest, 0.45, false, "m"});
  return r;
}

// Where a fluid case runs: a vessel of exact walls (an inner box, its
// distance field baked at 5 mm) or one of the fused bench's (fused_scenes.h).
// Positions in the cases are relative to the middle of the vessel's floor.
struct VesselScene {
  std::string prefix;  // "" or "fused_"
  Vessel vessel;
  bool fused = false;
};

VesselScene exact_tank() { return VesselScene{"", Vessel{Vec3{0, 0, 0}, Vec3{0.1f, 0.2f, 0.1f}}, false}; }
VesselScene exact_buoyancy_tank() { return VesselScene{"", Vessel{Vec3{0, 0, 0}, Vec3{0.08f, 0.15f, 0.08f}}, false}; }
VesselScene exact_channel() { return VesselScene{"", Vessel{Vec3{0.4f, 0, 0}, Vec3{0.4f, 0.15f, 0.025f}}, false}; }
VesselScene fused_vessel(const Vessel& v) { return VesselScene{"fused_", v, true}; }

World vessel_world(const SolverParams& p, const VesselScene& v) {
  const Vec3 c = v.vessel.floor_center, half = v.vessel.inner_half;
  if (v.fused) {
    World w;
    w.solver = std::make_unique<ParticleSolver>(p, 30000);
    w.solver->set_scene(fused_bench().sdf());
    return w;
  }
  const Vec3 margin{0.05f, 0.05f, 0.05f};
  return make_world(p, 20000, {SceneBox{synthetic::Shape::RoomInterior, c + Vec3{0, half.y, 0}, half}},
                    c + Vec3{-half.x, 0, -half.z} - margin, c + Vec3{half.x, 2 * half.y, half.z} + margin, 0.005f);
}

// The vessel filled with still water to `depth`.
World water_tank(const SolverParams& p, const VesselScene& v, float depth) {
  World w = vessel_world(p, v);
  const Vec3 c = v.vessel.floor_center, half = v.vessel.inner_half;
  FluidDesc f;
  f.name = "water";
  const float s = w.solver->fluid_spacing();
  // The block's outer particles one collision radius from the walls on both
  // sides (fluid_block_points starts half a spacing in from its low corner
  // and stops before its high one): a row left closer than that by a width
  // that is no multiple of the spacing starts compressed, and its pressure
  // threw a sheet of a dam break's column across the channel at 1 m/s.
  const float m = p.radius - 0.5f * s, far = p.radius - 1e-4f;
  f.positions =
      fluid_block_points(c + Vec3{-half.x + m, m, -half.z + m}, c + Vec3{half.x - far, depth, half.z - far}, s);
  w.solver->add_fluid(f);
  return w;
}

// Macklin and Mueller's density constraint with few Jacobi iterations does not
// settle a tank completely: particles keep a residual motion whose size is set
// by substeps x iterations (docs/benchmarks.md has it against the cost). What
// this case holds the solver to is the issue's: the density at rest, and that
// the motion does not grow.
//
// The motion and the energy are measured over two windows of 3.5 s after the
// first 3 s, in which the water settles from the lattice it was placed on.
// The energy at rest is mostly the column's potential energy, and that moves
// without any motion growing: it wanders by about the water's kinetic energy
// over a second or two, and at random times steps up by about one kinetic
// energy and stays (as if the column's centre rose some 30 micrometres; no
// particle leaves the surface, the highest move by about a millimetre).
// Against the kinetic energy, over half-second windows, the energy's growth
// came out anywhere from -0.36 to +0.31 when gravity was moved by one to
// three units in the last place (the same solver, the rounding of every sum
// changed); over these windows -0.04 to 0.13, or 0.61 where a step fell
// between them. The energy is therefore held against the water's potential
// energy above the floor, which a step moves by 0.03-0.04%; the motion is
// held by its mean square speed.
CaseResult fluid_tank(const VesselScene& v) {
  SolverParams p;
  p.radius = 0.01f;
  p.sleep_speed = 0.0f;
  const Vec3 c = v.vessel.floor_center, half = v.vessel.inner_half;
  World w = water_tank(p, v, 0.15f);
  const float h = w.solver->kernel_radius();
  constexpr int kSettle = 180, kWindow = 210;  // frames: 3 s, then two of 3.5 s
  const float g = norm(p.gravity);
  double e_prev = 0, e_last = 0, v2_prev = 0, v2_last = 0, potential_prev = 0;
  for (int fr = 0; fr < kSettle + 2 * kWindow; ++fr) {
    w.solver->step(kFrame);
    if (fr < kSettle) continue;
    const bool first = fr < kSettle + kWindow;
    const ParticleSnapshot now = w.solver->snapshot();
    double v2 = 0, potential = 0;
    for (std::size_t i = 0; i < now.velocities.size(); ++i) {
      v2 += dot(now.velocities[i], now.velocities[i]);
      if (now.inverse_masses[i] > 0.0f) potential += g * (now.positions[i].y - c.y) / now.inverse_masses[i];
    }
    (first ? e_prev : e_last) += w.solver->energy();
    (first ? v2_prev : v2_last) += v2;
    if (first) potential_prev += potential;
  }
  const ParticleSnapshot snap = w.solver->snapshot();
  const std::vector<float> rho = w.solver->fluid_density_ratios();
  float top = -1e30f;
  for (const Vec3& q : snap.positions) top = std::max(top, q.y - c.y);
  double sum = 0;
  int count = 0;
  for (std::size_t i = 0; i < rho.size(); ++i) {
    const Vec3 q = snap.positions[i] - c;
    // Interior: a full kernel support away from the walls and the surface.
    if (std::fabs(q.x) < half.x - h && std::fabs(q.z) < half.z - h && q.y > h && q.y < top - h) sum += rho[i], ++count;
  }
  const double rms = std::sqrt(v2_last / double(kWindow) / double(rho.size()));
  CaseResult r{v.prefix + "fluid_tank", {},
               std::to_string(rho.size()) + " fluid particles at rest in a " + (v.fused ? "fused " : "") +
                   "tank for 10 s (rms speed " + fmt(100 * rms) + " cm/s at " + std::to_string(p.substeps) +
                   " substeps x " + std::to_string(p.iterations) + " iterations)"};
  r.metrics.push_back({"|mean interior density / rest density - 1|", count ? std::fabs(sum / count - 1.0) : 1.0, 0.01, true, ""});
  // The mean square speed over the last window against the one before: a
  // residual motion that feeds itself grows; one that the solve bounds does
  // not.
  r.metrics.push_back({"growth of the mean square speed over the last 3.5 s", v2_last / v2_prev - 1.0, 0.2, true, ""});
  // The total energy over the same windows, against the water's potential
  // energy above the floor in the first (as before 241f99e, which held it
  // against the kinetic energy: see above).
  r.metrics.push_back({"total energy growth over the last 3.5 s / potential energy above the floor", (e_last - e_prev) / potential_prev,
                       0.001, true, ""});
  return r;
}

// Archimedes: a box of density rho in water floats with rho / rho_water of
// its height submerged; denser than water, it sinks to the bottom.
CaseResult buoyancy(float density, const VesselScene& v) {
  SolverParams p;
  p.sleep_speed = 0.0f;
  const float depth = 0.1f;
  const Vec3 c = v.vessel.floor_center, half = v.vessel.inner_half;
  World w = water_tank(p, v, depth);
  const float s = w.solver->fluid_spacing();
  RigidDesc box;
  box.name = "box";
  box.local_points = box_points(Vec3{0.03f, 0.03f, 0.03f}, 2 * p.radius);  // 3 x 3 x 3, 6 cm across
  box.material.density = density;
  box.pose = at(c + Vec3{0, depth + 0.03f + 0.005f, 0});  // just above the surface
  const int obj = w.solver->add_rigid(box);
  for (int fr = 0; fr < 240; ++fr) w.solver->step(kFrame);
  // The water level away from the box: in each fluid-lattice column of the
  // tank outside the 10 cm square around the box (which reaches 4.3 cm from
  // its centre when tilted), the top particle's centre is half a spacing
  // below the surface; the median over the columns ignores the odd
  // particle riding on the surface.
  const ParticleSnapshot snap = w.solver->snapshot();
  const Rigid3 pose = w.solver->rigid_pose(obj);
  const int columns = int(std::floor(2.0f * half.x / s));
  std::vector<float> column_top(std::size_t(columns * columns), -1.0f);
  for (std::size_t i = 0; i < snap.positions.size(); ++i) {
    const Vec3 q = snap.positions[i] - c;
    if (!(snap.phases[i] & kPhaseFluid) ||
        (std::fabs(q.x - (pose.t.x - c.x)) < 0.05f && std::fabs(q.z - (pose.t.z - c.z)) < 0.05f))
      continue;
    const int cx = std::clamp(int((q.x + half.x) / s), 0, columns - 1);
    const int cz = std::clamp(int((q.z + half.z) / s), 0, columns - 1);
    float& top = column_top[std::size_t(cx + columns * cz)];
    top = std::max(top, q.y);
  }
  std::vector<float> tops;
  for (float t : column_top)
    if (t > 0.0f) tops.push_back(t);
  std::sort(tops.begin(), tops.end());
  const float level = c.y + (tops.empty() ? 0.0f : tops[tops.size() / 2] + 0.5f * s);
  // How much of the box is under that level, whatever its pose (a floating
  // cube of 0.21 to 0.79 times the water's density is stable only tilted,
  // edge up): the fraction of a fine lattice over its volume below it.
  const int samples = 24;
  int below = 0;
  for (int i = 0; i < samples; ++i)
    for (int j = 0; j < samples; ++j)
      for (int k = 0; k < samples; ++k) {
        const Vec3 q = Vec3{float(i), float(j), float(k)} * (0.06f / samples) - Vec3{0.03f, 0.03f, 0.03f} +
                       Vec3{0.03f, 0.03f, 0.03f} / float(samples);
        if ((pose * q).y < level) ++below;
      }
  const double submerged = double(below) / double(samples * samples * samples);
  // And how far its lowest point is above the floor (resting on it: 0).
  float lowest = 1e30f;
  for (std::size_t i = 0; i < snap.positions.size(); ++i)
    if (snap.phases[i] & kPhaseRigid) lowest = std::min(lowest, snap.positions[i].y - c.y - p.radius);
  const std::string name = v.prefix + "buoyancy_" + std::to_string(int(density));
  CaseResult r{name, {},
               "a 6 cm box of " + std::to_string(int(density)) + " kg/m^3 dropped into water" +
                   (v.fused ? " in a fused tank" : "") + ", 4 s"};
  if (density < 1000.0f) {
    r.metrics.push_back({"submerged fraction / (rho / rho_water) - 1",
                         std::fabs(submerged / (density / 1000.0) - 1.0), 0.15, true, ""});
  } else {
    r.metrics.push_back({"height of its lowest point above the tank floor", lowest, 0.1 * p.radius, true, "m"});
  }
  return r;
}

// The exact case's channel is 5 cm wide; the fused one's 20 cm, which the
// two-dimensional flow of Martin and Moyce's smooth channel does not feel.
CaseResult dam_break(const VesselScene& v) {
  SolverParams p;
  p.radius = 0.005f;
  p.sleep_speed = 0.0f;
  // Martin and Moyce's tank was smooth glass: no friction on its walls.
  p.scene_static_friction = p.scene_dynamic_friction = 0.0f;
  const float a = 0.1f;
  const Vec3 half = v.vessel.inner_half;
  // The column stands against the channel's end wall at x0.
  const Vec3 end = v.vessel.floor_center - Vec3{half.x, 0, 0};
  World w = vessel_world(p, v);
  const float s = w.solver->fluid_spacing();
  // One collision radius from the walls on both sides, as in water_tank.
  const float m = p.radius - 0.5f * s, far = p.radius - 1e-4f;
  FluidDesc f;
  f.name = "column";
  f.positions = fluid_block_points(end + Vec3{m, m, -half.z + m}, end + Vec3{a, 2 * a, half.z - far}, s);
  w.solver->add_fluid(f);
  // Martin and Moyce 1952, n^2 = 2: surge front Z = x / a against T = t sqrt(2 g / a).
  const double mm[][2] = {{0.41, 1.11}, {0.84, 1.22}, {1.19, 1.44}, {1.43, 1.67}, {1.63, 1.89},
                          {1.83, 2.11}, {1.98, 2.33}, {2.20, 2.56}, {2.32, 2.78}, {2.51, 3.00},
                          {2.65, 3.22}, {2.83, 3.44}, {2.98, 3.67}};
  const double tscale = std::sqrt(2 * kG / a);
  std::vector<double> T, Z;
  const float dt = 1.0f / 240.0f;
  for (int i = 0; i * dt * tscale <= 3.1; ++i) {
    w.solver->step(dt);
    std::vector<float> xs;
    for (const Vec3& q : w.solver->snapshot().positions) xs.push_back(q.x - end.x);
    // The front: the 99.5th percentile of x, so a lone splashed particle does not count.
    std::nth_element(xs.begin(), xs.begin() + std::ptrdiff_t(0.995 * xs.size()), xs.end());
    T.push_back((i + 1) * dt * tscale);
    Z.push_back(xs[std::size_t(0.995 * xs.size())] / a);
  }
  double worst = 0;
  std::string detail;
  for (const auto& pt : mm) {
    std::size_t k = 0;
    while (k + 1 < T.size() && T[k + 1] < pt[0]) ++k;
    const double frac = k + 1 < T.size() ? (pt[0] - T[k]) / (T[k + 1] - T[k]) : 0.0;
    const double z = Z[k] + frac * (Z[std::min(k + 1, Z.size() - 1)] - Z[k]);
    worst = std::max(worst, std::fabs(z / pt[1] - 1));
    detail += " T=" + fmt(pt[0]) + ":" + fmt(z);
  }
  CaseResult r{v.prefix + "dam_break", {},
               std::to_string(f.positions.size()) + " particles" + (v.fused ? " in a fused channel" : "") +
                   ", a = 0.1 m, n^2 = 2; Z at" + detail};
  r.metrics.push_back({"worst |Z / Z_Martin-Moyce - 1| for T <= 3", worst, 0.10, true, ""});
  return r;
}


// --- stability cases -----------------------------------------------------------

// Watches one phase of a run for two of the stability suite's properties:
// nothing becomes NaN or Inf; and, once `settle_s` of the phase has passed,
// the energy (kinetic plus potential above y = 0) never grows over a second by
// more than 1% beyond the work put in during that second. `work` is what a
// frame put in (J), given the particles it added from `first_new` on; without
// it the phase is passive. A phase whose input the case cannot account for
// says why in `energy_unmeasured`, and only finiteness is watched.
struct Monitor {
  double settle_s = 0.5;
  std::function<double(const ParticleSnapshot&, std::size_t first_new)> work;
  std::string energy_unmeasured;
  std::function<void(const ParticleSnapshot&)> each_frame;  // for what a case watches besides
  bool finite = true;
  std::optional<double> worst_growth;  // per second, relative to the energy at the second's start

  void run(World& w, int frames, float dt = kFrame) {
    const int per_second = int(std::lround(1.0 / dt));
    std::vector<double> energy, balance;  // balance: the energy less the work put in so far
    double put_in = 0.0;
    std::size_t n = std::size_t(w.solver->particle_count());
    for (int f = 0; f < frames; ++f) {
      w.solver->step(dt);
      const ParticleSnapshot s = w.solver->snapshot();
      finite = finite && all_finite(s);
      if (each_frame) each_frame(s);
      if (work) put_in += work(s, n);
      n = s.positions.size();
      if (!energy_unmeasured.empty()) continue;
      energy.push_back(w.solver->energy());
      balance.push_back(energy.back() - put_in);
      const int k = int(energy.size()) - 1, k0 = k - per_second;
      if (k0 >= 0 && k0 * dt >= settle_s) {
        const double growth =
            (balance[std::size_t(k)] - balance[std::size_t(k0)]) / std::max(std::fabs(energy[std::size_t(k0)]), 1e-6);
        worst_growth = std::max(worst_growth.value_or(growth), growth);
      }
    }
  }
};

// How far the deepest live particle is inside the scene's contact distance
// (one radius from the surface); none without a scene.
std::optional<double> scene_penetration(const World& w) {
  if (!w.scene) return std::nullopt;
  const float radius = w.solver->params().radius;
  const ParticleSnapshot s = w.solver->snapshot();
  double worst = 0.0;
  for (std::size_t i = 0; i < s.positions.size(); ++i)
    if (!(s.phases[i] & kPhaseRetired))
      worst = std::max(worst, double(radius - synthetic::scene_sdf(*w.scene, s.positions[i])));
  return worst;
}

// How far the deepest pair of live particles of two objects is inside the
// distance their contact keeps them at: a diameter between solids, a radius
// and half the fluid spacing between fluid and cloth. Fluid against fluid is
// the density constraint's, not a contact. None where no such pair exists.
std::optional<double> object_penetration(const World& w) {
  const ParticleSnapshot s = w.solver->snapshot();
  const float radius = w.solver->params().radius;
  const double solid_d = 2.0 * radius, fluid_d = radius + 0.5 * w.solver->fluid_spacing();
  std::optional<double> worst;
  for (std::size_t i = 0; i < s.positions.size(); ++i)
    for (std::size_t j = i + 1; j < s.positions.size(); ++j) {
      const uint32_t a = s.phases[i], b = s.phases[j];
      if (phase_object(a) == phase_object(b) || ((a | b) & kPhaseRetired) || (a & b & kPhaseFluid)) continue;
      // A body keeps fluid off its faces, not at a distance from its
      // particles' centres: no case here puts the two together.
      if ((a | b) & kPhaseFluid && (a | b) & kPhaseRigid)
        throw std::logic_error("object_penetration: fluid against a rigid body is not measured by centre distance");
      const double d = ((a | b) & kPhaseFluid) ? fluid_d : solid_d;
      const double depth = d - norm(s.positions[i] - s.positions[j]);
      worst = std::max(worst.value_or(depth), depth);
    }
  if (worst) worst = std::max(*worst, 0.0);
  return worst;
}

Metric at_most(const std::string& name, std::optional<double> value, double bound, const std::string& unit,
               const std::string& unmeasured) {
  return Metric{name, value, bound, true, unit, value ? std::string() : unmeasured};
}

// The suite's three properties of the run `m` watched and of the world at its
// end (at rest, where the case measures penetration).
void add_stability_metrics(CaseResult& r, const Monitor& m, const World& w) {
  const float radius = w.solver->params().radius;
  r.metrics.push_back({"non-finite positions or velocities (0 = none)", m.finite ? 0.0 : 1.0, 0.0, true, ""});
  r.metrics.push_back(at_most(m.work ? "largest energy growth beyond the work put in over one second"
                                     : "largest energy growth over one second",
                              m.worst_growth, 0.01, "",
                              m.energy_unmeasured.empty() ? "the run is shorter than settling and a second"
                                                          : m.energy_unmeasured));
  r.metrics.push_back(at_most("penetration of the scene at rest", scene_penetration(w), 0.1 * radius, "m",
                              "no scene: nothing to penetrate but other particles"));
  r.metrics.push_back(at_most("penetration between objects at rest", object_penetration(w), 0.1 * radius, "m",
                              "no two objects that touch: only one, or fluid alone"));
}

CaseResult projectile_thin_wall() {
  SolverParams p;
  const std::vector<SceneBox> boxes = {floor_box(), SceneBox{synthetic::Shape::Box, Vec3{0.5f, 0.5f, 0}, Vec3{0.005f, 0.5f, 0.5f}}};
  World w = make_world(p, 256, boxes, Vec3{-0.6f, -0.1f, -0.6f}, Vec3{1.0f, 1.1f, 0.6f}, 0.005f);
  RigidDesc d;
  d.name = "bullet";
  d.local_points = sphere_points(0.02f, 2 * p.radius);
  d.pose = at(Vec3{0, 0.5f, 0});
  d.velocity = Vec3{p.max_speed, 0, 0};  // the clamp speed: 4 cm a substep against a 1 cm wall
  w.solver->add_rigid(d);
  // Nothing puts energy in after the shot: the wall and the floor take it out.
  Monitor m;
  double beyond = 0;
  m.each_frame = [&](const ParticleSnapshot& s) {
    for (const Vec3& q : s.positions) beyond = std::max(beyond, double(q.x - 0.495f));
  };
  m.run(w, 180);
  CaseResult r{"projectile_thin_wall", {}, "a sphere at the clamp speed (10 m/s) against a 1 cm wall, 5 mm voxels, 3 s"};
  r.metrics.push_back({"deepest particle past the wall's near face", beyond, 0.0, true, "m"});
  add_stability_metrics(r, m, w);
  return r;
}

CaseResult mass_ratio_stack() {
  SolverParams p;
  World w = make_world(p, 512, {floor_box()}, Vec3{-0.3f, -0.1f, -0.3f}, Vec3{0.3f, 0.5f, 0.3f});
  RigidDesc light, heavy;
  light.name = "light";
  light.local_points = box_points(Vec3{0.04f, 0.04f, 0.04f}, 2 * p.radius);
  light.pose = at(Vec3{0, 0.04f, 0});
  light.material.density = 100;
  heavy = light;
  heavy.name = "heavy";
  heavy.pose = at(Vec3{0, 0.12f, 0});
  heavy.material.density = 10000;  // 1:100, the heavy one on top
  w.solver->add_rigid(light);
  w.solver->add_rigid(heavy);
  Monitor m;
  m.run(w, 180);
  CaseResult r{"mass_ratio_stack", {}, "a box 100 times heavier resting on a light one, 3 s"};
  add_stability_metrics(r, m, w);
  return r;
}

// Energy flows in with the stream: each particle brings at most its kinetic
// energy at the nozzle's speed and its potential at the nozzle's height (the
// emitter places a disc up to a spacing beyond the nozzle, never above it).
// Once max_particles have left, the tank is passive.
CaseResult long_pour() {
  SolverParams p;
  p.sleep_speed = 0;
  const Vec3 half{0.1f, 0.2f, 0.1f};
  World w = make_world(p, 4000, {SceneBox{synthetic::Shape::RoomInterior, Vec3{0, half.y, 0}, half}},
                       Vec3{-0.15f, -0.05f, -0.15f}, Vec3{0.15f, 0.45f, 0.15f}, 0.005f);
  EmitterDesc e;
  e.name = "tap";
  e.position = Vec3{0, 0.3f, 0};
  e.direction = Vec3{0, -1, 0};
  e.speed = 1.0f;
  e.nozzle_radius_m = 0.012f;
  e.max_particles = 3000;
  w.solver->add_emitter(e);
  const double per_kg = 0.5 * double(e.speed) * e.speed - double(dot(p.gravity, e.position));
  Monitor m;
  m.work = [&](const ParticleSnapshot& s, std::size_t first_new) {
    double joules = 0;
    for (std::size_t i = first_new; i < s.positions.size(); ++i) joules += per_kg / double(s.inverse_masses[i]);
    return joules;
  };
  const int frames = 10000 / p.substeps + 1;  // 10,000 solver substeps
  m.run(w, frames);
  CaseResult r{"long_pour", {}, "fluid poured into a tank for 10,000 substeps (" + std::to_string(w.solver->particle_count()) +
                                    " particles)"};
  double escaped = 0;
  for (const Vec3& q : w.solver->snapshot().positions)
    if (std::fabs(q.x) > half.x || std::fabs(q.z) > half.z || q.y < 0) escaped += 1;
  r.metrics.push_back({"particles outside the tank", escaped, 0, true, ""});
  r.metrics.push_back({"particles poured", double(w.solver->particle_count()), double(e.max_particles), false, ""});
  add_stability_metrics(r, m, w);
  return r;
}

// Two-way coupling of cloth and fluid: a sheet pinned at its four corners
// catches a block of water poured onto it, sags under the weight and lets
// none of it through.
CaseResult cloth_catches_fluid() {
  SolverParams p;
  p.sleep_speed = 0.0f;
  ClothDesc c;
  c.name = "hammock";
  c.nu = c.nv = 41;
  c.origin = Vec3{-0.2f, 0.5f, -0.2f};
  c.edge_u = Vec3{0.4f, 0, 0};
  c.edge_v = Vec3{0, 0, 0.4f};
  c.pinned = {0, c.nu - 1, c.nu * (c.nv - 1), c.nu * c.nv - 1};
  const std::size_t cloth_n = std::size_t(c.nu * c.nv);
  auto sag = [&](const ParticleSnapshot& s) {
    float deepest = 0;
    for (std::size_t i = 0; i < cloth_n; ++i) deepest = std::max(deepest, 0.5f - s.positions[i].y);
    return deepest;
  };
  // The sheet alone, for how far the water pulls it down.
  World dry = make_world(p, 2048);
  dry.solver->add_cloth(c);
  for (int fr = 0; fr < 180; ++fr) dry.solver->step(kFrame);
  const float dry_sag = sag(dry.solver->snapshot());

  World w = make_world(p, 8192);
  w.solver->add_cloth(c);
  FluidDesc f;
  f.name = "water";
  const float s = w.solver->fluid_spacing();
  f.positions = fluid_block_points(Vec3{-0.06f, 0.55f, -0.06f}, Vec3{0.06f, 0.61f, 0.06f}, s);
  w.solver->add_fluid(f);
  // Released at rest: nothing puts energy in but gravity, which the
  // potential counts.
  Monitor m;
  m.run(w, 180);
  const ParticleSnapshot snap = w.solver->snapshot();
  // Through: below the sheet within its footprint (under the lowest cloth
  // particle within 3 cm sideways); off: beyond the footprint (a splash
  // over the edge).
  int through = 0, off = 0;
  for (std::size_t i = cloth_n; i < snap.positions.size(); ++i) {
    const Vec3 q = snap.positions[i];
    if (std::fabs(q.x) > 0.2f || std::fabs(q.z) > 0.2f) {
      ++off;
      continue;
    }
    float under = 1e30f;
    for (std::size_t k = 0; k < cloth_n; ++k) {
      const Vec3 d = snap.positions[k] - q;
      if (d.x * d.x + d.z * d.z < 0.03f * 0.03f) under = std::min(under, snap.positions[k].y);
    }
    if (under == 1e30f || q.y < under - p.radius) ++through;
  }
  CaseResult r{"cloth_catches_fluid", {}, std::to_string(f.positions.size()) +
                                              " fluid particles poured onto a sheet pinned at its corners, 3 s "
                                              "(its own sag " + fmt(dry_sag * 1000.0, 2) + " mm)"};
  r.metrics.push_back({"fluid particles through the sheet", double(through), 0, true, ""});
  r.metrics.push_back({"fluid particles splashed off its edges", double(off), 0.01 * double(f.positions.size()), true,
                       ""});
  // Tethered to its pins the sheet barely stretches, so its sag is set more
  // by its shape than by the load: the water must add to it, not double it.
  r.metrics.push_back({"sag the water adds to the sheet's own", sag(snap) - dry_sag, 0.001, false, "m"});
  add_stability_metrics(r, m, w);
  return r;
}

// The deepest overlap of a sheet's particles with each other (the sheet made
// by add_cloth as the first particles), among the pairs its self-collision
// keeps a diameter apart: those whose rest spacing is beyond sqrt(1.2)
// diameters (closer ones are held by the cloth's own constraints).
double cloth_self_penetration(const ParticleSnapshot& s, const ClothDesc& d, float radius) {
  const double du = norm(d.edge_u) / float(d.nu - 1), dv = norm(d.edge_v) / float(d.nv - 1);
  const double contact = 2.0 * radius;
  const int n = d.nu * d.nv;
  double worst = 0.0;
  for (int a = 0; a < n; ++a)
    for (int b = a + 1; b < n; ++b) {
      const double ru = du * (a % d.nu - b % d.nu), rv = dv * (a / d.nu - b / d.nu);
      if (ru * ru + rv * rv < 1.2 * contact * contact) continue;
      worst = std::max(worst, contact - norm(s.positions[std::size_t(a)] - s.positions[std::size_t(b)]));
    }
  return worst;
}

// A flag in a 30 m/s gale for 3 s, then calm for 3 s. The gale's work on it
// is not known, so its energy is checked only once the wind has dropped: the
// flag hanging from its pole is then passive. Its stretch is held to the
// cloth's bound on every frame of the gale, both ways along the sheet; it
// flies in open air, so the penetration it can have is of itself.
CaseResult cloth_pulled_hard() {
  SolverParams p;
  p.wind = Vec3{0, 0, 30};  // a gale across the sheet
  World w = make_world(p, 1024);
  ClothDesc d;
  d.name = "flag";
  d.nu = d.nv = 21;
  d.origin = Vec3{0, 1, 0};
  d.edge_u = Vec3{0, -0.4f, 0};
  d.edge_v = Vec3{0.4f, 0, 0};
  for (int i = 0; i < d.nu; ++i) d.pinned.push_back(i);  // the pole
  w.solver->add_cloth(d);
  Monitor gale;
  gale.energy_unmeasured = "the gale's work on the flag is not known (checked once it drops)";
  double stretch = 0;
  gale.each_frame = [&](const ParticleSnapshot& s) { stretch = std::max(stretch, largest_edge_stretch(s, d)); };
  gale.run(w, 180);
  p.wind = Vec3{0, 0, 0};
  w.solver->set_params(p);
  Monitor calm;
  calm.settle_s = 1.0;
  calm.run(w, 180);
  calm.finite = calm.finite && gale.finite;
  CaseResult r{"cloth_pulled_hard", {}, "a flag pinned along one edge in a 30 m/s wind for 3 s, then calm for 3 s"};
  // A stability case: the gale pulls the sheet far harder than its
  // constraints hold within a step's iterations, so what is checked is that
  // it stays in one piece (no edge at twice its length), finite, and passive
  // and out of itself once the wind drops. How far it stretches is in
  // docs/performance.md beside the cloth cases held to kClothStretch.
  r.metrics.push_back({"largest edge stretch in the gale", stretch, 1.0, true, ""});
  add_stability_metrics(r, calm, w);
  r.metrics.push_back({"penetration of the flag through itself at rest",
                       cloth_self_penetration(w.solver->snapshot(), d, p.radius), 0.1 * p.radius, true, "m"});
  return r;
}

CaseResult spawned_overlapping(bool into_each_other) {
  SolverParams p;
  World w = make_world(p, 512, {floor_box()}, Vec3{-0.3f, -0.1f, -0.3f}, Vec3{0.3f, 0.5f, 0.3f});
  RigidDesc a;
  a.name = "sunk";
  a.local_points = box_points(Vec3{0.04f, 0.04f, 0.04f}, 2 * p.radius);
  a.pose = at(Vec3{0, 0.02f, 0});  // half its height into the floor
  w.solver->add_rigid(a);
  if (into_each_other) {
    RigidDesc b = a;
    b.name = "overlap";
    b.pose = at(Vec3{0.04f, 0.05f, 0.0f});  // half inside the first box
    w.solver->add_rigid(b);
  }
  Monitor m;
  m.settle_s = 1.0;
  m.run(w, 180);
  double vmax = 0;
  for (const Vec3& v : w.solver->snapshot().velocities) vmax = std::max(vmax, double(norm(v)));
  CaseResult r{into_each_other ? "spawned_into_each_other" : "spawned_into_scene", {},
               into_each_other ? "a box spawned half into the floor and another half into it, 3 s"
                               : "a box spawned half into the floor, 3 s"};
  r.metrics.push_back({"fastest particle at the end", vmax, 0.05, true, "m/s"});
  add_stability_metrics(r, m, w);
  return r;
}

// Retiring the thrown box takes its energy out; the one at rest keeps its own.
CaseResult leaving_the_grid() {
  SolverParams p;
  p.bounds_min = Vec3{-1, -1, -1};
  p.bounds_max = Vec3{1, 2, 1};
  World w = make_world(p, 512, {floor_box()}, Vec3{-1.0f, -0.1f, -1.0f}, Vec3{1.0f, 0.5f, 1.0f}, 0.02f);
  RigidDesc thrown;
  thrown.name = "thrown";
  thrown.local_points = box_points(Vec3{0.03f, 0.03f, 0.03f}, 2 * p.radius);
  thrown.pose = at(Vec3{0, 0.3f, 0});
  thrown.velocity = Vec3{8, 3, 0};
  RigidDesc stays = thrown;
  stays.name = "stays";
  stays.pose = at(Vec3{-0.5f, 0.03f, 0});
  stays.velocity = Vec3{0, 0, 0};
  w.solver->add_rigid(thrown);
  const int kept = w.solver->add_rigid(stays);
  Monitor m;
  m.run(w, 120);
  const Vec3 c = w.solver->rigid_pose(kept).t;
  CaseResult r{"leaving_the_grid", {}, "a box thrown out of the simulated region beside one at rest, 2 s"};
  r.metrics.push_back({"particles retired", double(w.solver->last_stats().retired_particles),
                       double(thrown.local_points.size()), false, ""});
  r.metrics.push_back({"motion of the box at rest", double(norm(c - Vec3{-0.5f, 0.03f, 0})), 0.5 * p.radius, true, "m"});
  add_stability_metrics(r, m, w);
  return r;
}

CaseResult time_steps(float dt, const std::string& name) {
  SolverParams p;
  World w = make_world(p, 256, {floor_box()}, Vec3{-0.3f, -0.1f, -0.3f}, Vec3{0.3f, 0.5f, 0.3f});
  RigidDesc d;
  d.name = "box";
  d.local_points = box_points(Vec3{0.04f, 0.04f, 0.04f}, 2 * p.radius);
  d.pose = at(Vec3{0, 0.2f, 0});
  d.pose.R = Mat3{{0.8f, -0.6f, 0, 0.6f, 0.8f, 0, 0, 0, 1}};  // lands on an edge
  w.solver->add_rigid(d);
  Monitor m;
  m.settle_s = 1.0;
  m.run(w, int(std::lround(3.0 / dt)), dt);
  CaseResult r{name, {}, "a box dropped on its edge with frames of " + fmt(dt * 1000, 3) + " ms, 3 s"};
  add_stability_metrics(r, m, w);
  return r;
}

CaseResult degenerate_shapes() {
  SolverParams p;
  World w = make_world(p, 256, {floor_box()}, Vec3{-0.4f, -0.1f, -0.4f}, Vec3{0.4f, 0.5f, 0.4f});
  RigidDesc flat, line, dot;
  flat.name = "flat";
  flat.local_points = box_points(Vec3{0.04f, 0.01f, 0.04f}, 2 * p.radius);  // one layer
  flat.pose = at(Vec3{-0.2f, 0.15f, 0});
  flat.angular_velocity = Vec3{1, 0, 2};
  line = flat;
  line.name = "line";
  line.local_points = box_points(Vec3{0.05f, 0.01f, 0.01f}, 2 * p.radius);  // collinear
  line.pose = at(Vec3{0.1f, 0.2f, 0});
  dot = flat;
  dot.name = "dot";
  dot.local_points = {Vec3{0, 0, 0}};  // a single particle
  dot.pose = at(Vec3{0.25f, 0.1f, 0.1f});
  w.solver->add_rigid(flat);
  w.solver->add_rigid(line);
  w.solver->add_rigid(dot);
  Monitor m;
  m.settle_s = 1.0;
  m.run(w, 180);
  CaseResult r{"degenerate_shapes", {}, "a flat, a collinear and a one-particle rigid body dropped spinning, 3 s"};
  add_stability_metrics(r, m, w);
  return r;
}

}  // namespace

std::unique_ptr<scene::SdfGrid> exact_floor_field(Vec3 lo, Vec3 hi, float voxel_m) {
  return bake(scene_of({floor_box()}), lo, hi, voxel_m);
}

const std::vector<Case>& solver_cases() {
  static const std::vector<Case> cases = [] {
    std::vector<Case> all = {
      {"free_fall", "validation", free_fall},
      {"two_body_momentum", "validation", two_body_momentum},
      {"box_on_edge", "validation", box_on_edge},
      {"cloth_hang", "validation", cloth_hang},
      {"fluid_tank", "validation", [] { return fluid_tank(exact_tank()); }},
      {"dam_break", "validation", [] { return dam_break(exact_channel()); }},
      {"cloth_catches_fluid", "validation", cloth_catches_fluid},
      {"buoyancy_300", "validation", [] { return buoyancy(300.0f, exact_buoyancy_tank()); }},
      {"buoyancy_600", "validation", [] { return buoyancy(600.0f, exact_buoyancy_tank()); }},
      {"buoyancy_3000", "validation", [] { return buoyancy(3000.0f, exact_buoyancy_tank()); }},
      {"projectile_thin_wall", "stability", projectile_thin_wall},
      {"mass_ratio_stack", "stability", mass_ratio_stack},
      {"long_pour", "stability", long_pour},
      {"cloth_pulled_hard", "stability", cloth_pulled_hard},
      {"spawned_into_scene", "stability", [] { return spawned_overlapping(false); }},
      {"spawned_into_each_other", "stability", [] { return spawned_overlapping(true); }},
      {"leaving_the_grid", "stability", leaving_the_grid},
      {"small_time_step", "stability", [] { return time_steps(1e-4f, "small_time_step"); }},
      {"large_time_step", "stability", [] { return time_steps(0.1f, "large_time_step"); }},
      {"degenerate_shapes", "stability", degenerate_shapes},
    };
    std::vector<Case> exact_floor = exact_floor_cases();
    const auto after_momentum =
        std::find_if(all.begin(), all.end(), [](const Case& c) { return c.name == "two_body_momentum"; }) + 1;
    all.insert(after_momentum, exact_floor.begin(), exact_floor.end());
    for (Case& c : fused_scene_cases()) all.push_back(std::move(c));
    const std::vector<Case> fused_fluid = {
        {"fused_fluid_tank", "fused", [] { return fluid_tank(fused_vessel(bench_tank())); }},
        {"fused_dam_break", "fused", [] { return dam_break(fused_vessel(bench_channel())); }},
        {"fused_buoyancy_300", "fused", [] { return buoyancy(300.0f, fused_vessel(bench_buoyancy_tank())); }},
        {"fused_buoyancy_600", "fused", [] { return buoyancy(600.0f, fused_vessel(bench_buoyancy_tank())); }},
        {"fused_buoyancy_3000", "fused", [] { return buoyancy(3000.0f, fused_vessel(bench_buoyancy_tank())); }},
    };
    all.insert(all.end(), fused_fluid.begin(), fused_fluid.end());
    return all;
  }();
  return cases;
}

const Case* find_case(const std::string& name) {
  for (const auto& c : solver_cases())
    if (c.name == name) return &c;
  return nullptr;
}

}  // namespace arsim::validate
