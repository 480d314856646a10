// Cloth stages: stretch, tether and bending constraints by colour,
// aerodynamics, and the constraints' upload.
#include "solver/solver_impl.h"

namespace arsim::solver {

// The projections of an iteration's cloth constraints, phase by phase
// (parallel_staged_phases): a sheet's particles staged as their predicted
// positions and inverse masses, by particle order.
struct ClothProjection {
  struct Item {
    Vec3 position;
    float inverse_mass;
  };
  SortedParticles sorted;
  ClothView cloth;
  // The phases index the stretch constraints, then the tethers, then the bends.
  int tethers_from, bends_from;

  ARSIM_HD Item load(int i) const {
    const int k = sorted.rank[i];
    return Item{sorted.predicted[k], sorted.inverse_mass[k]};
  }
  ARSIM_HD void store(int i, const Item& item) const { sorted.predicted[sorted.rank[i]] = item.position; }

  template <class Stage>
  ARSIM_HD void operator()(int e, const Stage& stage) const {
    if (e < tethers_from) {
      const DistanceConstraint dc = cloth.stretch[e];
      Item a = stage.get(dc.i), b = stage.get(dc.j);
      if (a.inverse_mass + b.inverse_mass <= 0.0f) return;
      Vec3 dpi, dpj;
      if (!distance_corrections(a.position, b.position, a.inverse_mass, b.inverse_mass, dc.rest, dc.stiffness, dpi, dpj))
        return;
      a.position = a.position + dpi;
      b.position = b.position + dpj;
      stage.set(dc.i, a);
      stage.set(dc.j, b);
    } else if (e < bends_from) {
      const Tether t = cloth.tethers[e - tethers_from];
      Item a = stage.get(t.i);
      if (a.inverse_mass <= 0.0f) return;
      const Vec3 d = a.position - stage.get(t.pin).position;
      const float len2 = dot(d, d);
      if (!(len2 > t.rest * t.rest)) return;
      a.position = a.position - d * (1.0f - t.rest * reciprocal_sqrt(len2));
      stage.set(t.i, a);
    } else {
      const BendConstraint bc = cloth.bend[e - bends_from];
      Item item[4];
      Vec3 q[4];
      float wq[4];
      for (int v = 0; v < 4; ++v) {
        item[v] = stage.get(bc.i[v]);
        q[v] = item[v].position;
        wq[v] = item[v].inverse_mass;
      }
      Vec3 dp[4];
      if (!bending_corrections(q, wq, bc.rest, bc.stiffness, dp)) return;
      for (int v = 0; v < 4; ++v) {
        item[v].position = q[v] + dp[v];
        stage.set(bc.i[v], item[v]);
      }
    }
  }
};

void ParticleSolver::Impl::cloth_constraints() {
  // Gauss-Seidel by colour: the constraints of one colour share no particle,
  // so each colour is projected in place, at full strength, and the colours
  // one after another (a phase each, cloth_phases). A Jacobi average over a
  // particle's ~10 constraints would make the cloth ten times softer for the
  // same iterations.
  const ClothProjection projection{sorted_view(), cloth_view(), int(stretch_host.size()),
                                   int(stretch_host.size() + tether_host.size())};
  staged_phases("cloth_constraints", cloth_phases, cloth_span, projection);
}

// An iteration's cloth phases: the stretch colours (cloth_stretch_passes
// times), each pin's tethers (a particle has one tether per pin), the bend
// colours.
void ParticleSolver::Impl::build_cloth_phases() {
  std::vector<PhaseSpan> list;
  auto add_runs = [&](const std::vector<int>& offsets, int base) {
    for (std::size_t c = 0; c + 1 < offsets.size(); ++c)
      list.push_back(PhaseSpan{base + offsets[c], offsets[c + 1] - offsets[c]});
  };
  for (int pass = 0; pass < params.cloth_stretch_passes; ++pass) add_runs(stretch_colours, 0);
  add_runs(tether_groups, int(stretch_host.size()));
  add_runs(bend_colours, int(stretch_host.size() + tether_host.size()));
  cloth_phases.assign(std::move(list));
  // The particles the constraints touch, by particle order: a sheet is one
  // run, and several sheets the runs from the first to the last.
  int lowest = n, highest = -1;
  auto touch = [&](int i) { lowest = std::min(lowest, i), highest = std::max(highest, i); };
  for (const DistanceConstraint& c : stretch_host) touch(c.i), touch(c.j);
  for (const Tether& t : tether_host) touch(t.i), touch(t.pin);
  for (const BendConstraint& b : bend_host)
    for (int v = 0; v < 4; ++v) touch(b.i[v]);
  cloth_span = highest < lowest ? StagedSpan{} : StagedSpan{lowest, highest - lowest + 1};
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

void ParticleSolver::Impl::cloth_aerodynamics(float h) {
  const ParticlesView particles = particles_view();
  const ClothView cloth = cloth_view();
  const Vec3 wind = params.wind;
  const float rho = params.air_density;
  // Per-triangle forces from the velocities at the start of the pass.
  // cloth.aero_force: per particle (particle order), summed in fixed point
  // (the same to the bit in any order), zeroed again as it is applied.
  kernel("cloth_aero_forces", int(aero_host.size()), [=] ARSIM_DEVICE_LAMBDA(int t) {
    const AeroTriangle tri = cloth.triangles[t];
    const Vec3 a = particles.position[tri.i[0]], b = particles.position[tri.i[1]], c = particles.position[tri.i[2]];
    const Vec3 vrel = (particles.velocity[tri.i[0]] + particles.velocity[tri.i[1]] + particles.velocity[tri.i[2]]) * (1.0f / 3.0f) - wind;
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
    for (int e = 0; e < 3; ++e) atomic_add(&cloth.aero_force[tri.i[e]], f * (1.0f / 3.0f));
  });
  kernel("cloth_aero_apply", n, [=] ARSIM_DEVICE_LAMBDA(int i) {
    const FixedVec3 f = cloth.aero_force[i];
    if (is_zero(f)) return;
    if (particles.inverse_mass[i] > 0.0f) particles.velocity[i] = particles.velocity[i] + to_vec3(f) * (particles.inverse_mass[i] * h);
    cloth.aero_force[i] = FixedVec3{0, 0, 0};
  });
}

// The cloth's constraints on the device, coloured (no two of a colour share
// a particle) and the tethers grouped by pin (a phase each: no particle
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
  build_cloth_phases();
  cloth_self_collision = false;
  for (std::size_t o = 0; o < objects.size(); ++o)
    cloth_self_collision = cloth_self_collision || (object_self_collide[o] && !objects[o].removed);
}

}  // namespace arsim::solver
