// What the stream reads of the particles, reduced on the device first: the
// bounds of those present, their positions in 16-bit fixed point, and the
// runs of one object, kind and retired flag.
#include "core/fixed16.h"
#include "solver/solver_impl.h"

namespace arsim::solver {
namespace {

struct Bounds {
  Vec3 lo, hi;
};

struct MergeBounds {
  ARSIM_HD Bounds operator()(const Bounds& a, const Bounds& b) const {
    return Bounds{Vec3{fminf(a.lo.x, b.lo.x), fminf(a.lo.y, b.lo.y), fminf(a.lo.z, b.lo.z)},
                  Vec3{fmaxf(a.hi.x, b.hi.x), fmaxf(a.hi.y, b.hi.y), fmaxf(a.hi.z, b.hi.z)}};
  }
};

// What a run is labelled by: the object and its kind, and whether retired.
ARSIM_HD inline uint32_t run_label(uint32_t phase) {
  return phase & (kPhaseObjectMask | kPhaseFluid | kPhaseRigid | kPhaseCloth | kPhaseRetired);
}

}  // namespace

bool ParticleSolver::live_bounds(Vec3& lo, Vec3& hi) const {
  impl_->settle();
  const Impl& s = *impl_;
  const ParticlesView particles = impl_->particles_view();
  const float inf = std::numeric_limits<float>::infinity();
  const Bounds none{Vec3{inf, inf, inf}, Vec3{-inf, -inf, -inf}};
  // Non-finite coordinates (a diverged particle) are left out as retired
  // ones are: fminf and fmaxf pass over NaN, and an infinity is not a bound.
  const Bounds b = transform_reduce(
      "live_bounds", s.n,
      [=] ARSIM_DEVICE_LAMBDA(int i) -> Bounds {
        const Vec3 q = particles.position[i];
        if ((particles.phase[i] & kPhaseRetired) || !is_finite(q)) return none;
        return Bounds{q, q};
      },
      none, MergeBounds{});
  if (!(b.lo.x <= b.hi.x)) return false;
  lo = b.lo, hi = b.hi;
  return true;
}

void ParticleSolver::quantised_positions(Vec3 lo, Vec3 scale, std::vector<uint16_t>& steps) const {
  impl_->settle();
  Impl& s = *impl_;
  const std::size_t count = std::size_t(s.n) * 3;
  steps.resize(count);
  if (count == 0) return;
  if (s.readout_steps.size() < count) s.readout_steps.resize(count);
  const ParticlesView particles = s.particles_view();
  uint16_t* out = s.readout_steps.data();
  parallel_for("quantise_positions", s.n, [=] ARSIM_DEVICE_LAMBDA(int i) {
    const Vec3 q = particles.position[i];
    out[3 * i] = fixed16_step(q.x, lo.x, scale.x);
    out[3 * i + 1] = fixed16_step(q.y, lo.y, scale.y);
    out[3 * i + 2] = fixed16_step(q.z, lo.z, scale.z);
  });
  backend::copy_to_host(steps.data(), out, count * sizeof(uint16_t));
}

std::vector<ParticleRun> ParticleSolver::particle_runs() const {
  impl_->settle();
  Impl& s = *impl_;
  std::vector<ParticleRun> runs;
  if (s.n == 0) return runs;
  if (s.readout_run_starts.size() < std::size_t(s.n)) s.readout_run_starts.resize(std::size_t(s.n));
  const ParticlesView particles = s.particles_view();
  const int count = select_indices(
      "run_starts", s.n,
      [=] ARSIM_DEVICE_LAMBDA(int i) {
        return i == 0 || run_label(particles.phase[i]) != run_label(particles.phase[i - 1]);
      },
      s.readout_run_starts.data());
  if (s.readout_run_labels.size() < std::size_t(count)) s.readout_run_labels.resize(std::size_t(count));
  const int* starts = s.readout_run_starts.data();
  uint32_t* labels = s.readout_run_labels.data();
  parallel_for("run_labels", count,
               [=] ARSIM_DEVICE_LAMBDA(int r) { labels[r] = run_label(particles.phase[starts[r]]); });
  std::vector<int> first(static_cast<std::size_t>(count));
  std::vector<uint32_t> label(static_cast<std::size_t>(count));
  backend::copy_to_host(first.data(), starts, sizeof(int) * first.size());
  backend::copy_to_host(label.data(), labels, sizeof(uint32_t) * label.size());
  runs.resize(std::size_t(count));
  for (int r = 0; r < count; ++r) {
    const int end = r + 1 < count ? first[std::size_t(r) + 1] : s.n;
    runs[std::size_t(r)] = ParticleRun{label[std::size_t(r)], end - first[std::size_t(r)]};
  }
  return runs;
}

}  // namespace arsim::solver
