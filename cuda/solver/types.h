#pragma once
// Plain data shared by the solver's host code and its kernels.
#include <cstdint>

#include "core/hd.h"
#include "core/math.h"

namespace arsim::solver {

// What a particle belongs to. Every object is one contiguous run of particles.
enum class ObjectKind : uint8_t { Rigid = 0, Cloth = 1, Fluid = 2, Static = 3 };

// Per-particle phase: the object it belongs to and how it interacts.
constexpr uint32_t kPhaseObjectMask = 0x00ffffffu;
constexpr uint32_t kPhaseFluid = 1u << 24;
constexpr uint32_t kPhaseRigid = 1u << 25;
constexpr uint32_t kPhaseCloth = 1u << 26;
constexpr uint32_t kPhaseSelfCollide = 1u << 27;  // cloth: collide with particles of the same object
constexpr uint32_t kPhaseAsleep = 1u << 28;       // treated as fixed until woken
constexpr uint32_t kPhaseRetired = 1u << 29;      // left the bounds: no longer simulated
// A rigid body's particle whose body meets the real scene as a whole (a ball
// of its collision radius): the particle itself takes no scene contact.
constexpr uint32_t kPhaseSceneAsBody = 1u << 30;

ARSIM_HD inline uint32_t phase_object(uint32_t phase) { return phase & kPhaseObjectMask; }

// Surface properties of an object, for contacts with other particles and with
// the real scene (the pair uses the mean of the two coefficients).
struct Material {
  float static_friction = 0.5f;   // Coulomb mu_s: tangential motion under mu_s * penetration is cancelled
  float dynamic_friction = 0.4f;  // mu_k: beyond that, motion is reduced by mu_k * penetration
  float density = 500.0f;         // kg/m^3 of the object's solid (or fluid) volume
};

// The fluid model's parameters (one fluid phase per solver).
struct FluidParams {
  float rest_density = 1000.0f;  // kg/m^3
  float rest_distance_ratio = 0.55f;  // particle spacing / kernel radius (FleX's fluidRestDistance)
  float relaxation = 1e-6f;           // CFM: the lambda denominator gains relaxation / h^2 (docs/scenes.md)
  float artificial_pressure_k = 0.1f;  // tensile-instability correction s_corr = -k (W(r)/W(dq))^n
  float artificial_pressure_dq = 0.2f;  // dq as a fraction of the kernel radius
  int artificial_pressure_n = 4;
  float viscosity = 0.01f;     // XSPH c
  float vorticity = 0.0f;      // vorticity confinement epsilon
  float cohesion = 0.0f;       // Akinci 2013 cohesion gamma
  float surface_tension = 0.0f;  // Akinci 2013 curvature (surface-area minimisation) gamma
  // Friction of the fluid's edge against the real scene (a Coulomb
  // coefficient on its weight): it stands in for the dissipation where the
  // water's edge moves over a surface (contact-line friction), which brings a
  // spreading puddle to rest at a thickness particles of a centimetre cannot
  // resolve. 0: none.
  float scene_friction = 1.0f;
};

struct SolverParams {
  float radius = 0.01f;  // particle radius; the neighbour grid's cell is the diameter
  Vec3 gravity{0.0f, -9.81f, 0.0f};
  // Small steps beat iterations for density (Macklin et al. 2019); what each
  // choice costs and buys is in docs/performance.md (substeps x iterations).
  int substeps = 6;
  int iterations = 2;
  // Gauss-Seidel sweeps of the cloth's stretch constraints per iteration: the
  // stiffest constraint, and cheap next to contacts. One sweep lets a flag in
  // a gale stretch past the 5% the validation suite allows.
  int cloth_stretch_passes = 2;
  float sor = 1.0f;         // Jacobi over-relaxation omega applied to averaged corrections
  float max_speed = 10.0f;  // m/s clamp; scene contacts sweep the whole step, so no tunnelling below it
  float sleep_speed = 0.02f;  // an object slower than this for sleep_frames frames falls asleep
  int sleep_frames = 30;
  float damping = 0.0f;     // linear velocity damping per second
  float scene_static_friction = 0.5f, scene_dynamic_friction = 0.4f;  // the real scene's surface
  float collision_margin = 0.0f;  // extra distance kept from the scene
  bool mass_scaling = true;       // Macklin 2014 5.2: lower particles heavier in contacts, for stacks
  // Per metre of height along -gravity: e^(k 2r) is how much heavier the lower
  // of two touching particles counts (about 150 at the default radius).
  float mass_scaling_k = 250.0f;
  Vec3 bounds_min{-50, -50, -50}, bounds_max{50, 50, 50};  // particles leaving these are retired
  Vec3 wind{0, 0, 0};
  float air_density = 1.2f;  // kg/m^3, for cloth aerodynamics
  FluidParams fluid;
};

// Fluid particles' rest spacing: the lattice a fluid block is filled on, and
// the distance the density constraint keeps neighbours at.
inline float fluid_spacing(const SolverParams& p) { return p.fluid.rest_distance_ratio * 2.0f * p.radius; }

}  // namespace arsim::solver
