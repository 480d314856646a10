// arsim-bench-solver: what the particle solver's accuracy costs in time.
//   --workloads   the seed work's table: fluid 10,000 particles, cloth 40x40, 4 rigid bodies of 4x4x4
//   --sweep       a fluid tank at rest: density error against iterations x substeps
//   --scaling     fluid from --min-particles (10^4) to --max-particles, x10 a step
// Prints a Markdown table per part and writes all results as JSON (--json).
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <memory>
#include <string>

#include "core/backend.h"
#include "core/stage_timer.h"
#include "scene/sdf_grid.h"
#include "solver/shapes.h"
#include "solver/solver.h"
#include "synthetic/room.h"

using namespace arsim;
using namespace arsim::solver;

namespace {

constexpr float kFrame = 1.0f / 60.0f;

std::unique_ptr<scene::SdfGrid> tank(Vec3 half, float voxel) {
  synthetic::SceneBuilder b;
  const int m = b.material(Vec3{0.5f, 0.5f, 0.5f});
  b.begin_group();
  b.add(synthetic::Shape::RoomInterior, Vec3{0, half.y, 0}, half, m);
  b.end_group(false);
  const Vec3 lo{-half.x - 0.05f, -0.05f, -half.z - 0.05f};
  const Int3 dims{int(std::ceil((2 * half.x + 0.1f) / voxel)), int(std::ceil((2 * half.y + 0.1f) / voxel)),
                  int(std::ceil((2 * half.z + 0.1f) / voxel))};
  return std::make_unique<scene::SdfGrid>(b.scene(), dims, voxel, lo, 3 * voxel);
}

// A block of fluid filling the tank's footprint up to `height`.
FluidDesc block(const ParticleSolver& s, Vec3 half, float height, float radius) {
  FluidDesc f;
  f.name = "water";
  const float sp = s.fluid_spacing(), m = radius - 0.5f * sp;
  f.positions = fluid_block_points(Vec3{-half.x + m, m, -half.z + m}, Vec3{half.x - m, height, half.z - m}, sp);
  return f;
}

struct Timing {
  double median_ms = 0;
  int particles = 0;
  StepStats last;   // the last timed frame's
  StepStats timed;  // with --stages: one more frame, its stages timed
};

// --launch-by-launch: every frame runs its launches one by one (stage timers
// on), each in its NVTX range, for profilers that pick kernels by those
// ranges: a replayed graph's kernels carry none.
bool g_launch_by_launch = false;

// A frame's time is from step() until the frame is done on the device
// (last_stats() waits for it): step() itself returns once it is launched.
Timing time_frames(ParticleSolver& s, int warmup, int frames, bool stages = false) {
  if (g_launch_by_launch) s.set_stage_timers(true);
  for (int f = 0; f < warmup; ++f) s.step(kFrame);
  s.last_stats();
  std::vector<double> ms;
  for (int f = 0; f < frames; ++f) {
    const auto t0 = std::chrono::steady_clock::now();
    s.step(kFrame);
    s.last_stats();
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  Timing t{median(ms), s.particle_count(), s.last_stats(), {}};
  if (stages) {
    s.set_stage_timers(true);
    s.step(kFrame);
    t.timed = s.last_stats();
    s.set_stage_timers(g_launch_by_launch);
  }
  return t;
}

// One row of the workloads table: the frame's median time, what the host
// issued (a replayed frame: one graph launch and the copies of what it
// reads back), the kernels the frame ran, and the cost of one particle
// through one constraint iteration (particles x substeps x iterations a
// frame), the unit SPH solvers quote.
void report_workload(const char* name, const ParticleSolver& s, const Timing& t, const char* seed_ms,
                     std::string& stage_notes, nlohmann::json& out) {
  const double iterations = double(t.particles) * s.params().substeps * s.params().iterations;
  const double us_per_iteration = 1e3 * t.median_ms / iterations;
  std::printf("| %s | %d | %.2f | %d%s | %d | %.3f | %.1f | %s |\n", name, t.particles, t.median_ms,
              t.last.host_launches, t.last.replayed ? " (replayed)" : "", t.last.total_launches(), us_per_iteration,
              iterations / (1e3 * t.median_ms), seed_ms);
  nlohmann::json stage_list = nlohmann::json::array();
  stage_notes += std::string("\n") + name + ", one frame with its stages timed:\n\n| stage | ms | launches |\n|---|---|---|\n";
  for (const StageStat& st : t.timed.stages) {
    stage_list.push_back({{"stage", st.name}, {"ms", st.ms}, {"launches", st.launches}});
    char row[160];
    std::snprintf(row, sizeof row, "| %s | %.3f | %d |\n", st.name.c_str(), st.ms, st.launches);
    stage_notes += row;
  }
  out = {{"particles", t.particles},
         {"median_ms", t.median_ms},
         {"host_launches", t.last.host_launches},
         {"replayed", t.last.replayed},
         {"kernels", t.last.total_launches()},
         {"us_per_particle_iteration", us_per_iteration},
         {"stages", stage_list}};
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"arsim-bench-solver: accuracy against time for the particle solver"};
  bool workloads = false, sweep = false, scaling = false, stages = false;
  int frames = 30, min_particles = 10000, max_particles = 1000000;
  std::string json_file;
  app.add_flag("--workloads", workloads, "the seed work's three workloads");
  app.add_flag("--stages", stages, "with --workloads: each workload's stages (ms and launches of its last frame)");
  app.add_flag("--launch-by-launch", g_launch_by_launch,
               "run every frame launch by launch (stage timers on) instead of replaying it: for profilers");
  app.add_flag("--sweep", sweep, "fluid density error against iterations x substeps");
  app.add_flag("--scaling", scaling, "fluid frame time from 10^4 particles up to --max-particles");
  app.add_option("--frames", frames, "timed frames per run (after a warm-up)");
  app.add_option("--min-particles", min_particles, "smallest fluid of --scaling (then x10 up to --max-particles)")
      ->check(CLI::Range(1, 100000000));
  app.add_option("--max-particles", max_particles, "largest fluid of --scaling")->check(CLI::Range(1, 100000000));
  app.add_option("--json", json_file, "write the results as JSON");
  CLI11_PARSE(app, argc, argv);
  if (!workloads && !sweep && !scaling) workloads = sweep = true;

  nlohmann::json out;
  out["backend"] = backend::name();
  out["device"] = backend::device_description();
  std::printf("backend %s: %s\n", backend::name(), backend::device_description().c_str());

  if (workloads) {
    std::string stage_notes;
    std::printf(
        "\n| workload | particles | ms per 60 Hz frame (median) | host launches per frame | kernels per frame | "
        "us per particle-iteration | M particle-iterations per s | seed work (Quadro K2000), ms |\n"
        "|---|---|---|---|---|---|---|---|\n");
    {
      SolverParams p;
      p.sleep_speed = 0;
      const Vec3 half{0.3f, 0.4f, 0.3f};
      auto grid = tank(half, 0.01f);
      ParticleSolver s(p, 20000);
      s.set_scene(grid->view());
      FluidDesc f = block(s, half, 0.4f, p.radius);
      f.positions.resize(std::min<std::size_t>(f.positions.size(), 10000));
      s.add_fluid(f);
      const Timing t = time_frames(s, 10, frames, stages);
      report_workload("fluid", s, t, "8.33", stage_notes, out["workloads"]["fluid"]);
    }
    {
      SolverParams p;
      p.sleep_speed = 0;
      ParticleSolver s(p, 4000);
      ClothDesc c;
      c.name = "cloth";
      c.nu = c.nv = 40;
      c.origin = Vec3{-0.4f, 1, 0};
      c.edge_u = Vec3{0.8f, 0, 0};
      c.edge_v = Vec3{0, 0, 0.8f};
      c.pinned = {0, 39};
      s.add_cloth(c);
      const Timing t = time_frames(s, 10, frames, stages);
      report_workload("cloth 40x40", s, t, "1.43", stage_notes, out["workloads"]["cloth"]);
    }
    {
      SolverParams p;
      p.sleep_speed = 0;
      const Vec3 half{0.5f, 0.5f, 0.5f};
      auto grid = tank(half, 0.01f);
      ParticleSolver s(p, 1000);
      s.set_scene(grid->view());
      for (int b = 0; b < 4; ++b) {
        RigidDesc d;
        d.name = "box" + std::to_string(b);
        d.local_points = box_points(Vec3{0.04f, 0.04f, 0.04f}, 2 * p.radius);
        d.pose = Rigid3{mat3_identity(), Vec3{0.05f * b, 0.2f + 0.1f * b, 0.02f * b}};
        s.add_rigid(d);
      }
      const Timing t = time_frames(s, 10, frames, stages);
      report_workload("rigid 4 x (4x4x4)", s, t, "2.27", stage_notes, out["workloads"]["rigid"]);
    }
    if (stages) std::printf("%s", stage_notes.c_str());
  }

  if (sweep) {
    std::printf("\nFluid tank at rest after 2 s (0.2 x 0.15 x 0.2 m, 1 cm particles): what accuracy costs.\n\n");
    std::printf("| substeps x iterations | solves per frame | mean compression %% | max density / rest | rms speed cm/s | ms per frame |\n|---|---|---|---|---|---|\n");
    const int combos[][2] = {{2, 8}, {4, 4}, {8, 2}, {16, 1}, {2, 4}, {4, 2}, {6, 2}, {4, 3}, {6, 3}, {6, 4}};
    const Vec3 half{0.1f, 0.2f, 0.1f};
    auto grid = tank(half, 0.005f);
    for (const auto& c : combos) {
      SolverParams p;
      p.sleep_speed = 0;
      p.substeps = c[0];
      p.iterations = c[1];
      ParticleSolver s(p, 20000);
      s.set_scene(grid->view());
      s.add_fluid(block(s, half, 0.15f, p.radius));
      for (int f = 0; f < 120; ++f) s.step(kFrame);
      const Timing t = time_frames(s, 0, frames);
      const std::vector<float> rho = s.fluid_density_ratios();
      double compression = 0, worst = 0, v2 = 0;
      for (float r : rho) compression += std::max(0.0, double(r) - 1.0), worst = std::max(worst, double(r));
      compression /= double(rho.size());
      for (const Vec3& v : s.snapshot().velocities) v2 += dot(v, v);
      const double rms = std::sqrt(v2 / double(rho.size()));
      std::printf("| %d x %d | %d | %.2f | %.3f | %.2f | %.2f |\n", c[0], c[1], c[0] * c[1], 100 * compression, worst,
                  100 * rms, t.median_ms);
      out["sweep"].push_back({{"substeps", c[0]}, {"iterations", c[1]}, {"mean_compression", compression},
                              {"max_density_ratio", worst}, {"rms_speed", rms}, {"median_ms", t.median_ms},
                              {"particles", t.particles}});
    }
  }

  if (scaling) {
    std::printf("\n| fluid particles | ms per 60 Hz frame (median) | per particle ns |\n|---|---|---|\n");
    Timing largest;
    for (int n = min_particles; n <= max_particles; n *= 10) {
      SolverParams p;
      p.sleep_speed = 0;
      // A square tank filled 0.3 m deep with n particles.
      const float sp = 0.55f * 2 * p.radius;
      const float side = std::sqrt(float(n) * sp * sp * sp / 0.3f);
      const Vec3 half{0.5f * side + p.radius, 0.35f, 0.5f * side + p.radius};
      auto grid = tank(half, 0.02f);
      ParticleSolver s(p, n + 1000);
      s.set_scene(grid->view());
      FluidDesc f = block(s, half, 0.3f, p.radius);
      f.positions.resize(std::min<std::size_t>(f.positions.size(), std::size_t(n)));
      s.add_fluid(f);
      const Timing t = time_frames(s, 3, std::max(3, frames / 3), true);
      std::printf("| %d | %.2f | %.1f |\n", t.particles, t.median_ms, 1e6 * t.median_ms / t.particles);
      nlohmann::json stages = nlohmann::json::array();
      for (const StageStat& st : t.timed.stages)
        stages.push_back({{"stage", st.name}, {"ms", st.ms}, {"launches", st.launches}});
      out["scaling"].push_back({{"particles", t.particles}, {"median_ms", t.median_ms}, {"stages", stages}});
      largest = t;
    }
    // Where the largest fluid's frame goes (stage times are the device's).
    std::printf("\n%d particles, one frame with its stages timed:\n\n| stage | ms | launches |\n|---|---|---|\n",
                largest.particles);
    for (const StageStat& st : largest.timed.stages)
      std::printf("| %s | %.3f | %d |\n", st.name.c_str(), st.ms, st.launches);
  }
  if (!json_file.empty()) std::ofstream(json_file) << out.dump(2) << "\n";
  return 0;
}
