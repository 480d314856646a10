#include "sim_runner.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <stdexcept>

#include "io/ply.h"

namespace arsim {

SimRunner::SimRunner(SceneSpec spec, std::string dump_dir) : spec_(std::move(spec)), dump_dir_(std::move(dump_dir)) {
  solver_ = std::make_unique<solver::ParticleSolver>(spec_.params, spec_.capacity);
  if (!dump_dir_.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(dump_dir_, ec);
    if (ec) throw std::runtime_error(dump_dir_ + ": cannot create the particle folder: " + ec.message());
  }
}

void SimRunner::advance(double timestamp, const fusion::TsdfVolume& volume) {
  if (frames_ == 0) start_ = last_ = timestamp;
  // Recorded frames carry their capture times; a gap (a dropped frame) is
  // simulated in one step, but never more than 0.1 s at once.
  const double dt = frames_ == 0 ? 1.0 / 30.0 : std::clamp(timestamp - last_, 1e-3, 0.1);
  last_ = timestamp;
  const double t = timestamp - start_;
  solver_->set_scene(volume.scene_sdf());
  while (next_object_ < spec_.objects.size() && spec_.objects[next_object_].appear_s <= t) {
    const TimedObject& o = spec_.objects[next_object_++];
    try {
      spawn(o.desc);
    } catch (const std::invalid_argument& e) {
      // A refused object is reported and the simulation goes on without it.
      ++refused_;
      spdlog::error("scene object refused at t = {:.2f} s: {}", t, e.what());
    }
  }
  const auto started = std::chrono::steady_clock::now();
  solver_->step(float(dt));
  // step() returns once the frame is launched; last_stats() waits for it.
  const solver::StepStats& st = solver_->last_stats();
  times_.add("solver", std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - started).count());
  if (st.timed)
    for (const auto& s : st.stages) times_.add("solver." + s.name, s.ms);
  if (!dump_dir_.empty()) {
    try {
      dump(frames_);
    } catch (const std::exception& e) {
      // A full disk ends the particle files, not the run.
      spdlog::error("particle dump stopped: {}", e.what());
      dump_dir_.clear();
    }
  }
  ++frames_;
}

int SimRunner::spawn(const ObjectDesc& desc) {
  const int id = std::visit(
      [&](const auto& d) {
        using D = std::decay_t<decltype(d)>;
        if constexpr (std::is_same_v<D, solver::RigidDesc>) return solver_->add_rigid(d);
        else if constexpr (std::is_same_v<D, solver::ClothDesc>) return solver_->add_cloth(d);
        else if constexpr (std::is_same_v<D, solver::FluidDesc>) return solver_->add_fluid(d);
        else return solver_->add_emitter(d);
      },
      desc);
  if (const auto* c = std::get_if<solver::ClothDesc>(&desc)) cloth_grids_[id] = {c->nu, c->nv};
  if (const auto* r = std::get_if<solver::RigidDesc>(&desc)) rigid_surfaces_[id] = r->surface;
  ++spawned_;
  return id;
}

std::pair<int, int> SimRunner::cloth_grid(int object) const {
  const auto it = cloth_grids_.find(object);
  return it == cloth_grids_.end() ? std::pair<int, int>{0, 0} : it->second;
}

const solver::TriangleSurface* SimRunner::rigid_surface(int object) const {
  const auto it = rigid_surfaces_.find(object);
  return it == rigid_surfaces_.end() ? nullptr : &it->second;
}

void SimRunner::remove(int object) {
  solver_->remove(object);
  cloth_grids_.erase(object);
  rigid_surfaces_.erase(object);
}

void SimRunner::reset() {
  const solver::SolverParams params = solver_->params();
  solver_ = std::make_unique<solver::ParticleSolver>(params, spec_.capacity);
  next_object_ = spec_.objects.size();
  cloth_grids_.clear();
  rigid_surfaces_.clear();
  ++generation_;
}

void SimRunner::set_params(const solver::SolverParams& params) {
  if (params.radius != solver_->params().radius) throw std::invalid_argument("radius: fixed for the run");
  solver_->set_params(params);
  spec_.params = params;
}

void SimRunner::set_gravity_along(Vec3 down) {
  solver::SolverParams p = solver_->params();
  p.gravity = down * norm(p.gravity);
  set_params(p);
}

void SimRunner::dump(int frame) const {
  char name[64];
  std::snprintf(name, sizeof name, "/particles_%06d.ply", frame);
  io::write_particles_ply(dump_dir_ + name, solver_->snapshot(), solver_->time());
}

}  // namespace arsim
