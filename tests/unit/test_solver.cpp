// The solver's scheduling and bookkeeping: only the stages a scene calls for
// run, cost follows the particles present rather than the capacity, sleeping
// scenes cost a wake test, and bad input is refused with the field named.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <memory>

#include "core/fixed16.h"
#include "scene/sdf_grid.h"
#include "solver/shapes.h"
#include "solver/solver.h"
#include "synthetic/room.h"

using namespace arsim;
using namespace arsim::solver;

namespace {

std::unique_ptr<scene::SdfGrid> floor_grid() {
  synthetic::SceneBuilder b;
  const int m = b.material(Vec3{0.5f, 0.5f, 0.5f});
  b.begin_group();
  b.add(synthetic::Shape::Box, Vec3{0, -0.5f, 0}, Vec3{5, 0.5f, 5}, m);
  b.end_group(false);
  return std::make_unique<scene::SdfGrid>(b.scene(), Int3{60, 40, 60}, 0.01f, Vec3{-0.3f, -0.1f, -0.3f}, 0.03f);
}

RigidDesc box_at(Vec3 c, float radius) {
  RigidDesc d;
  d.name = "box";
  d.local_points = box_points(Vec3{0.04f, 0.04f, 0.04f}, 2 * radius);
  d.pose = Rigid3{mat3_identity(), c};
  return d;
}

bool has_stage_prefix(const StepStats& s, const std::string& prefix) {
  for (const auto& st : s.stages)
    if (st.name.rfind(prefix, 0) == 0 && st.launches > 0) return true;
  return false;
}

}  // namespace

TEST(SolverSchedule, RigidOnlySceneLaunchesNoFluidOrClothStage) {
  auto grid = floor_grid();
  SolverParams p;
  ParticleSolver s(p, 1000);
  s.set_scene(grid->view());
  s.add_rigid(box_at(Vec3{0, 0.05f, 0}, p.radius));
  s.add_rigid(box_at(Vec3{0.02f, 0.15f, 0}, p.radius));
  s.step(1.0f / 60.0f);
  const StepStats& st = s.last_stats();
  EXPECT_FALSE(has_stage_prefix(st, "fluid"));
  EXPECT_FALSE(has_stage_prefix(st, "cloth"));
  EXPECT_GT(st.launches("rigid_shape_matching"), 0);
  EXPECT_GT(st.launches("particle_contacts"), 0);  // two bodies: they may touch
  EXPECT_GT(st.launches("scene_contacts"), 0);
}

TEST(SolverSchedule, OneBodyNeedsNoNeighbourSearch) {
  auto grid = floor_grid();
  SolverParams p;
  ParticleSolver s(p, 1000);
  s.set_scene(grid->view());
  s.add_rigid(box_at(Vec3{0, 0.05f, 0}, p.radius));
  s.step(1.0f / 60.0f);
  EXPECT_EQ(s.last_stats().launches("particle_contacts"), 0);
}

TEST(SolverSchedule, FluidSceneRunsTheDensityStages) {
  SolverParams p;
  ParticleSolver s(p, 1000);
  FluidDesc f;
  f.name = "drop";
  const float sp = s.fluid_spacing();
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 5; ++j)
      for (int k = 0; k < 5; ++k) f.positions.push_back(Vec3{i * sp, 1.0f + j * sp, k * sp});
  s.add_fluid(f);
  s.step(1.0f / 60.0f);
  EXPECT_EQ(s.last_stats().launches("fluid_density"), 2 * p.substeps * p.iterations);
  EXPECT_FALSE(has_stage_prefix(s.last_stats(), "rigid"));
}

TEST(SolverSchedule, ARemovedFluidTakesItsStagesWithIt) {
  auto grid = floor_grid();
  SolverParams p;
  ParticleSolver s(p, 2000);
  s.set_scene(grid->view());
  FluidDesc f;
  f.name = "drop";
  const float sp = s.fluid_spacing();
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 5; ++j)
      for (int k = 0; k < 5; ++k) f.positions.push_back(Vec3{i * sp, 0.5f + j * sp, k * sp});
  const int fluid = s.add_fluid(f);
  const int box = s.add_rigid(box_at(Vec3{0.3f, 0.05f, 0}, p.radius));
  s.step(1.0f / 60.0f);
  EXPECT_GT(s.last_stats().launches("fluid_density"), 0);
  const ParticleSnapshot before = s.snapshot();
  const int box_first = s.objects()[box].first, box_count = s.objects()[box].count;
  s.remove(fluid);
  EXPECT_TRUE(s.objects()[fluid].removed);
  EXPECT_EQ(s.objects()[fluid].count, 0);
  // The fluid's 125 slots are free; the box moved down to the front, as it was.
  EXPECT_EQ(s.particle_count(), box_count);
  EXPECT_EQ(s.objects()[box].first, 0);
  const ParticleSnapshot after = s.snapshot();
  for (int i = 0; i < box_count; ++i) {
    EXPECT_EQ(after.positions[std::size_t(i)].y, before.positions[std::size_t(box_first + i)].y);
    EXPECT_EQ(after.phases[std::size_t(i)], before.phases[std::size_t(box_first + i)]);
  }
  for (int i = 0; i < 5; ++i) s.step(1.0f / 60.0f);
  EXPECT_FALSE(has_stage_prefix(s.last_stats(), "fluid"));
  EXPECT_GT(s.last_stats().launches("rigid_shape_matching"), 0);  // the box goes on
  EXPECT_EQ(s.last_stats().objects, 1);
  EXPECT_THROW(s.remove(fluid), std::invalid_argument);
  EXPECT_THROW(s.remove(7), std::invalid_argument);
  s.remove(box);
  EXPECT_EQ(s.particle_count(), 0);
  s.step(1.0f / 60.0f);
  EXPECT_EQ(s.last_stats().total_launches(), s.last_stats().launches("sleep") + s.last_stats().launches("count_retired"))
      << "nothing left to simulate";
}

TEST(SolverSchedule, CostFollowsParticlesPresentNotCapacity) {
  auto grid = floor_grid();
  SolverParams p;
  auto run = [&](int capacity) {
    ParticleSolver s(p, capacity);
    s.set_scene(grid->view());
    s.add_rigid(box_at(Vec3{0, 0.05f, 0}, p.radius));
    s.add_rigid(box_at(Vec3{0.02f, 0.15f, 0}, p.radius));
    s.step(1.0f / 60.0f);
    return std::make_pair(s.last_stats().total_launches(), s.last_stats().total_items());
  };
  const auto small = run(200), large = run(2000000);
  EXPECT_EQ(small.first, large.first);
  EXPECT_EQ(small.second, large.second);  // the same elements processed, whatever the capacity
  EXPECT_LT(small.second, 200000);
}

TEST(SolverSchedule, EverythingAsleepCostsOnlyTheWakeTest) {
  auto grid = floor_grid();
  SolverParams p;
  p.sleep_frames = 5;
  ParticleSolver s(p, 1000);
  s.set_scene(grid->view());
  s.add_rigid(box_at(Vec3{0, 0.04f, 0}, p.radius));  // resting on the floor
  int frames = 0;
  while (s.last_stats().asleep_objects == 0 && frames < 200) s.step(1.0f / 60.0f), ++frames;
  ASSERT_LT(frames, 200) << "the resting box never fell asleep";
  s.step(1.0f / 60.0f);
  const StepStats& st = s.last_stats();
  for (const auto& stage : st.stages)
    EXPECT_TRUE(stage.name == "wake_test" || stage.launches == 0) << "stage " << stage.name << " launched while asleep";
  EXPECT_EQ(st.total_launches(), 1);  // the wake test, nothing else
  EXPECT_EQ(st.launches("wake_test"), 1);
  // A body dropped onto it wakes it.
  s.add_rigid(box_at(Vec3{0, 0.2f, 0}, p.radius));
  bool woke = false;
  for (int f = 0; f < 30; ++f) {
    s.step(1.0f / 60.0f);
    woke = woke || !s.objects()[0].asleep;
  }
  EXPECT_TRUE(woke) << "the sleeping box did not wake when another landed on it";
}

// f() must throw std::invalid_argument whose message names `field`.
template <class F>
void expect_refused(F f, const std::string& field) {
  try {
    f();
    ADD_FAILURE() << "accepted; expected a refusal naming " << field;
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
  }
}

namespace {

// A scene of every kind: a box spawned half into another (the stabilisation
// passes loop), a pinned sheet and a block of water over a floor, and with
// with_ball a ball. A ball sums the particles' pushes on it with atomic adds
// (as the sheet's aerodynamics do its forces), whose order the device does
// not keep from one run to the next.
void populate(ParticleSolver& s, float radius, bool with_ball) {
  s.add_rigid(box_at(Vec3{0, 0.05f, 0}, radius));
  s.add_rigid(box_at(Vec3{0.02f, 0.07f, 0}, radius));  // deep in the first: several passes
  if (with_ball) {
    RigidDesc ball = box_at(Vec3{-0.05f, 0.3f, 0.05f}, radius);
    ball.name = "ball";
    ball.local_points = sphere_points(0.03f, 2 * radius);
    ball.collision_radius = 0.03f;
    s.add_rigid(ball);
  }
  ClothDesc c;
  c.name = "napkin";
  c.origin = Vec3{-0.1f, 0.2f, -0.1f};
  c.edge_u = Vec3{0.2f, 0, 0};
  c.edge_v = Vec3{0, 0, 0.2f};
  c.nu = c.nv = 12;
  c.pinned = {0, 11};
  s.add_cloth(c);
  FluidDesc f;
  f.name = "water";
  f.positions = fluid_block_points(Vec3{0.1f, 0.02f, -0.1f}, Vec3{0.18f, 0.1f, -0.02f}, s.fluid_spacing());
  s.add_fluid(f);
}

// Steps one solver launch by launch (stage timers on) and one replaying
// each frame captured from the one before, and checks that their particles
// are the same to the bit after every frame, and the replays.
void replay_against_direct(const SolverParams& p, bool with_ball) {
  auto grid = floor_grid();
  ParticleSolver direct(p, 4000), replayed(p, 4000);
  direct.set_stage_timers(true);
  for (ParticleSolver* s : {&direct, &replayed}) {
    s->set_scene(grid->view());
    populate(*s, p.radius, with_ball);
  }
  int replays = 0;
  for (int f = 0; f < 40; ++f) {
    direct.step(1.0f / 60.0f);
    replayed.step(1.0f / 60.0f);
    EXPECT_FALSE(direct.last_stats().replayed);
    if (replayed.last_stats().replayed) {
      ++replays;
      // A replayed frame is one graph launch and the copies of what the
      // host reads back, whatever the scene.
      EXPECT_LE(replayed.last_stats().host_launches, 10) << "frame " << f;
      // The same kernels, but for the stabilisation passes: the graph holds
      // their loop's body once, however many times the device runs it.
      for (const StageStat& st : replayed.last_stats().stages)
        if (st.name != "particle_stabilise")
          EXPECT_EQ(st.launches, direct.last_stats().launches(st.name)) << st.name << ", frame " << f;
    }
    const ParticleSnapshot a = direct.snapshot(), b = replayed.snapshot();
    ASSERT_EQ(a.positions.size(), b.positions.size());
    for (std::size_t i = 0; i < a.positions.size(); ++i) {
      EXPECT_EQ(std::memcmp(&a.positions[i], &b.positions[i], sizeof(Vec3)), 0) << "frame " << f << ", particle " << i;
      EXPECT_EQ(std::memcmp(&a.velocities[i], &b.velocities[i], sizeof(Vec3)), 0) << "frame " << f << ", particle " << i;
      EXPECT_EQ(a.phases[i], b.phases[i]) << "frame " << f << ", particle " << i;
      if (::testing::Test::HasFailure()) return;
    }
  }
  // The first frame runs launch by launch (its buffers take their sizes),
  // the second captures; a frame whose shape changes (an object falls
  // asleep) runs launch by launch again.
  EXPECT_GE(replays, 30);
  // With its stages timed a frame reports where its time went.
  EXPECT_TRUE(direct.last_stats().timed);
  double timed_ms = 0.0;
  for (const StageStat& st : direct.last_stats().stages) timed_ms += st.ms;
  EXPECT_GT(timed_ms, 0.0);
}

}  // namespace

TEST(SolverFrame, AReplayedFrameDoesWhatItsLaunchesDidOneByOne) {
  // The state must be the same to the bit, frame after frame: a replay
  // re-runs the recorded launches on the buffers they were recorded with.
  SolverParams p;
  p.air_density = 0.0f;
  replay_against_direct(p, false);
}

TEST(SolverFrame, ABallAndAirReplayAsTheirLaunchesRunOneByOne) {
  // Also where many threads add into one sum (a ball's push back from the
  // particles on it, a cloth vertex's share of its triangles' air forces):
  // the sums do not depend on the order the threads arrive in.
  SolverParams p;
  replay_against_direct(p, true);
}

TEST(SolverFrame, ChangesThatReshapeAFrameAreNotReplayedFromTheOldOne) {
  auto grid = floor_grid();
  SolverParams p;
  ParticleSolver s(p, 4000);
  s.set_scene(grid->view());
  const int box = s.add_rigid(box_at(Vec3{0, 0.05f, 0}, p.radius));
  s.step(1.0f / 60.0f);
  EXPECT_FALSE(s.last_stats().replayed);  // first of its shape
  s.step(1.0f / 60.0f);
  EXPECT_TRUE(s.last_stats().replayed);
  // A new object, new parameters, another dt, a removal: each frame after
  // the change runs launch by launch, and the next one replays it.
  auto expect_fresh_then_replayed = [&](const char* what, float dt) {
    s.step(dt);
    EXPECT_FALSE(s.last_stats().replayed) << what;
    s.step(dt);
    EXPECT_TRUE(s.last_stats().replayed) << what;
  };
  const int dropped = s.add_rigid(box_at(Vec3{0.2f, 0.3f, 0}, p.radius));
  expect_fresh_then_replayed("an added box", 1.0f / 60.0f);
  SolverParams q = p;
  q.gravity = Vec3{0, -5.0f, 0};
  s.set_params(q);
  expect_fresh_then_replayed("new parameters", 1.0f / 60.0f);
  expect_fresh_then_replayed("another dt", 1.0f / 30.0f);
  s.remove(box);
  expect_fresh_then_replayed("a removed box", 1.0f / 30.0f);
  // The same scene view again (a fused volume updated in place) keeps it.
  s.set_scene(grid->view());
  s.step(1.0f / 30.0f);
  EXPECT_TRUE(s.last_stats().replayed);
  // Replayed frames move the dropped box as gravity says: it falls onto the
  // floor and rests there, its centre half its 8 cm side up.
  for (int f = 0; f < 30; ++f) s.step(1.0f / 30.0f);
  EXPECT_NEAR(s.rigid_pose(dropped).t.y, 0.04f, 0.003f);
}

TEST(SolverInput, InvalidParametersAreRefusedNamingTheField) {
  SolverParams zero_radius;
  zero_radius.radius = 0.0f;
  expect_refused([&] { ParticleSolver s(zero_radius, 10); }, "radius");
  SolverParams no_iterations;
  no_iterations.iterations = 0;
  expect_refused([&] { ParticleSolver s(no_iterations, 10); }, "iterations");
  SolverParams no_stretch;
  no_stretch.cloth_stretch_passes = 0;
  expect_refused([&] { ParticleSolver s(no_stretch, 10); }, "cloth_stretch_passes");
  SolverParams negative_fluid_friction;
  negative_fluid_friction.fluid.scene_friction = -0.5f;
  expect_refused([&] { ParticleSolver s(negative_fluid_friction, 10); }, "fluid.scene_friction");

  ParticleSolver s(SolverParams{}, 100);
  RigidDesc negative_mass = box_at(Vec3{0, 1, 0}, 0.01f);
  negative_mass.material.density = -1.0f;
  expect_refused([&] { s.add_rigid(negative_mass); }, "density");
  RigidDesc nan_point = box_at(Vec3{0, 1, 0}, 0.01f);
  nan_point.local_points[3].y = std::numeric_limits<float>::quiet_NaN();
  expect_refused([&] { s.add_rigid(nan_point); }, "local_points");
  RigidDesc too_big = box_at(Vec3{0, 1, 0}, 0.01f);
  too_big.local_points = box_points(Vec3{0.1f, 0.1f, 0.1f}, 0.02f);  // 1000 particles into a capacity of 100
  expect_refused([&] { s.add_rigid(too_big); }, "capacity");
  RigidDesc nan_ball = box_at(Vec3{0, 1, 0}, 0.01f);
  nan_ball.collision_radius = std::numeric_limits<float>::quiet_NaN();
  expect_refused([&] { s.add_rigid(nan_ball); }, "collision_radius");
  ClothDesc bad_pin;
  bad_pin.pinned = {10000};
  expect_refused([&] { s.add_cloth(bad_pin); }, "pinned");
  EXPECT_EQ(s.particle_count(), 0);  // nothing half-added
  expect_refused([&] { s.step(std::numeric_limits<float>::quiet_NaN()); }, "dt");
}

TEST(SolverInput, ParticlesLeavingTheBoundsAreRetiredNotLost) {
  SolverParams p;
  p.bounds_min = Vec3{-1, -1, -1};
  p.bounds_max = Vec3{1, 1, 1};
  ParticleSolver s(p, 100);
  RigidDesc d = box_at(Vec3{0.9f, 0, 0}, p.radius);
  d.velocity = Vec3{5, 0, 0};
  s.add_rigid(d);
  for (int f = 0; f < 10; ++f) s.step(1.0f / 60.0f);
  EXPECT_EQ(s.last_stats().retired_particles, s.particle_count());
  for (const Vec3& q : s.snapshot().positions) EXPECT_TRUE(std::isfinite(q.x) && std::isfinite(q.y));
}

TEST(SolverReadout, TheDeviceReadoutIsWhatTheHostWouldMakeOfTheParticles) {
  // The stream's readout against the same made on the host from a snapshot:
  // the live particles' bounds, 16-bit steps over a box (core/fixed16.h) and
  // the runs of one object, kind and retired flag.
  auto grid = floor_grid();
  SolverParams p;
  p.bounds_min = Vec3{-1, -1, -1};
  p.bounds_max = Vec3{1, 1, 1};
  ParticleSolver s(p, 4000);
  s.set_scene(grid->view());
  populate(s, p.radius, true);
  RigidDesc thrown = box_at(Vec3{0.3f, 0.3f, 0}, p.radius);
  thrown.velocity = Vec3{10.0f, 0, 0};  // out of the bounds in a few frames: retired
  s.add_rigid(thrown);
  for (int f = 0; f < 20; ++f) s.step(1.0f / 60.0f);
  ASSERT_GT(s.last_stats().retired_particles, 0);
  const ParticleSnapshot snap = s.snapshot();
  const std::size_t n = snap.positions.size();

  const float inf = std::numeric_limits<float>::infinity();
  Vec3 want_lo{inf, inf, inf}, want_hi{-inf, -inf, -inf};
  for (std::size_t i = 0; i < n; ++i) {
    if (snap.phases[i] & kPhaseRetired) continue;
    const Vec3 q = snap.positions[i];
    want_lo = Vec3{std::min(want_lo.x, q.x), std::min(want_lo.y, q.y), std::min(want_lo.z, q.z)};
    want_hi = Vec3{std::max(want_hi.x, q.x), std::max(want_hi.y, q.y), std::max(want_hi.z, q.z)};
  }
  Vec3 lo, hi;
  ASSERT_TRUE(s.live_bounds(lo, hi));
  EXPECT_EQ(lo.x, want_lo.x);
  EXPECT_EQ(lo.y, want_lo.y);
  EXPECT_EQ(lo.z, want_lo.z);
  EXPECT_EQ(hi.x, want_hi.x);
  EXPECT_EQ(hi.y, want_hi.y);
  EXPECT_EQ(hi.z, want_hi.z);

  // A box around the scene: retired particles far outside clamp to its ends.
  const Vec3 box_lo{-0.5f, -0.1f, -0.5f}, box_hi{0.5f, 0.6f, 0.5f};
  const Vec3 scale{kFixed16Steps / (box_hi.x - box_lo.x), kFixed16Steps / (box_hi.y - box_lo.y),
                   kFixed16Steps / (box_hi.z - box_lo.z)};
  std::vector<uint16_t> steps;
  s.quantised_positions(box_lo, scale, steps);
  ASSERT_EQ(steps.size(), 3 * n);
  int off_by_one = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3 q = snap.positions[i];
    const uint16_t want[3] = {fixed16_step(q.x, box_lo.x, scale.x), fixed16_step(q.y, box_lo.y, scale.y),
                              fixed16_step(q.z, box_lo.z, scale.z)};
    for (int a = 0; a < 3; ++a) {
      // The device may fuse the multiply and add: a value on a half step
      // rounds either way.
      const int diff = std::abs(int(steps[3 * i + std::size_t(a)]) - int(want[a]));
      EXPECT_LE(diff, 1) << "particle " << i << ", axis " << a;
      off_by_one += diff;
    }
  }
  EXPECT_LT(off_by_one, int(n) / 100 + 1);

  std::vector<ParticleRun> want_runs;
  const uint32_t label_bits = kPhaseObjectMask | kPhaseFluid | kPhaseRigid | kPhaseCloth | kPhaseRetired;
  for (std::size_t i = 0; i < n; ++i) {
    const uint32_t label = snap.phases[i] & label_bits;
    if (want_runs.empty() || want_runs.back().label != label) want_runs.push_back(ParticleRun{label, 0});
    ++want_runs.back().count;
  }
  const std::vector<ParticleRun> runs = s.particle_runs();
  ASSERT_EQ(runs.size(), want_runs.size());
  for (std::size_t r = 0; r < runs.size(); ++r) {
    EXPECT_EQ(runs[r].label, want_runs[r].label) << r;
    EXPECT_EQ(runs[r].count, want_runs[r].count) << r;
  }
  EXPECT_GE(runs.size(), 6u);  // five objects and the thrown box's retired run at least
}
