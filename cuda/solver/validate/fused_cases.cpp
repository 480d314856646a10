// The solver's cases against the room as fusion made it (fused_scenes.h): what a
// user's objects meet. Each has the bound of the analytic case it mirrors or
// the textbook answer it is held to: resting one radius above the floor,
// ramps, sliding to Coulomb's stop whatever the substeps, rolling, a stack,
// cloth that stays out of the bodies it drapes, and water that comes to rest.
// The cases in vessels (tank, dam break, floating) are in solver_cases.cpp,
// beside their exact references, against the fused bench.
#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "solver/shapes.h"
#include "solver/solver.h"
#include "solver/validate/fused_scenes.h"
#include "solver/validate/solver_cases.h"

namespace arsim::validate {

using namespace arsim::solver;

namespace {

constexpr double kG = 9.81;
constexpr float kFrame = 1.0f / 60.0f;
constexpr float kDeg = 3.14159265f / 180.0f;

// Places on the fused floor beside the desk, where the first 5 s of the
// room's camera path have seen it: one it looks down on more steeply, and one
// it sees at more of a slant (where a distance measured along the camera's
// rays overstates the distance to the floor most). The floor is seen from
// x = -1.4 to 1.2 m along z = -0.15, under the desk between its legs too: the
// lane the sliding and rolling cases run along +x from the slanted place.
constexpr Vec3 kFloorSeenFromAbove{1.05f, 0.0f, -0.15f};
constexpr Vec3 kFloorSeenAtASlant{-1.1f, 0.0f, -0.15f};
constexpr Vec3 kLaneDirection{1.0f, 0.0f, 0.0f};

std::string fmt(double v, int digits = 3) {
  char b[64];
  std::snprintf(b, sizeof b, "%.*g", digits, v);
  return b;
}

Metric bounded(const std::string& name, double value, double bound, const std::string& unit = "") {
  return Metric{name, value, bound, true, unit, ""};
}

std::unique_ptr<ParticleSolver> solver_on_fused_room(const SolverParams& p, int capacity) {
  auto s = std::make_unique<ParticleSolver>(p, capacity);
  s->set_scene(fused_room().sdf());
  return s;
}

// Height of the fused floor (its zero crossing) under x, z: the TSDF sampled
// down from 5 cm above the true floor in 1 mm steps to its first change of
// sign between observed samples, then bisected. NaN where no crossing was
// observed within 5 cm of the true floor.
double fused_floor_height(float x, float z) {
  const fusion::TsdfVolume& v = fused_room().volume();
  std::vector<Vec3> column;
  for (int i = 0; i <= 100; ++i) column.push_back(Vec3{x, 0.05f - 0.001f * float(i), z});
  std::vector<float> d;
  std::vector<uint8_t> known;
  v.sample_sdf(column, d, known);
  for (std::size_t i = 1; i < column.size(); ++i) {
    if (!known[i - 1] || !known[i] || !(d[i - 1] > 0 && d[i] <= 0)) continue;
    float hi = column[i - 1].y, lo = column[i].y;
    for (int k = 0; k < 20; ++k) {
      const float mid = 0.5f * (lo + hi);
      std::vector<float> dm;
      std::vector<uint8_t> km;
      v.sample_sdf({Vec3{x, mid, z}}, dm, km);
      if (!km[0]) break;
      (dm[0] > 0 ? hi : lo) = mid;
    }
    return 0.5 * double(lo + hi);
  }
  return std::nan("");
}

double lowest_height_above_fused_floor(const ParticleSnapshot& s, int first, int count) {
  int lowest = first;
  for (int i = first; i < first + count; ++i)
    if (s.positions[std::size_t(i)].y < s.positions[std::size_t(lowest)].y) lowest = i;
  const Vec3 p = s.positions[std::size_t(lowest)];
  return double(p.y) - fused_floor_height(p.x, p.z);
}

// Angle between a body's up axis and the world's, and its turn about the
// world's up axis from the start.
double tilt_deg(const Rigid3& pose) {
  const Vec3 up{pose.R(0, 1), pose.R(1, 1), pose.R(2, 1)};
  return std::acos(std::clamp(double(up.y), -1.0, 1.0)) / kDeg;
}
double yaw_deg(const Rigid3& pose) {
  const Vec3 ahead{pose.R(0, 0), pose.R(1, 0), pose.R(2, 0)};
  return std::fabs(std::atan2(double(ahead.z), double(ahead.x))) / kDeg;
}

Vec3 centre(const ParticleSnapshot& s, int first, int count) {
  Vec3 c{0, 0, 0};
  for (int i = first; i < first + count; ++i) c += s.positions[std::size_t(i)];
  return c / float(count);
}
Vec3 mean_velocity(const ParticleSnapshot& s, int first, int count) {
  Vec3 v{0, 0, 0};
  for (int i = first; i < first + count; ++i) v += s.velocities[std::size_t(i)];
  return v / float(count);
}

// A box of 1 cm particles or a ball (its particles inside, its collision
// radius the scene's, as scene files make spheres), at rest a little above
// the floor at `where`, left to settle for 2 s: where do its lowest particles
// rest (a box), or its lowest point (a ball, which meets the scene as a ball
// of its radius)?
CaseResult resting(bool ball, Vec3 where, const std::string& name, const std::string& place) {
  SolverParams p;
  auto s = solver_on_fused_room(p, 1024);
  RigidDesc d;
  d.name = ball ? "ball" : "box";
  d.local_points = ball ? sphere_points(0.05f, 2 * p.radius) : box_points(Vec3{0.05f, 0.05f, 0.05f}, 2 * p.radius);
  if (ball) d.collision_radius = 0.05f;
  d.pose = Rigid3{mat3_identity(), where + Vec3{0, 0.05f + p.radius + 0.01f, 0}};
  const int object = s->add_rigid(d);
  for (int f = 0; f < 120; ++f) s->step(kFrame);
  const ObjectInfo& o = s->objects()[std::size_t(object)];
  const ParticleSnapshot snap = s->snapshot();
  CaseResult r{name, {}, std::string("a 10 cm ") + (ball ? "ball" : "box") + " set down on the fused floor " + place +
                             ", 2 s (the fused floor's zero crossing under it as the floor)"};
  if (ball) {
    const Vec3 c = centre(snap, o.first, o.count);
    const double lowest = double(c.y) - 0.05 - fused_floor_height(c.x, c.z);
    r.metrics.push_back(bounded("|height of its lowest point (centre - its radius)|", std::fabs(lowest), 0.001, "m"));
  } else {
    const double height = lowest_height_above_fused_floor(snap, o.first, o.count);
    r.metrics.push_back(bounded("|height of its lowest particle centres - one radius|", std::fabs(height - p.radius),
                                0.001, "m"));
  }
  return r;
}

// A floor to slide on: the fused room's, or the exact one of the reference
// cases (a plane baked into a distance field), with where the lane starts.
struct Floor {
  std::string prefix;  // of the case names: "fused_" or ""
  std::string where;   // for the report
  Vec3 start;
  std::unique_ptr<scene::SdfGrid> exact;  // the exact floor's field (the fused room keeps its own)
  std::unique_ptr<ParticleSolver> solver(const SolverParams& p, int capacity) const {
    if (!exact) return solver_on_fused_room(p, capacity);
    auto s = std::make_unique<ParticleSolver>(p, capacity);
    s->set_scene(exact->view());
    return s;
  }
  // The floor's height at the start: the fused floor's zero crossing there.
  float height() const { return exact ? 0.0f : float(fused_floor_height(start.x, start.z)); }
};

Floor fused_floor() { return Floor{"fused_", "the fused floor seen at a slant", kFloorSeenAtASlant, nullptr}; }

// The exact floor's field spans the lane, and a metre up for the stack.
Floor exact_floor() {
  return Floor{"", "an exact floor", kFloorSeenAtASlant, exact_floor_field(Vec3{-1.3f, -0.1f, -0.4f}, Vec3{0.5f, 1.0f, 0.1f})};
}

// A box with friction 0.35 on a ramp: a ramp of angle theta is a floor under
// gravity tilted by theta (here down the lane), so the fused floor seen at a
// slant is the fused ramp. Below arctan 0.35 (19.3 degrees) it stays put;
// above, it slides at g (sin theta - 0.35 cos theta).
CaseResult incline(double degrees, const Floor& floor) {
  SolverParams p;
  const double th = degrees * M_PI / 180.0;
  p.gravity = kLaneDirection * float(kG * std::sin(th)) + Vec3{0, float(-kG * std::cos(th)), 0};
  p.scene_static_friction = p.scene_dynamic_friction = 0.35f;
  p.sleep_speed = 0.0f;
  auto s = floor.solver(p, 128);
  RigidDesc d;
  d.name = "box";
  d.local_points = box_points(Vec3{0.04f, 0.04f, 0.04f}, 2 * p.radius);
  d.pose = Rigid3{mat3_identity(), floor.start + Vec3{0, floor.height() + 0.04f, 0}};
  d.material.static_friction = d.material.dynamic_friction = 0.35f;
  const int obj = s->add_rigid(d);
  // Least-squares fit of x(t) = x0 + v0 t + a t^2 / 2 over the run.
  std::vector<double> ts, xs;
  for (int f = 1; f <= 60; ++f) {
    s->step(kFrame);
    ts.push_back(f * kFrame);
    xs.push_back(dot(s->rigid_pose(obj).t - floor.start, kLaneDirection));
  }
  double S[3][3] = {{0}}, B[3] = {0};
  for (std::size_t i = 0; i < ts.size(); ++i) {
    const double phi[3] = {1, ts[i], 0.5 * ts[i] * ts[i]};
    for (int r = 0; r < 3; ++r) {
      B[r] += phi[r] * xs[i];
      for (int c = 0; c < 3; ++c) S[r][c] += phi[r] * phi[c];
    }
  }
  // Solve the 3x3 normal equations (Cramer).
  auto det3 = [](double m[3][3]) {
    return m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
           m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
  };
  double M[3][3];
  std::copy(&S[0][0], &S[0][0] + 9, &M[0][0]);
  for (int r = 0; r < 3; ++r) M[r][2] = B[r];
  const double accel = det3(M) / det3(S);
  const double displacement = xs.back();
  const double mu = 0.35, expected = kG * (std::sin(th) - mu * std::cos(th));
  CaseResult r{floor.prefix + "incline_" + fmt(degrees, 4), {},
               "a box with friction 0.35 on a " + fmt(degrees, 4) + " degree ramp (" + floor.where +
                   " under tilted gravity)"};
  if (expected <= 0) {
    r.metrics.push_back({"distance slid in 1 s (stays put below arctan 0.35)", std::fabs(displacement), 1e-3, true, "m"});
  } else {
    r.metrics.push_back({"acceleration / g (sin t - 0.35 cos t) - 1", std::fabs(accel / expected - 1.0), 0.10, true, ""});
  }
  return r;
}

// A 10 cm box set down on the floor with friction mu on both surfaces, left
// to settle, then launched along it at 1.5 m/s, at 4, 6 and 12 substeps:
// Coulomb's stop is v^2 / (2 mu g) away after v / (mu g), whatever the step,
// and a cube with mu < 1 slides without tipping or turning. Launched from
// rest on the floor, not dropped onto it: a landing's impact takes its own
// share of the speed (mu times the speed of the fall, Coulomb's impulse).
CaseResult sliding(float mu, const Floor& floor) {
  CaseResult r{floor.prefix + "slide_mu" + fmt(mu, 2), {},
               "a 10 cm box settled on " + floor.where + ", then launched along it at 1.5 m/s, friction " +
                   fmt(mu, 2) + " on both surfaces, at 4, 6 and 12 substeps"};
  const double v0 = 1.5, coulomb_distance = v0 * v0 / (2 * mu * kG), coulomb_time = v0 / (mu * kG);
  std::vector<double> distances;
  for (int substeps : {4, 6, 12}) {
    SolverParams p;
    p.substeps = substeps;
    p.scene_static_friction = p.scene_dynamic_friction = mu;
    p.sleep_speed = 0;  // measured to the stop, not to the sleep threshold
    auto s = floor.solver(p, 1024);
    RigidDesc d;
    d.name = "box";
    d.local_points = box_points(Vec3{0.05f, 0.05f, 0.05f}, 2 * p.radius);
    d.material = Material{mu, mu, 500.0f};
    d.pose = Rigid3{mat3_identity(), floor.start + Vec3{0, 0.05f + 0.002f, 0}};
    const int settling = s->add_rigid(d);
    for (int f = 0; f < 30; ++f) s->step(kFrame);
    d.pose = s->rigid_pose(settling);
    s->remove(settling);
    d.velocity = kLaneDirection * float(v0);
    const int object = s->add_rigid(d);
    const ObjectInfo o = s->objects()[std::size_t(object)];
    const Vec3 start = centre(s->snapshot(), o.first, o.count);
    const double tilt0 = tilt_deg(d.pose), yaw0 = yaw_deg(d.pose);
    double tilt = 0, yaw = 0, stop_time = -1;
    // The stop falls between two frames: the time it comes is extrapolated
    // from the last two frames' speeds (the deceleration is constant).
    double speed_before = v0, speed_last = v0;
    Vec3 stop{};
    for (int f = 0; f < 240 && stop_time < 0; ++f) {
      s->step(kFrame);
      const Rigid3 pose = s->rigid_pose(object);
      tilt = std::max(tilt, std::fabs(tilt_deg(pose) - tilt0));
      yaw = std::max(yaw, std::fabs(yaw_deg(pose) - yaw0));
      const ParticleSnapshot snap = s->snapshot();
      const Vec3 v = mean_velocity(snap, o.first, o.count);
      const double speed = std::hypot(v.x, v.z);
      if (speed < 0.01) {
        const double decel = (speed_before - speed_last) / kFrame;
        stop_time = f * kFrame + (decel > 0 ? std::min(speed_last / decel, double(kFrame)) : double(kFrame));
        stop = centre(snap, o.first, o.count);
      }
      speed_before = speed_last, speed_last = speed;
    }
    const std::string at = " at " + std::to_string(substeps) + " substeps";
    if (stop_time < 0) {
      r.metrics.push_back(Metric{"came to a stop within 4 s" + at, 0.0, 1.0, false, "", ""});
      continue;
    }
    const double distance = std::hypot(double(stop.x - start.x), double(stop.z - start.z));
    distances.push_back(distance);
    r.metrics.push_back(bounded("|distance / Coulomb's - 1|" + at + " (" + fmt(distance, 3) + " m against " +
                                    fmt(coulomb_distance, 3) + ")",
                                std::fabs(distance / coulomb_distance - 1), 0.05));
    r.metrics.push_back(bounded("|time to stop / Coulomb's - 1|" + at + " (" + fmt(stop_time, 3) + " s against " +
                                    fmt(coulomb_time, 3) + ")",
                                std::fabs(stop_time / coulomb_time - 1), 0.05));
    r.metrics.push_back(bounded("largest tilt while sliding" + at, tilt, 2.0, "deg"));
    r.metrics.push_back(bounded("largest yaw while sliding" + at, yaw, 5.0, "deg"));
  }
  if (distances.size() > 1) {
    const auto [lo, hi] = std::minmax_element(distances.begin(), distances.end());
    r.metrics.push_back(bounded("spread of the stopping distances over the substeps, relative", (*hi - *lo) / *lo, 0.05));
  }
  return r;
}

// Ten 8 cm boxes stacked on the floor for 10 s: after settling into contact
// (sinking less than a radius) no box may drift by half a radius.
CaseResult stacked(const Floor& floor) {
  SolverParams p;
  auto s = floor.solver(p, 1024);
  const Vec3 base = floor.start + Vec3{0, floor.height(), 0};
  std::vector<int> ids;
  const int n_boxes = 10;
  for (int i = 0; i < n_boxes; ++i) {
    RigidDesc d;
    d.name = "box" + std::to_string(i);
    d.local_points = box_points(Vec3{0.04f, 0.04f, 0.04f}, 2 * p.radius);
    d.pose = Rigid3{mat3_identity(), base + Vec3{0, 0.04f + 0.08f * float(i), 0}};
    ids.push_back(s->add_rigid(d));
  }
  auto centres = [&] {
    std::vector<Vec3> c;
    for (int id : ids) c.push_back(s->rigid_pose(id).t);
    return c;
  };
  for (int f = 0; f < 30; ++f) s->step(kFrame);  // 0.5 s to settle into contact
  const std::vector<Vec3> settled = centres();
  double sink = 0;
  for (int i = 0; i < n_boxes; ++i)
    sink = std::max(sink, double(base.y + 0.04f + 0.08f * float(i) - settled[std::size_t(i)].y));
  double drift = 0;
  for (int f = 0; f < 570; ++f) {
    s->step(kFrame);
    if (f % 30 == 29) {
      const auto c = centres();
      for (int i = 0; i < n_boxes; ++i) drift = std::max(drift, double(norm(c[std::size_t(i)] - settled[std::size_t(i)])));
    }
  }
  CaseResult r{floor.prefix + "box_stack", {}, "10 boxes of 4x4x4 particles stacked on " + floor.where + " for 10 s"};
  r.metrics.push_back(bounded("drift of any box after settling", drift, 0.5 * p.radius, "m"));
  r.metrics.push_back(bounded("sink while settling", sink, p.radius, "m"));
  return r;
}

// A ball of 5 cm radius thrown along the floor at 2 m/s: a solid sphere
// rolls on with 5/7 of its speed once friction has spun it up, whatever the
// friction (which sets only how soon). On the exact floor that is held to 3%;
// on the fused one to at least 60% of the throw.
CaseResult rolling(const Floor& floor) {
  SolverParams p;
  auto s = floor.solver(p, 1024);
  RigidDesc d;
  d.name = "ball";
  d.local_points = sphere_points(0.05f, 2 * p.radius);
  d.collision_radius = 0.05f;
  d.pose = Rigid3{mat3_identity(), floor.start + Vec3{0, 0.05f + 0.02f, 0}};
  d.velocity = kLaneDirection * 2.0f;
  const int object = s->add_rigid(d);
  const ObjectInfo o = s->objects()[std::size_t(object)];
  for (int f = 0; f < 24; ++f) s->step(kFrame);  // 0.4 s: landed and spun up, still on the floor seen
  const Vec3 v = mean_velocity(s->snapshot(), o.first, o.count);
  const double kept = std::hypot(v.x, v.z) / 2.0;
  CaseResult r{floor.prefix + "rolling_ball", {},
               "a ball of 5 cm radius thrown along " + floor.where + " at 2 m/s, after 0.4 s"};
  if (floor.exact)
    r.metrics.push_back(bounded("|horizontal speed kept / (5/7) - 1| (kept " + fmt(kept, 3) + ")",
                                std::fabs(kept / (5.0 / 7.0) - 1), 0.03));
  else
    r.metrics.push_back(Metric{"horizontal speed kept (5/7 for a solid sphere)", kept, 0.6, false, "", ""});
  return r;
}

// A ball spinning at 40 rad/s with nothing to touch, for 1 s at 6 substeps
// (a ninth of a radian a substep): its angular momentum is conserved.
CaseResult free_spin() {
  SolverParams p;
  p.gravity = Vec3{0, 0, 0};
  p.sleep_speed = 0;
  ParticleSolver s(p, 1024);
  RigidDesc d;
  d.name = "ball";
  d.local_points = sphere_points(0.05f, 2 * p.radius);
  d.collision_radius = 0.05f;
  d.pose = Rigid3{mat3_identity(), Vec3{0, 1, 0}};
  const float spin = 40.0f;
  d.angular_velocity = Vec3{0.6f, 0.0f, 0.8f} * spin;
  const int object = s.add_rigid(d);
  const ObjectInfo o = s.objects()[std::size_t(object)];
  for (int f = 0; f < 60; ++f) s.step(kFrame);
  const ParticleSnapshot snap = s.snapshot();
  const Vec3 c = centre(snap, o.first, o.count), vc = mean_velocity(snap, o.first, o.count);
  // The angular velocity that carries the particles' angular momentum.
  Vec3 angular{0, 0, 0};
  Mat3 inertia{{0, 0, 0, 0, 0, 0, 0, 0, 0}};
  for (int i = o.first; i < o.first + o.count; ++i) {
    const Vec3 q = snap.positions[std::size_t(i)] - c;
    angular += cross(q, snap.velocities[std::size_t(i)] - vc);
    add_point_inertia(inertia, q, 1.0f);
  }
  Mat3 inv;
  const Vec3 w = inverse_symmetric(inertia, inv) ? inv * angular : Vec3{0, 0, 0};
  CaseResult r{"free_spin", {}, "a ball of 5 cm radius spinning at 40 rad/s with nothing to touch, 1 s at 6 substeps"};
  r.metrics.push_back(bounded("|angular velocity after 1 s - at the start| / at the start",
                              double(norm(w - d.angular_velocity)) / spin, 0.01));
  return r;
}

// How far a point lies outside a rigid body: for a ball, outside its
// collision radius; for a box or a mesh, outside the union of its particles'
// cells (the cubes of one lattice spacing the particles tile the shape with,
// which are the faces fluid and cloth meet). Negative inside.
struct BodyShape {
  float ball_radius = 0.0f;    // > 0: a ball
  std::vector<Vec3> cells;     // their centres, body frame
  float half = 0.0f;           // half a cell's side
};
double outside(const BodyShape& b, const Rigid3& pose, Vec3 p) {
  const Vec3 q = transpose(pose.R) * (p - pose.t);
  if (b.ball_radius > 0.0f) return double(norm(q)) - b.ball_radius;
  double nearest = 1e30;
  for (const Vec3& c : b.cells) {
    const Vec3 e{std::fabs(q.x - c.x) - b.half, std::fabs(q.y - c.y) - b.half, std::fabs(q.z - c.z) - b.half};
    const Vec3 out{std::max(e.x, 0.0f), std::max(e.y, 0.0f), std::max(e.z, 0.0f)};
    nearest = std::min(nearest, double(norm(out)) + std::min(0.0, double(std::max({e.x, e.y, e.z}))));
  }
  return nearest;
}

enum class Drapee { Box, Ball, Mesh };

// A tent of 20 x 12 x 20 cm: a closed triangle mesh, a prism with a ridge
// along z, standing on its base (the body frame's y = 0).
std::vector<Vec3> tent_points(float spacing) {
  const float w = 0.1f, h = 0.12f, l = 0.1f;
  const std::vector<Vec3> v{{-w, 0, -l}, {w, 0, -l}, {0, h, -l}, {-w, 0, l}, {w, 0, l}, {0, h, l}};
  const std::vector<std::array<int, 3>> t{{0, 2, 1}, {3, 4, 5}, {1, 2, 5}, {1, 5, 4},
                                          {0, 3, 5}, {0, 5, 2}, {0, 1, 4}, {0, 4, 3}};
  return mesh_points(v, t, spacing);
}

// A 40 cm sheet dropped on a body resting on the fused floor: no cloth
// particle may ever come closer to the body's surface than its radius less
// 1 mm (the two touching surfaces).
CaseResult draped(Drapee kind) {
  SolverParams p;
  auto s = solver_on_fused_room(p, 2048);
  RigidDesc body;
  const float spacing = 2 * p.radius;
  BodyShape shape;
  float base = 0.0f, top = 0.0f;  // the body frame's lowest and highest reach above its origin
  if (kind == Drapee::Ball) {
    body.name = "ball";
    body.local_points = sphere_points(0.08f, spacing);
    body.collision_radius = shape.ball_radius = 0.08f;
    base = -0.08f, top = 0.08f;
  } else {
    body.name = kind == Drapee::Box ? "box" : "tent";
    body.local_points = kind == Drapee::Box ? box_points(Vec3{0.08f, 0.08f, 0.08f}, spacing) : tent_points(spacing);
    shape.cells = body.local_points;
    shape.half = p.radius;
    base = 1e9f, top = -1e9f;
    for (const Vec3& q : body.local_points) base = std::min(base, q.y - p.radius), top = std::max(top, q.y + p.radius);
  }
  const Vec3 where = kFloorSeenAtASlant + Vec3{0.2f, 0, 0};  // the sheet's fall stays on the floor seen
  body.pose = Rigid3{mat3_identity(), where + Vec3{0, 0.005f - base, 0}};
  const int b = s->add_rigid(body);
  for (int f = 0; f < 30; ++f) s->step(kFrame);  // the body settles first
  ClothDesc c;
  c.name = "sheet";
  c.nu = c.nv = 21;
  c.origin = where + Vec3{-0.2f, top - base + 0.1f, -0.2f};
  c.edge_u = Vec3{0.4f, 0, 0};
  c.edge_v = Vec3{0, 0, 0.4f};
  const int cloth = s->add_cloth(c);
  const ObjectInfo co = s->objects()[std::size_t(cloth)];
  double closest = 1e9;
  for (int f = 0; f < 180; ++f) {
    s->step(kFrame);
    const Rigid3 pose = s->rigid_pose(b);
    const ParticleSnapshot snap = s->snapshot();
    for (int i = co.first; i < co.first + co.count; ++i)
      closest = std::min(closest, outside(shape, pose, snap.positions[std::size_t(i)]));
  }
  const char* names[] = {"fused_cloth_over_box", "fused_cloth_over_ball", "fused_cloth_over_mesh"};
  const char* bodies[] = {"16 cm box", "ball of 8 cm radius", "20 x 12 x 20 cm tent (a closed triangle mesh)"};
  CaseResult r{names[int(kind)], {},
               std::string("a 40 cm sheet dropped on a ") + bodies[int(kind)] + " resting on the fused floor, 3 s"};
  r.metrics.push_back(Metric{"closest any cloth particle came to the body's surface, every frame", closest,
                             double(p.radius) - 0.001, false, "m", ""});
  return r;
}

// A 10 cm block of water dropped 20 cm onto the fused floor: it must come to
// rest as a puddle, and nothing in it may move faster than the fall gives.
CaseResult puddle() {
  SolverParams p;
  auto s = solver_on_fused_room(p, 4096);
  const float spacing = fluid_spacing(p);
  FluidDesc f;
  f.name = "water";
  const Vec3 lo = kFloorSeenAtASlant + Vec3{0.05f, 0.2f, -0.05f};  // room to spread on the floor seen
  f.positions = fluid_block_points(lo, lo + Vec3{0.1f, 0.1f, 0.1f}, spacing);
  s->add_fluid(f);
  const double fall_speed = std::sqrt(2 * kG * (lo.y + 0.1));
  double fastest = 0, rms = 0;
  int below = 0;
  for (int frame = 0; frame < 180; ++frame) {
    s->step(kFrame);
    const ParticleSnapshot snap = s->snapshot();
    double v2 = 0;
    for (const Vec3& v : snap.velocities) fastest = std::max(fastest, double(norm(v))), v2 += double(dot(v, v));
    rms = std::sqrt(v2 / double(snap.velocities.size()));
    below = int(std::count_if(snap.positions.begin(), snap.positions.end(), [](Vec3 q) { return q.y < -0.05f; }));
  }
  CaseResult r{"fused_puddle", {},
               "a 10 cm block of water (" + std::to_string(f.positions.size()) + " particles) dropped 20 cm onto the "
               "fused floor, 3 s"};
  r.metrics.push_back(bounded("particles that left the floor (5 cm below it) after 3 s", below, 0));
  r.metrics.push_back(bounded("rms speed after 3 s", rms, 0.01, "m/s"));
  r.metrics.push_back(bounded("fastest particle / the fall's speed (" + fmt(fall_speed, 3) + " m/s)",
                              fastest / fall_speed, 1.2));
  return r;
}

}  // namespace

std::vector<Case> exact_floor_cases() {
  return {
      {"incline_11.25", "validation", [] { return incline(11.25, exact_floor()); }},
      {"incline_22.5", "validation", [] { return incline(22.5, exact_floor()); }},
      {"incline_33.75", "validation", [] { return incline(33.75, exact_floor()); }},
      {"slide_mu0.2", "validation", [] { return sliding(0.2f, exact_floor()); }},
      {"slide_mu0.5", "validation", [] { return sliding(0.5f, exact_floor()); }},
      {"rolling_ball", "validation", [] { return rolling(exact_floor()); }},
      {"box_stack", "validation", [] { return stacked(exact_floor()); }},
      {"free_spin", "validation", free_spin},
  };
}

std::vector<Case> fused_scene_cases() {
  return {
      {"fused_resting_box", "fused",
       [] { return resting(false, kFloorSeenAtASlant, "fused_resting_box", "where it is seen at a slant"); }},
      {"fused_resting_box_seen_from_above", "fused",
       [] { return resting(false, kFloorSeenFromAbove, "fused_resting_box_seen_from_above", "where it is seen from above"); }},
      {"fused_resting_ball", "fused",
       [] { return resting(true, kFloorSeenAtASlant, "fused_resting_ball", "where it is seen at a slant"); }},
      {"fused_incline_11.25", "fused", [] { return incline(11.25, fused_floor()); }},
      {"fused_incline_22.5", "fused", [] { return incline(22.5, fused_floor()); }},
      {"fused_incline_33.75", "fused", [] { return incline(33.75, fused_floor()); }},
      {"fused_slide_mu0.2", "fused", [] { return sliding(0.2f, fused_floor()); }},
      {"fused_slide_mu0.5", "fused", [] { return sliding(0.5f, fused_floor()); }},
      {"fused_slide_mu0.8", "fused", [] { return sliding(0.8f, fused_floor()); }},
      {"fused_rolling_ball", "fused", [] { return rolling(fused_floor()); }},
      {"fused_box_stack", "fused", [] { return stacked(fused_floor()); }},
      {"fused_cloth_over_box", "fused", [] { return draped(Drapee::Box); }},
      {"fused_cloth_over_ball", "fused", [] { return draped(Drapee::Ball); }},
      {"fused_cloth_over_mesh", "fused", [] { return draped(Drapee::Mesh); }},
      {"fused_puddle", "fused", puddle},
  };
}

}  // namespace arsim::validate
