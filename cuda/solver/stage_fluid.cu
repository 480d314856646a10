// Fluid stages (Macklin and Mueller 2013): the density constraint with its
// neighbour lists, and the velocity passes (vorticity, cohesion, surface
// tension, viscosity, contact-line friction).
#include "solver/solver_impl.h"

namespace arsim::solver {

void ParticleSolver::Impl::compute_lattice_sum() {
  const float h = h_kernel(), s = fluid_spacing();
  const int r = int(std::ceil(h / s));
  double sum = 0.0;
  for (int i = -r; i <= r; ++i)
    for (int j = -r; j <= r; ++j)
      for (int k = -r; k <= r; ++k) sum += poly6(s * s * float(i * i + j * j + k * k), h);
  lattice_sum = float(sum);
  // sum_k |grad_k C|^2 of a particle in the full lattice (C = rho/rho0 - 1).
  Vec3 self{0, 0, 0};
  double others = 0.0;
  for (int i = -r; i <= r; ++i)
    for (int j = -r; j <= r; ++j)
      for (int k = -r; k <= r; ++k) {
        if (i == 0 && j == 0 && k == 0) continue;
        const Vec3 d{s * float(i), s * float(j), s * float(k)};
        const Vec3 g = spiky_gradient(d, norm(d), h) * (1.0f / lattice_sum);
        self += g;
        others += double(dot(g, g));
      }
  lattice_grad2 = float(others + double(dot(self, self)));
  double half = 0.0;  // the lattice on the particle's side of the face: layers k >= 0
  for (int i = -r; i <= r; ++i)
    for (int j = -r; j <= r; ++j)
      for (int k = 0; k <= r; ++k) half += poly6(s * s * float(i * i + j * j + k * k), h);
  boundary_weight = float((sum - half) / sum / double(face_weight(0.5f * s, params.radius)));
}

// The real scene's share of a fluid particle's density, as a face of solid
// cells (face_weight) at `face` from the scene's surface: half a fluid
// spacing beyond where the scene's contacts keep the particles, as for a body.
// The scene is the substep's plane at the particle (ScenePlanes).
struct SceneShare {
  ScenePlanes planes;
  bool present;
  float face, radius, weight;

  ARSIM_HD float operator()(int k, Vec3 p, Vec3& grad) const {
    float d;
    Vec3 nrm;
    if (!present || !planes.distance(k, p, face + radius, d, nrm)) return 0.0f;
    grad = nrm * (-weight * biweight((d - face) / radius) / radius);
    return weight * face_weight(d - face, radius);
  }
};

// What goes into a fluid particle's neighbour list (neighbours.h): live
// fluid within the kernel radius plus the skin, rigid cells within their
// reach. The list is built before anything retires in the substep. No fluid
// pass writes the positions or phases it reads (read_only).
struct ListedNeighbour {
  const Vec3* predicted;  // grid order
  const uint32_t* phase;
  float fluid_r2, rigid_r2;
  // Without branches (NeighbourList::build).
  ARSIM_HD bool operator()(Vec3 pk, int j) const {
    const uint32_t phj = read_only(phase + j);
    const Vec3 d = pk - read_only(predicted + j);
    const float limit = (phj & kPhaseFluid) ? fluid_r2 : rigid_r2;
    return ((phj & (kPhaseFluid | kPhaseRigid)) != 0u) & ((phj & kPhaseRetired) == 0u) & (dot(d, d) < limit);
  }
};

// The fluid passes' view of their neighbours: the lists, the grid behind
// them and the rule that admits a neighbour, so a pass names only k.
struct FluidNeighbours {
  NeighbourList list;
  GridView grid;
  ListedNeighbour listed;

  template <class F>
  ARSIM_HD void for_each(int k, Vec3 pk, F&& f) const {
    list.for_each(k, pk, grid, [&](int j) { return listed(pk, j); }, f);
  }
  // Through k's lanes: each lane visits its share (NeighbourList::for_each).
  template <class Lanes, class F>
  ARSIM_HD void for_each(const Lanes& lanes, int k, Vec3 pk, F&& f) const {
    list.for_each(lanes, k, pk, grid, [&](int j) { return listed(pk, j); }, f);
  }
  template <class F>
  ARSIM_HD void build(int k, Vec3 pk, F&& visit) const {
    list.build(k, pk, grid, [&](int j) { return listed(pk, j); }, visit);
  }
};

FluidNeighbours ParticleSolver::Impl::fluid_neighbours() {
  const float reach = h_kernel() * (1.0f + NeighbourList::kSkin);
  return FluidNeighbours{NeighbourList{neighbour_index.data(), neighbour_count.data(), n}, grid_view(),
                         ListedNeighbour{sp.data(), sphase.data(), reach * reach, 3.0f * reach * reach}};
}

// The fluid passes run through a particle's lanes (parallel_for_lanes), at
// most this many: a list holds the ~25 neighbours within the kernel radius
// and its skin (neighbours.h), two or so a lane of 16, where a whole warp
// would leave lanes without one and add a level to every combine.
constexpr int kFluidLanes = 16;

// A fluid particle's sums over its neighbours in the density pass, which
// its lanes add up apart and then combine.
struct DensitySums {
  float kernel_sum = 0.0f, grad2 = 0.0f, solid = 0.0f;
  Vec3 grad{0, 0, 0};
};
ARSIM_HD inline DensitySums operator+(const DensitySums& a, const DensitySums& b) {
  return DensitySums{a.kernel_sum + b.kernel_sum, a.grad2 + b.grad2, a.solid + b.solid, a.grad + b.grad};
}

void ParticleSolver::Impl::fluid_density(bool find_neighbours) {
  if (find_neighbours) {
    const std::size_t slots = std::size_t(n) * NeighbourList::kMaxNeighbours;
    if (neighbour_index.size() < slots) neighbour_index.resize(slots);
  }
  if (bodies.empty()) {
    if (find_neighbours) fluid_density_pass<false, true>();
    else fluid_density_pass<false, false>();
  } else {
    if (find_neighbours) fluid_density_pass<true, true>();
    else fluid_density_pass<true, false>();
  }
}

// kBodies: whether rigid bodies exist. Without them the rigid branches are
// compiled out, and the fluid passes need fewer registers per thread.
// kFind: the substep's first pass, which finds the neighbour lists as it
// visits the grid.
template <bool kBodies, bool kFind>
void ParticleSolver::Impl::fluid_density_pass() {
  const SortedParticles sorted = sorted_view();
  const FluidState fluid = fluid_state();
  const SortedSurface surface = sorted_surface();
  const BodiesView rigid = bodies_view();
  Vec3* corrected = sp_next.data();  // the predictions after the pass, swapped in
  const GridView gv = grid_view();
  const FluidNeighbours nb = fluid_neighbours();
  const float h = h_kernel();
  const SphKernels sph(h);
  const float r_particle = params.radius;
  const float inv_lattice = 1.0f / lattice_sum;
  const float bw = boundary_weight;
  const float eps = params.fluid.relaxation / (h * h);
  const SceneShare scene_share{scene_planes_view(), scene.present, scene_share_face(), params.radius, bw};
  // Every pass but the one that finds the lists runs through lanes
  // (parallel_for_lanes): a small fluid's particles each walk their ~25
  // neighbours one after another, where a group of lanes takes a share each.
  // The finding pass keeps a thread a particle: it writes the list as it
  // scans the grid.
  const auto lambda_pass = [=] ARSIM_DEVICE_LAMBDA(int k, const ItemLanes& lanes) {
    const uint32_t phk = sorted.phase[k];
    if (!(phk & kPhaseFluid) || (phk & kPhaseRetired)) {
      if (!lanes.leader()) return;
      fluid.lambda[k] = 0.0f;
      if (kFind) nb.list.skip(k);
      return;
    }
    const Vec3 pk = sorted.predicted[k];
    DensitySums sums;
    const float wk = sorted.inverse_mass[k];
    // Only what the list admits comes here (live fluid, and rigid cells
    // where bodies exist): without bodies, no phase to read.
    auto visit = [&](int j) {
      if (kBodies && (read_only(sorted.phase + j) & kPhaseRigid)) {
        const Mat3 R = quat_to_mat(rigid.now[read_only(surface.body + j)].rotation);
        Vec3 gu;
        const float c = cell_weight(transpose(R) * (pk - read_only(sorted.predicted + j)), r_particle, gu);
        if (c <= 0.0f) return;
        sums.solid += c;
        const Vec3 g = R * gu * bw;
        sums.grad += g;
        if (wk > 0.0f) sums.grad2 += read_only(sorted.inverse_mass + j) / wk * dot(g, g);
        return;
      }
      // Beyond the kernel radius (the list's skin) both kernels are zero,
      // and the particle itself has no gradient (kSkipIdlePairs).
      const Vec3 d = pk - read_only(sorted.predicted + j);
      const float r2 = dot(d, d);
      if (kSkipIdlePairs && r2 >= h * h) return;
      sums.kernel_sum += sph.poly6(r2);
      if (kSkipIdlePairs && j == k) return;
      const Vec3 g = sph.spiky_gradient_sq(d, r2) * inv_lattice;
      sums.grad += g;
      sums.grad2 += dot(g, g);
    };
    if (kFind) nb.build(k, pk, visit);
    else nb.for_each(lanes, k, pk, visit);
    sums = lanes.combine(sums, SumOp{});
    if (!lanes.leader()) return;
    Vec3 g_scene{0, 0, 0};
    const float ratio = sums.kernel_sum * inv_lattice + bw * sums.solid + scene_share(k, pk, g_scene);
    const Vec3 grad_k = sums.grad + g_scene;
    fluid.scene_grad[k] = g_scene;
    fluid.density[k] = ratio;
    fluid.lambda[k] = pbf_lambda(ratio, sums.grad2 + dot(grad_k, grad_k), wk, eps);  // unilateral (pbd.h)
  };
  if (kFind) kernel("fluid_lambda_neighbours", n, [=] ARSIM_DEVICE_LAMBDA(int k) { lambda_pass(k, ItemLanes{}); });
  else lanes_kernel("fluid_lambda", n, lambda_pass, kFluidLanes);
  const float dq = params.fluid.artificial_pressure_dq * h;
  const float inv_w_dq = 1.0f / poly6(dq * dq, h);
  const float ap_k = params.fluid.artificial_pressure_k;
  // s_corr enters beside the lambdas, so it is measured in their unit: the
  // lambda of a unit density error in a full neighbourhood. Taken raw
  // (Macklin and Mueller's k = 0.1) it would outweigh lambdas by ~1e4 at a
  // 2 cm kernel and blow the fluid apart.
  const float inv_lattice_grad2 = 1.0f / lattice_grad2;
  const int ap_n = params.fluid.artificial_pressure_n;
  lanes_kernel("fluid_position_delta", n, [=] ARSIM_DEVICE_LAMBDA(int k, const ItemLanes& lanes) {
    const Vec3 pk = sorted.predicted[k];
    const uint32_t phk = sorted.phase[k];
    if ((phk & kPhaseRetired) || sorted.inverse_mass[k] <= 0.0f || !(phk & (kPhaseFluid | (kBodies ? kPhaseRigid : 0u)))) {
      if (lanes.leader()) corrected[k] = pk;
      return;
    }
    Vec3 dp{0, 0, 0};
    if (kBodies && (phk & kPhaseRigid)) {
      // The fluid's pressure on this cell, back onto the body: the mirror of
      // the push the cell's share of density gives each fluid neighbour.
      const Mat3 R = quat_to_mat(rigid.now[surface.body[k]].rotation);
      const Mat3 Rt = transpose(R);
      const float wk = sorted.inverse_mass[k];
      gv.for_each_candidate(lanes, pk, [&](int j) {
        const uint32_t phj = read_only(sorted.phase + j);
        if (!(phj & kPhaseFluid) || (phj & kPhaseRetired) || read_only(sorted.inverse_mass + j) <= 0.0f || read_only(fluid.lambda + j) == 0.0f) return;
        Vec3 gu;
        if (cell_weight(Rt * (read_only(sorted.predicted + j) - pk), r_particle, gu) <= 0.0f) return;
        dp -= R * gu * (bw * read_only(fluid.lambda + j) * wk / read_only(sorted.inverse_mass + j));
      });
    } else {
      const float lk = fluid.lambda[k];
      if (lk != 0.0f && lanes.leader()) dp += fluid.scene_grad[k] * lk;
      nb.for_each(lanes, k, pk, [&](int j) {
        if (kSkipIdlePairs && j == k) return;
        if (kBodies && (read_only(sorted.phase + j) & kPhaseRigid)) {  // listed: live fluid or rigid cells
          if (lk == 0.0f) return;
          const Mat3 R = quat_to_mat(rigid.now[read_only(surface.body + j)].rotation);
          Vec3 gu;
          if (cell_weight(transpose(R) * (pk - read_only(sorted.predicted + j)), r_particle, gu) > 0.0f) dp += R * gu * (bw * lk);
          return;
        }
        // The gradient is zero for the particle itself and beyond the kernel
        // radius (the list's skin), and so is the term (kSkipIdlePairs).
        const Vec3 d = pk - read_only(sorted.predicted + j);
        const float r2 = dot(d, d);
        if (kSkipIdlePairs && r2 >= h * h) return;
        const float scorr = ap_k > 0.0f ? artificial_pressure(sph.poly6(r2), inv_w_dq, ap_k, ap_n, inv_lattice_grad2) : 0.0f;
        dp += sph.spiky_gradient_sq(d, r2) * ((lk + read_only(fluid.lambda + j) + scorr) * inv_lattice);
      });
    }
    dp = lanes.combine(dp, SumOp{});
    if (lanes.leader()) corrected[k] = pk + dp;
  }, kFluidLanes);
  std::swap(sp, sp_next);
}

void ParticleSolver::Impl::fluid_velocity_passes(float h) {
  const SortedParticles sorted = sorted_view();
  const FluidState fluid = fluid_state();
  const FluidNeighbours nb = fluid_neighbours();
  const float hk = h_kernel();
  // The lists hold live fluid and, where bodies exist, rigid cells.
  const bool with_bodies = !bodies.empty();
  const SphKernels sph(hk);
  const float inv_lattice = 1.0f / lattice_sum;
  const FluidParams fp = params.fluid;
  if (fp.vorticity > 0.0f) {
    lanes_kernel("fluid_vorticity", n, [=] ARSIM_DEVICE_LAMBDA(int k, const ItemLanes& lanes) {
      Vec3 om{0, 0, 0};
      if (is_live_fluid(sorted.phase[k])) {
        const Vec3 pk = sorted.predicted[k], vk = sorted.velocity[k];
        nb.for_each(lanes, k, pk, [&](int j) {
          if (j == k || (with_bodies && !is_live_fluid(sorted.phase[j]))) return;
          const Vec3 d = pk - sorted.predicted[j];
          const float r = norm(d);
          if (r >= hk) return;
          // curl v = sum_j (v_j - v_i) x grad_j W_ij, grad_j W = -grad_i W.
          om += cross(sorted.velocity[j] - vk, -sph.spiky_gradient(d, r)) * inv_lattice;
        });
        om = lanes.combine(om, SumOp{});
      }
      if (lanes.leader()) fluid.vorticity[k] = om;
    }, kFluidLanes);
    const float eps = fp.vorticity;
    lanes_kernel("fluid_confinement", n, [=] ARSIM_DEVICE_LAMBDA(int k, const ItemLanes& lanes) {
      if (!is_live_fluid(sorted.phase[k]) || sorted.inverse_mass[k] <= 0.0f) return;
      const Vec3 pk = sorted.predicted[k];
      const float mk = norm(fluid.vorticity[k]);
      Vec3 eta{0, 0, 0};
      nb.for_each(lanes, k, pk, [&](int j) {
        if (j == k || (with_bodies && !is_live_fluid(sorted.phase[j]))) return;
        const Vec3 d = pk - sorted.predicted[j];
        const float r = norm(d);
        if (r >= hk) return;
        eta += sph.spiky_gradient(d, r) * ((norm(fluid.vorticity[j]) - mk) * inv_lattice);
      });
      eta = lanes.combine(eta, SumOp{});
      const float el = norm(eta);
      if (el < 1e-9f || !lanes.leader()) return;
      // f = eps (N x omega), N = eta / |eta| (Fedkiw et al. 2001).
      sorted.velocity[k] = sorted.velocity[k] + cross(eta / el, fluid.vorticity[k]) * (eps * h);
    }, kFluidLanes);
  }
  if (fp.cohesion > 0.0f || fp.surface_tension > 0.0f) {
    lanes_kernel("fluid_normals", n, [=] ARSIM_DEVICE_LAMBDA(int k, const ItemLanes& lanes) {
      Vec3 nk{0, 0, 0};
      if (is_live_fluid(sorted.phase[k])) {
        const Vec3 pk = sorted.predicted[k];
        nb.for_each(lanes, k, pk, [&](int j) {
          if (j == k || (with_bodies && !is_live_fluid(sorted.phase[j]))) return;
          const Vec3 d = pk - sorted.predicted[j];
          const float r = norm(d);
          if (r >= hk) return;
          // Akinci 2013 eq. 6: n_i = h sum_j (m_j / rho_j) grad W_ij.
          nk += sph.spiky_gradient(d, r) * (hk * inv_lattice / fmaxf(fluid.density[j], 0.1f));
        });
        nk = lanes.combine(nk, SumOp{});
      }
      if (lanes.leader()) fluid.normal[k] = nk;
    }, kFluidLanes);
    const float gc = fp.cohesion, gs = fp.surface_tension;
    const float h3 = hk * hk * hk;
    lanes_kernel("fluid_cohesion", n, [=] ARSIM_DEVICE_LAMBDA(int k, const ItemLanes& lanes) {
      if (!is_live_fluid(sorted.phase[k]) || sorted.inverse_mass[k] <= 0.0f) return;
      const Vec3 pk = sorted.predicted[k], nk = fluid.normal[k];
      const float dk = fluid.density[k];
      Vec3 acc{0, 0, 0};
      nb.for_each(lanes, k, pk, [&](int j) {
        if (j == k || (with_bodies && !is_live_fluid(sorted.phase[j]))) return;
        const Vec3 d = pk - sorted.predicted[j];
        const float r = norm(d);
        if (r >= hk || r < 1e-9f) return;
        // Akinci 2013 eq. 1-4, per unit mass, volumes in lattice units;
        // K corrects the particle deficiency at the surface.
        const float kij = 2.0f / fmaxf(dk + fluid.density[j], 0.1f);
        const Vec3 coh = d * (-gc * akinci_cohesion(r, hk) * h3 * inv_lattice / r);
        const Vec3 curv = (nk - fluid.normal[j]) * (-gs);
        acc += (coh + curv) * kij;
      });
      acc = lanes.combine(acc, SumOp{});
      if (lanes.leader()) sorted.velocity[k] = sorted.velocity[k] + acc * h;
    }, kFluidLanes);
  }
  if (fp.viscosity > 0.0f) {
    Vec3* smoothed = sv_next.data();  // the velocities after the pass, swapped in
    const float c = fp.viscosity;
    lanes_kernel("fluid_viscosity", n, [=] ARSIM_DEVICE_LAMBDA(int k, const ItemLanes& lanes) {
      const Vec3 vk = sorted.velocity[k];
      if (!is_live_fluid(sorted.phase[k]) || sorted.inverse_mass[k] <= 0.0f) {
        if (lanes.leader()) smoothed[k] = vk;
        return;
      }
      const Vec3 pk = sorted.predicted[k];
      Vec3 dv{0, 0, 0};
      nb.for_each(lanes, k, pk, [&](int j) {
        // The particle itself adds v_k - v_k, and poly6 is zero beyond the
        // kernel radius (the list's skin): kSkipIdlePairs.
        if ((kSkipIdlePairs && j == k) || (with_bodies && !is_live_fluid(sorted.phase[j]))) return;
        const Vec3 d = pk - sorted.predicted[j];
        const float r2 = dot(d, d);
        if (kSkipIdlePairs && r2 >= hk * hk) return;
        // XSPH (Schechter and Bridson 2012 as used by Macklin and Mueller 2013).
        dv += (sorted.velocity[j] - vk) * (sph.poly6(r2) * inv_lattice);
      });
      dv = lanes.combine(dv, SumOp{});
      if (lanes.leader()) smoothed[k] = vk + dv * c;
    }, kFluidLanes);
    std::swap(sv, sv_next);
  }
}

}  // namespace arsim::solver
