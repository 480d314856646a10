#pragma once
// Drives the particle solver alongside fusion: spawns a scene file's objects
// when their time comes, steps the solver once per processed frame against
// the fused volume, and optionally writes every frame's particles as PLY.
#include <memory>
#include <map>
#include <string>

#include "core/stage_timer.h"
#include "fusion/volume.h"
#include "scene_file.h"
#include "solver/solver.h"

namespace arsim {

class SimRunner {
 public:
  // dump_dir: "" for no particle files; it is created if missing.
  SimRunner(SceneSpec spec, std::string dump_dir);

  // One frame: timestamp in seconds (the source's), volume the fused scene.
  void advance(double timestamp, const fusion::TsdfVolume& volume);
  // The solver's stages in the timing table and the stats ("solver.STAGE");
  // a timed frame runs its launches one by one instead of replaying them.
  void set_stage_timers(bool on) { solver_->set_stage_timers(on); }

  // While running (commands from clients): each throws std::invalid_argument
  // naming the field and leaves the simulation as it was.
  using ObjectDesc = decltype(TimedObject::desc);
  int spawn(const ObjectDesc& desc);
  void remove(int object);
  // Every object goes; the solver's parameters stay. The scene file's objects
  // still to appear are dropped too.
  void reset();
  void set_params(const solver::SolverParams& params);
  // Gravity of the same strength along `down` (a unit vector, world frame).
  void set_gravity_along(Vec3 down);
  const SceneSpec& spec() const { return spec_; }
  // A cloth object's grid (nu, nv), for its mesh on the stream; {0, 0} for others.
  std::pair<int, int> cloth_grid(int object) const;
  // A rigid object's surface in its body frame (for drawing); null for others.
  const solver::TriangleSurface* rigid_surface(int object) const;
  // Counts reset()s: object ids start again from 0 after one.
  int generation() const { return generation_; }

  const solver::ParticleSolver& solver() const { return *solver_; }
  // Per-stage solver times (ms per frame) and the whole step ("solver").
  const StageTimes& times() const { return times_; }
  int frames() const { return frames_; }
  int spawned() const { return spawned_; }
  int refused() const { return refused_; }  // objects the solver refused (logged with the reason)

 private:
  void dump(int frame) const;

  SceneSpec spec_;
  std::string dump_dir_;
  std::unique_ptr<solver::ParticleSolver> solver_;
  StageTimes times_;
  std::map<int, std::pair<int, int>> cloth_grids_;
  std::map<int, solver::TriangleSurface> rigid_surfaces_;
  int generation_ = 0;
  std::size_t next_object_ = 0;
  double start_ = 0, last_ = 0;
  int frames_ = 0, spawned_ = 0, refused_ = 0;
};

}  // namespace arsim
