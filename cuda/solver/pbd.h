#pragma once
// The solver's per-constraint math as small pure functions, each with where it
// comes from, so every one can be tested on its own apart from the
// bookkeeping of the kernels that call it.
#include <cmath>
#include <cstdint>

#include "core/hd.h"
#include "core/lanes.h"
#include "core/math.h"
#include "solver/types.h"

namespace arsim::solver {

constexpr float kPi = 3.14159265358979f;

// --- Friction (Macklin et al. 2014, section 6.1) -----------------------------
// The tangential part of a relative displacement over one step, limited by
// Coulomb's law for a contact that penetrated by `depth`: below mu_s * depth
// all of it is removed (the contact sticks), beyond it is reduced by
// mu_k * depth (it slides). Returns the displacement to remove.
ARSIM_HD inline Vec3 friction_correction(Vec3 relative_displacement, Vec3 normal, float depth, float mu_s,
                                         float mu_k) {
  const Vec3 tangential = relative_displacement - normal * dot(relative_displacement, normal);
  const float len = norm(tangential);
  if (len <= 0.0f) return Vec3{0, 0, 0};
  if (len < mu_s * depth) return tangential;
  return tangential * fminf(mu_k * depth / len, 1.0f);
}

// Friction of a body against the other bodies it touches, as one translation
// of the whole body (rigid_pair_friction): `slip` is the sum of its contacts'
// tangential slips, `cap_s` and `cap_k` the sums of mu_s and mu_k times their
// pushes, each times the body's share of its pair, `pairs` their count. Below
// the static capacity the mean slip is cancelled (the bodies stick), beyond it
// reduced by the kinetic one (they slide). Returns the translation.
ARSIM_HD inline Vec3 body_friction_translation(Vec3 slip, float cap_s, float cap_k, int pairs) {
  const float len = norm(slip);
  if (pairs <= 0 || !(len > 0.0f)) return Vec3{0, 0, 0};
  return (len < cap_s ? slip : slip * fminf(cap_k / len, 1.0f)) * (-1.0f / float(pairs));
}

// The Coulomb coefficients of a contact between two surfaces: the mean of
// theirs, except that a liquid has no static friction to hold anything with,
// so against a solid surface (the scene, a rigid body) a contact with fluid
// takes the fluid's own coefficients (0 unless its material asks for some).
// Averaging put a quarter of a box's friction on the water under it: a film
// one particle thick then held a box three times denser than water a
// centimetre off the floor once the density solve was stiff enough. Cloth is
// the exception: water wets a weave and clings to it, and the mean stands in
// for that adhesion (without it, water poured on a sheet runs off its edges).
// The scene takes part as a material of phase 0 (neither fluid nor cloth).
struct ContactFriction {
  float mu_s, mu_k;
};
ARSIM_HD inline ContactFriction contact_friction(const Material& a, uint32_t phase_a, const Material& b,
                                                 uint32_t phase_b) {
  if (!((phase_a | phase_b) & kPhaseCloth)) {
    if (phase_a & kPhaseFluid) return ContactFriction{a.static_friction, a.dynamic_friction};
    if (phase_b & kPhaseFluid) return ContactFriction{b.static_friction, b.dynamic_friction};
  }
  return ContactFriction{0.5f * (a.static_friction + b.static_friction),
                         0.5f * (a.dynamic_friction + b.dynamic_friction)};
}

// --- Particle-particle contact ----------------------------------------------
// The correction of particle i for a contact of normal n (the way i moves)
// and penetration depth: its share (w_i / (w_i + w_j)) of the push and of
// the friction on the pair's relative motion over the step.
ARSIM_HD inline Vec3 contact_response(Vec3 n, float depth, Vec3 relative_displacement, float share, float mu_s,
                                      float mu_k) {
  return (n * depth - friction_correction(relative_displacement, n, depth, mu_s, mu_k)) * share;
}

// Two spheres closer than `distance`: the way i moves (n) and the
// penetration. False if apart (or at the same point, with no direction).
ARSIM_HD inline bool sphere_contact_frame(Vec3 pi, Vec3 pj, float distance, Vec3& n, float& depth) {
  const Vec3 d = pi - pj;
  const float len2 = dot(d, d);
  if (len2 >= distance * distance || len2 < 1e-20f) return false;
  const float len = sqrtf(len2);
  n = d / len;
  depth = distance - len;
  return true;
}

// --- Contact between two rigid bodies (Macklin et al. 2014, section 5.1) -----
// Where two bodies overlap deeply, the directions between their overlapping
// particles point every way and their pushes cancel (exactly, for two lattice
// shapes half inside each other), so the overlap never resolves and comes out
// as speed. Each particle instead carries its depth below its body's surface
// and the way out (rigid_surface). One particle of the pair is the reference
// (rigid_contact_reference): if it is inside its body (depth > 0), the other
// is pushed out along the reference's normal to one contact distance beyond
// that body's outer layer; if it is on the outer layer, the pair direction is
// used but reflected so that it never points into the reference's body
// (which is what stops particles catching on the edges of the other shape).
// Surfaces that face each other meet at their faces first (rigid_face_contact,
// below).
// n_i, depth_i: i's world normal and depth; j likewise. Returns false if the
// pair does not touch; else n (the direction i moves) and the penetration.
// Which of a pair of rigid particles is the reference: one inside its body
// if only one is (a particle that close to another body's inner particle is
// deep in that body, whatever the pair direction says; Macklin's smaller
// depth would pick the outer one and push along its surface's normal, which
// from deep inside is often the wrong way out); else the one nearer its
// surface, ties broken by object so both sides of the pair agree.
ARSIM_HD inline bool rigid_contact_reference(float depth_i, float depth_j, uint32_t object_i, uint32_t object_j) {
  if ((depth_i > 0.0f) != (depth_j > 0.0f)) return depth_i > 0.0f;
  return depth_i < depth_j || (depth_i == depth_j && object_i < object_j);
}

ARSIM_HD inline bool rigid_contact_frame(Vec3 pi, Vec3 pj, Vec3 ni, float depth_i, Vec3 nj, float depth_j,
                                         bool i_is_reference, float distance, Vec3& n, float& depth) {
  const Vec3 d = pi - pj;
  const float len2 = dot(d, d);
  if (len2 >= distance * distance) return false;
  const Vec3 nr = i_is_reference ? ni * -1.0f : nj;  // the way i leaves the reference's body
  const float dr = i_is_reference ? depth_i : depth_j;
  if (dr > 0.0f) {
    depth = dr + distance - dot(d, nr);
    n = nr;
    return depth > 0.0f;
  }
  if (len2 < 1e-20f) return false;
  const float into = dot(d, nr);
  const Vec3 dir = into < 0.0f ? d - nr * (2.0f * into) : d;
  n = dir / sqrtf(len2);
  depth = distance - sqrtf(len2);
  return true;
}

// --- Contact between fluid and a rigid body ---------------------------------
// A rigid lattice of spacing 2r is porous to fluid kept at a sphere contact
// distance from its particles: fluid settles in the dimples between them
// on the faces and in the rounded edges (a 3x3x3 box of 600 kg/m^3 held
// about 40 fluid particles there and floated 50% too deep), and slips
// through the gaps into the body. The fluid instead meets the body's voxels:
// each rigid particle owns the cube of side 2r around it (the lattice tiles
// the shape with them), grown by `margin` (the fluid's half spacing) on the
// faces that lie on the body's surface (`open`, bit 2a for +a and 2a+1 for
// -a of body axis a). A fluid particle inside the grown cube leaves by the
// nearest open face, so the body's faces are flat and its edges sharp. A
// cube with no open face is inside the body: the fluid leaves along the
// particle's way out (normal, depth as in rigid_surface) to one contact
// distance beyond the outer layer. d = p_fluid - p_rigid (world); R the
// body's rotation; n_world its particle's normal in the world. Returns
// false if they do not touch; else n (the way the fluid moves, world) and
// the penetration. The cube reaches r + margin along each body axis.
ARSIM_HD inline bool body_cell_contact(Vec3 d, const Mat3& R, uint32_t open, Vec3 n_world, float depth_rigid,
                                         float radius, float margin, Vec3& n, float& depth) {
  const Vec3 u = transpose(R) * d;
  const float c[3] = {u.x, u.y, u.z};
  float best = 1e30f;
  int face = -1;
  for (int a = 0; a < 3; ++a) {
    const bool up = (open >> (2 * a)) & 1u, down = (open >> (2 * a + 1)) & 1u;
    const float hi = radius + (up ? margin : 0.0f), lo = -radius - (down ? margin : 0.0f);
    if (!(c[a] < hi && c[a] > lo)) return false;
    if (up && hi - c[a] < best) best = hi - c[a], face = 2 * a;
    if (down && c[a] - lo < best) best = c[a] - lo, face = 2 * a + 1;
  }
  if (face >= 0) {
    const float sign = (face & 1) ? -1.0f : 1.0f;
    const int a = face / 2;
    n = Vec3{R.m[a], R.m[3 + a], R.m[6 + a]} * sign;  // body axis a in the world
    depth = best;
    return true;
  }
  if (!(dot(n_world, n_world) > 0.5f)) return false;  // inside a shape with no way out
  depth = depth_rigid + radius + margin - dot(d, n_world);
  n = n_world;
  return depth > 0.0f;
}

// --- Two bodies' faces ------------------------------------------------------
// Two lattices offset sideways by half a spacing nest into each other's
// dimples as spheres (by (2 - sqrt 2) r = 5.9 mm a layer for 1 cm particles:
// a stack on a floor seen at a slight tilt sank that much at every box), so
// where two surfaces face each other they meet at their flat faces instead:
// the other particle against the reference's cell grown by one radius on
// its open faces (body_cell_contact with a margin of r). It must be beyond
// the reference's centre on that face (a face depth under 2r) and its own
// way out (n_other) must face the face (cosine under -0.5). Outside the cell
// but facing, another cell of the reference owns the place (Apart). Anything
// else (deep overlap from a spawn, an edge reaching round a corner) is not a
// face contact: pushed out by faces there, pairs make couples that spin
// bodies apart, and rigid_contact_frame decides. d = p_other - p_reference
// (world); R, open and n_reference the reference's body rotation, open faces
// and world normal. On Touch, n is the way the other particle moves.
enum class FaceContact { Touch, Apart, NotFacing };
ARSIM_HD inline FaceContact rigid_face_contact(Vec3 d, const Mat3& R, uint32_t open, Vec3 n_reference, Vec3 n_other,
                                               float radius, Vec3& n, float& depth) {
  Vec3 face;
  float face_depth;
  if (body_cell_contact(d, R, open, n_reference, 0.0f, radius, radius, face, face_depth)) {
    if (face_depth < 2.0f * radius && dot(face, n_other) < -0.5f) {
      n = face;
      depth = face_depth;
      return FaceContact::Touch;
    }
    return FaceContact::NotFacing;
  }
  return dot(n_reference, n_other) < -0.5f ? FaceContact::Apart : FaceContact::NotFacing;
}

// --- A particle against a ball ------------------------------------------------
// A body with a collision radius (a ball) meets particles of other objects as
// that ball, not as its lattice: a particle of radius r at p stays r outside
// the sphere of radius R about the centre c. Returns false if apart (or at the
// centre, with no direction); else n (the way the particle moves) and the
// penetration.
ARSIM_HD inline bool ball_contact(Vec3 p, Vec3 c, float ball_radius, float radius, Vec3& n, float& depth) {
  const Vec3 d = p - c;
  const float reach = ball_radius + radius, len2 = dot(d, d);
  if (len2 >= reach * reach || len2 < 1e-20f) return false;
  const float len = sqrtf(len2);
  n = d / len;
  depth = reach - len;
  return true;
}

// --- Contact with the real scene --------------------------------------------
// A particle of radius r at p whose centre is `distance` in front of the scene
// surface (normal n) is pushed out to r, with friction against the static
// scene on its motion over the step (p - x).
ARSIM_HD inline bool scene_contact_correction(Vec3 p, Vec3 x, float distance, Vec3 n, float radius, float mu_s,
                                              float mu_k, Vec3& correction) {
  if (distance >= radius) return false;
  const float depth = radius - distance;
  correction = n * depth - friction_correction(p - x, n, depth, mu_s, mu_k);
  return true;
}

// --- Dynamic friction of a rigid body on the scene --------------------------
// Sliding friction is applied to the body's velocity after the position solve,
// as in Mueller, Macklin et al. 2020 ("Detailed rigid body simulation with
// extended position based dynamics", 3.6; the "Small steps" scheme of Macklin
// et al. 2019): an impulse against the contact point's tangential velocity,
// limited by mu times the normal impulse the contacts gave the body in that
// substep. Limited by the impulse, not by a penetration depth, the friction
// is Coulomb's whatever the substep; applied once, at the contact point, to
// the body as a whole, it turns the body only as the contact's lever arm
// does (a rolling ball spins up; a sliding box is not rocked by the
// particles it happens to touch with).
//
// The inverse of a symmetric 3x3 matrix (an inertia tensor); false where it
// is singular (a flat or collinear body turns freely about some axis).
ARSIM_HD inline bool inverse_symmetric(const Mat3& a, Mat3& inv) {
  const float c00 = a.m[4] * a.m[8] - a.m[5] * a.m[7], c01 = a.m[5] * a.m[6] - a.m[3] * a.m[8],
              c02 = a.m[3] * a.m[7] - a.m[4] * a.m[6];
  const float det = a.m[0] * c00 + a.m[1] * c01 + a.m[2] * c02;
  const float scale = a.m[0] + a.m[4] + a.m[8];
  if (!(fabsf(det) > 1e-6f * scale * scale * scale)) return false;
  const float d = 1.0f / det;
  inv = Mat3{{c00 * d, (a.m[2] * a.m[7] - a.m[1] * a.m[8]) * d, (a.m[1] * a.m[5] - a.m[2] * a.m[4]) * d,  //
              c01 * d, (a.m[0] * a.m[8] - a.m[2] * a.m[6]) * d, (a.m[2] * a.m[3] - a.m[0] * a.m[5]) * d,  //
              c02 * d, (a.m[1] * a.m[6] - a.m[0] * a.m[7]) * d, (a.m[0] * a.m[4] - a.m[1] * a.m[3]) * d}};
  return true;
}

// A body held by static friction: contacts that stick do not move over the
// substep, and three or more of them not on one line pin a rigid body, so it
// leaves the substep at rest. Its particles' velocities would otherwise carry
// what the pre-stabilisation lifted out of the scene and the solve let sink
// back: on a slightly uneven fused floor a box at rest read 2.8 cm/s and
// turned 1.2 degrees a second, and never fell asleep. Contacts along a line
// (the edge a box tips over) leave the turn about it free. sum and sum_sq:
// the contact points' sum and sum of outer products (about any nearby
// origin), count of them; n their mean normal; spacing the particles'.
// Pinned where the spread of the points across n has its smaller principal
// variance above (spacing / 4)^2: three neighbours of a lattice at spacing s
// in an L have s^2 / 9, any number on a line 0.
// The covariance of points along a and b, a^T (sum_sq / count - mean mean^T) b,
// from their sum of outer products, inv = 1 / count and their mean.
ARSIM_HD inline float point_covariance(const Mat3& sum_sq, float inv, Vec3 mean, Vec3 a, Vec3 b) {
  return dot(a, sum_sq * b) * inv - dot(a, mean) * dot(b, mean);
}

// q q^T: a point's share of the sum of outer products above.
ARSIM_HD inline Mat3 outer_product(Vec3 q) {
  const float v[3] = {q.x, q.y, q.z};
  Mat3 product;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) product.m[3 * r + c] = v[r] * v[c];
  return product;
}
ARSIM_HD inline void add_outer_product(Mat3& sum_sq, Vec3 q) { sum_sq = sum_sq + outer_product(q); }

ARSIM_HD inline bool contacts_pin_the_body(Vec3 sum, const Mat3& sum_sq, int count, Vec3 n, float spacing) {
  if (count < 3) return false;
  const float inv = 1.0f / float(count);
  const Vec3 mean = sum * inv;
  const Vec3 helper = fabsf(n.x) < 0.9f ? Vec3{1, 0, 0} : Vec3{0, 1, 0};
  const Vec3 t1 = normalized(cross(n, helper)), t2 = cross(n, t1);
  const float c11 = point_covariance(sum_sq, inv, mean, t1, t1), c22 = point_covariance(sum_sq, inv, mean, t2, t2),
              c12 = point_covariance(sum_sq, inv, mean, t1, t2);
  const float half_gap = 0.5f * (c11 - c22);
  const float smaller = 0.5f * (c11 + c22) - sqrtf(half_gap * half_gap + c12 * c12);
  return smaller > 0.0625f * spacing * spacing;
}

// The tangential velocity of a body's contact point r (from its centre of
// mass) on a surface of normal n.
ARSIM_HD inline Vec3 contact_slip(Vec3 v, Vec3 w, Vec3 r, Vec3 n) {
  const Vec3 vc = v + cross(w, r);
  return vc - n * dot(vc, n);
}

// The friction impulse on a body of inverse mass inv_mass and world inverse
// inertia inv_inertia moving at v, w, touching at r (from its centre of mass)
// a surface of normal n, whose contacts changed its centre's velocity along n
// by normal_dv this substep: the impulse that stops the contact point's
// slip if that is within mu times the normal impulse (normal_dv / inv_mass),
// else mu times the normal impulse against the slip. Returns the body's
// changes of velocity and angular velocity.
//
// Friction below the centre tips a body forward; a body standing on a patch
// of contacts is held upright by its normal forces moving forward under it,
// as far as the patch reaches ahead of the point under its centre (support,
// along the slip, or behind it where the torque tips the body backward): a
// cube slides upright below mu = 1. Only the tipping torque beyond what the
// patch holds turns the body (all of it for a ball, which touches at a
// point and so spins up to roll). Without that, the contacts would stop the
// tipping by pinning the body's lowest particles, turning its spin into a
// loss of speed: a box slid 1.2 times as far short of Coulomb's stop as its
// friction alone would take it.
ARSIM_HD inline bool contact_friction_impulse(Vec3 v, Vec3 w, float inv_mass, const Mat3& inv_inertia, Vec3 r, Vec3 n,
                                              float normal_dv, float mu, float support_ahead, float support_behind,
                                              Vec3& dv, Vec3& dw) {
  if (!(normal_dv > 0.0f) || !(inv_mass > 0.0f)) return false;
  const Vec3 slip = contact_slip(v, w, r, n);
  const float speed = norm(slip);
  if (!(speed > 0.0f)) return false;
  const Vec3 t = slip / speed;
  const float normal_impulse = normal_dv / inv_mass;
  // Torque per unit friction impulse, and its tipping part about n x t (the
  // lever's component along -n times the impulse), of which the normal
  // forces hold up to the support times the normal impulse.
  Vec3 torque = cross(t, r);  // r x (-t)
  const Vec3 pitch_axis = cross(n, t);
  const float pitch = dot(torque, pitch_axis);  // > 0: tips forward
  const float support = pitch > 0.0f ? support_ahead : support_behind;
  const float mu_normal = mu * normal_impulse;
  // Held: the part of the pitch that support * N / J covers, J the impulse
  // (at most mu N, so at least support / mu of lever is held).
  const float held = fminf(fabsf(pitch), mu > 0.0f ? fmaxf(support, 0.0f) / mu : 0.0f);
  torque = torque - pitch_axis * (pitch > 0.0f ? held : -held);
  const Vec3 turn = inv_inertia * torque;
  // The contact point's response along t to a unit impulse.
  const float k = fmaxf(inv_mass - dot(turn, cross(r, t)), inv_mass);
  const float impulse = fminf(mu_normal, speed / k);
  dv = t * (-impulse * inv_mass);
  dw = turn * impulse;
  return true;
}

// --- Distance constraint (Mueller et al. 2007, eq. 10-11) --------------------
// C = |p_i - p_j| - rest; the corrections of p_i and p_j, each along the
// pair's line by its share of the inverse masses. Both from one reciprocal
// square root ((len - rest) / len = 1 - rest / len) and one reciprocal, the
// hardware's on the GPU: a sheet's stretch phases are chains of these, one
// after another, and a correctly rounded root and division were most of a
// link's instructions. False (no correction) without mass or length.
ARSIM_HD inline bool distance_corrections(Vec3 pi, Vec3 pj, float wi, float wj, float rest, float stiffness,
                                          Vec3& dpi, Vec3& dpj) {
  const float wsum = wi + wj;
  const Vec3 d = pi - pj;
  const float len2 = dot(d, d);
  if (!(wsum > 0.0f) || len2 < 1e-24f) return false;
  const Vec3 step = d * (stiffness * (1.0f - rest * reciprocal_sqrt(len2)) * reciprocal(wsum));
  dpi = step * -wi;
  dpj = step * wj;
  return true;
}

// --- Dihedral bending (Mueller et al. 2007, section 4.2) ---------------------
// Two triangles (x3, x4, x1) and (x4, x3, x2) share the edge x3-x4; theta is
// the signed angle between their normals. The gradients of theta are those
// of Bridson, Marino and Fedkiw 2003 (section 4): with n1 = (x1-x3)x(x1-x4)
// and n2 = (x2-x4)x(x2-x3),
//   u1 = |E| n1/|n1|^2, u2 = |E| n2/|n2|^2,
//   u3 = ((x1-x4).E/|E|) n1/|n1|^2 + ((x2-x4).E/|E|) n2/|n2|^2,
//   u4 = -((x1-x3).E/|E|) n1/|n1|^2 - ((x2-x3).E/|E|) n2/|n2|^2.
// |E| and 1 / |E| come from one reciprocal square root and the normals'
// scales from reciprocals (on the GPU the hardware's, as in
// distance_corrections). Returns false for degenerate triangles.
ARSIM_HD inline bool dihedral_angle(Vec3 x1, Vec3 x2, Vec3 x3, Vec3 x4, float& theta, Vec3 u[4]) {
  const Vec3 e = x4 - x3;
  const float e2 = dot(e, e);
  const Vec3 n1 = cross(x1 - x3, x1 - x4), n2 = cross(x2 - x4, x2 - x3);
  const float n1sq = dot(n1, n1), n2sq = dot(n2, n2);
  if (e2 < 1e-18f || n1sq < 1e-24f || n2sq < 1e-24f) return false;
  const float inv_elen = reciprocal_sqrt(e2), elen = e2 * inv_elen;
  const Vec3 a = n1 * reciprocal(n1sq), b = n2 * reciprocal(n2sq);
  const Vec3 ehat = e * inv_elen;
  u[0] = a * elen;
  u[1] = b * elen;
  u[2] = a * dot(x1 - x4, ehat) + b * dot(x2 - x4, ehat);
  u[3] = -(a * dot(x1 - x3, ehat)) - b * dot(x2 - x3, ehat);
  // The angle between the normals from the unnormalised ones: atan2 of the
  // sine and the cosine each scaled by |n1| |n2| > 0 is the same angle,
  // without the two square roots and divisions that normalised them (a
  // bending constraint is a link in the cloth's chain of dependent phases).
  theta = atan2f(dot(cross(n2, n1), ehat), dot(n1, n2));  // the sign that makes u its gradient
  return true;
}

// Corrections of the four particles that restore the rest angle, weighted by
// inverse mass (Mueller 2007 eq. 8: dp_i = -C w_i grad_i / sum_j w_j |grad_j|^2).
ARSIM_HD inline bool bending_corrections(const Vec3 x[4], const float w[4], float rest_theta, float stiffness,
                                         Vec3 dp[4]) {
  float theta;
  Vec3 u[4];
  if (!dihedral_angle(x[0], x[1], x[2], x[3], theta, u)) return false;
  float c = theta - rest_theta;
  // The shorter way round when the angle wraps past +-pi.
  if (c > kPi) c -= 2.0f * kPi;
  if (c < -kPi) c += 2.0f * kPi;
  float denom = 0.0f;
  for (int i = 0; i < 4; ++i) denom += w[i] * dot(u[i], u[i]);
  if (!(denom > 1e-20f)) return false;
  const float s = -c * reciprocal(denom) * stiffness;
  for (int i = 0; i < 4; ++i) dp[i] = u[i] * (s * w[i]);
  return true;
}

// --- SPH kernels (Mueller et al. 2003), radius h --------------------------------
// The kernels of one radius with their normalisations computed once: the
// fluid passes evaluate them for every neighbour pair, and a powf of h in
// each evaluation cost more than the rest of the kernel.
struct SphKernels {
  float h, h2, poly6_scale, spiky_scale;
  ARSIM_HD explicit SphKernels(float radius)
      : h(radius),
        h2(radius * radius),
        poly6_scale(315.0f / (64.0f * kPi * powf(radius, 9.0f))),
        spiky_scale(-45.0f / (kPi * powf(radius, 6.0f))) {}

  // Zero at and beyond the radius, without a branch (a select: the host
  // compiler's fmaxf keeps its NaN rules at a cost).
  ARSIM_HD float poly6(float r2) const {
    const float d = r2 < h2 ? h2 - r2 : 0.0f;
    return poly6_scale * d * d * d;
  }
  // Gradient of the spiky kernel at offset d = x_i - x_j (|d| = r).
  ARSIM_HD Vec3 spiky_gradient(Vec3 d, float r) const {
    if (r >= h || r < 1e-12f) return Vec3{0, 0, 0};
    const float s = h - r;
    return d * (spiky_scale * s * s / r);
  }
  // The same from the squared distance r2 = |d|^2, for the neighbour loops:
  // one reciprocal square root gives both r and 1 / r (on the GPU the
  // hardware's approximation, within 2 ulp, where a square root and a
  // division correctly rounded are a dozen instructions each), and no
  // branch: zero at and beyond the radius and for the particle itself.
  ARSIM_HD Vec3 spiky_gradient_sq(Vec3 d, float r2) const {
    const float inv_r = r2 >= 1e-24f ? reciprocal_sqrt(r2) : 0.0f;
    const float r = r2 * inv_r;
    const float s = r < h ? h - r : 0.0f;
    return d * (spiky_scale * s * s * inv_r);
  }
};
ARSIM_HD inline float poly6(float r2, float h) { return SphKernels(h).poly6(r2); }
ARSIM_HD inline Vec3 spiky_gradient(Vec3 d, float r, float h) { return SphKernels(h).spiky_gradient(d, r); }

// --- position based fluids (Macklin and Mueller 2013) ----------------------------
// The density constraint's Lagrange multiplier (their eq. 11; in
// PositionBasedDynamics, computePBFLagrangeMultiplier), from the particle's
// density ratio rho / rho0 (with the solids' and the scene's shares), the sum
// of its constraint's squared gradients and the relaxation epsilon.
// Unilateral: the constraint only resists compression, so a free surface
// neither pulls particles together nor forms clumps (cohesion is a separate,
// explicit force). A particle without mass (pinned, asleep) is not moved.
ARSIM_HD inline float pbf_lambda(float density_ratio, float grad2, float inverse_mass, float eps) {
  const float c = fmaxf(density_ratio - 1.0f, 0.0f);
  return inverse_mass > 0.0f ? -c / (grad2 + eps) : 0.0f;
}

// The artificial pressure s_corr = -k (W(r) / W(dq))^n (their eq. 13) of a
// neighbour pair, from the poly6 value at the pair's distance and 1 / W(dq),
// in the lambdas' unit: inv_lattice_grad2 is 1 / the sum of squared
// gradients in a full lattice, so s_corr compares with a lambda.
ARSIM_HD inline float artificial_pressure(float w_r, float inv_w_dq, float k, int n, float inv_lattice_grad2) {
  // ratio^n by n's bits (n is 1 to 8, SolverParams): a fixed sequence the
  // compiler unrolls, where a loop of n products costs a neighbour loop its
  // branches on every pair.
  float base = w_r * inv_w_dq, pw = 1.0f;
  for (int bit = 0; bit < 4; ++bit) {
    pw *= ((n >> bit) & 1) ? base : 1.0f;
    base *= base;
  }
  return -k * pw * inv_lattice_grad2;
}
// What a rigid body contributes to a fluid particle's density. Each rigid
// particle stands for its lattice cell, the cube of side 2r around it, and
// the cells tile the body, so the body's contribution is the sum over its
// cells of the integral of a kernel over the cube. With a tensor-product
// kernel w(x) w(y) w(z) that integral factors into one function per body
// axis, G(u_x) G(u_y) G(u_z), which is exact for the body's edges and
// corners as well as its faces, and smooth along a face (the G of a row of
// cells sum to one). w is the biweight of support r, so a cell reaches 2r
// along each axis: just what the neighbour grid finds. Without the solid's
// share of density, fluid beside a body lacks neighbours and packs denser
// to make up for it: the fluid under a floating box did, and the box sat
// half a centimetre too deep.
//
// G(u) = integral of w over [u - r, u + r], from the biweight's cumulative
// 1/2 + (15/16)(t - 2t^3/3 + t^5/5), t = x / r; G'(u) = w(u + r) - w(u - r).
ARSIM_HD inline float biweight_cdf(float t) {
  if (t <= -1.0f) return 0.0f;
  if (t >= 1.0f) return 1.0f;
  const float t2 = t * t;
  return 0.5f + 15.0f / 16.0f * t * (1.0f + t2 * (-2.0f / 3.0f + t2 / 5.0f));
}
ARSIM_HD inline float biweight(float t) {
  if (t <= -1.0f || t >= 1.0f) return 0.0f;
  const float a = 1.0f - t * t;
  return 15.0f / 16.0f * a * a;
}
// The cell's weight at body-frame offset u and its gradient (in u).
ARSIM_HD inline float cell_weight(Vec3 u, float radius, Vec3& grad) {
  const float inv = 1.0f / radius;
  const float c[3] = {u.x * inv, u.y * inv, u.z * inv};
  float g[3], dg[3];
  for (int a = 0; a < 3; ++a) {
    g[a] = biweight_cdf(c[a] + 1.0f) - biweight_cdf(c[a] - 1.0f);
    dg[a] = (biweight(c[a] + 1.0f) - biweight(c[a] - 1.0f)) * inv;
  }
  grad = Vec3{dg[0] * g[1] * g[2], g[0] * dg[1] * g[2], g[0] * g[1] * dg[2]};
  return g[0] * g[1] * g[2];
}
// A flat face of cells at distance d from the particle: the weight beyond d.
ARSIM_HD inline float face_weight(float d, float radius) { return 1.0f - biweight_cdf(d / radius); }

// Akinci et al. 2013 cohesion spline C(r), support h.
ARSIM_HD inline float akinci_cohesion(float r, float h) {
  if (r >= h || r <= 0.0f) return 0.0f;
  const float k = 32.0f / (kPi * powf(h, 9.0f));
  const float a = (h - r) * (h - r) * (h - r) * r * r * r;
  if (2.0f * r > h) return k * a;
  return k * (2.0f * a - powf(h, 6.0f) / 64.0f);
}

// --- Rotations ----------------------------------------------------------------
struct Quat {
  float w, x, y, z;
};

ARSIM_HD inline Quat quat_identity() { return Quat{1, 0, 0, 0}; }
ARSIM_HD inline Quat operator*(Quat a, Quat b) {
  return Quat{a.w * b.w - a.x * b.x - a.y * b.y - a.z * b.z, a.w * b.x + a.x * b.w + a.y * b.z - a.z * b.y,
              a.w * b.y - a.x * b.z + a.y * b.w + a.z * b.x, a.w * b.z + a.x * b.y - a.y * b.x + a.z * b.w};
}
ARSIM_HD inline Quat quat_normalized(Quat q) {
  const float n = sqrtf(q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z);
  if (!(n > 0.0f)) return quat_identity();
  return Quat{q.w / n, q.x / n, q.y / n, q.z / n};
}
ARSIM_HD inline Quat quat_axis_angle(Vec3 unit_axis, float angle) {
  const float s = sinf(0.5f * angle);
  return Quat{cosf(0.5f * angle), unit_axis.x * s, unit_axis.y * s, unit_axis.z * s};
}
ARSIM_HD inline Mat3 quat_to_mat(Quat q) {
  const float w = q.w, x = q.x, y = q.y, z = q.z;
  return Mat3{{1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),  //
               2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),  //
               2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)}};
}
ARSIM_HD inline Vec3 column(const Mat3& m, int c) { return Vec3{m.m[c], m.m[3 + c], m.m[6 + c]}; }
ARSIM_HD inline Quat quat_conjugate(Quat q) { return Quat{q.w, -q.x, -q.y, -q.z}; }

// The rotation vector (unit axis times angle, the angle in [0, pi]) of a unit
// quaternion: the angular velocity times the time of the turn.
ARSIM_HD inline Vec3 quat_rotation_vector(Quat q) {
  if (q.w < 0.0f) q = Quat{-q.w, -q.x, -q.y, -q.z};
  const Vec3 v{q.x, q.y, q.z};
  const float s = norm(v);
  if (!(s > 1e-12f)) return v * 2.0f;
  return v * (2.0f * atan2f(s, q.w) / s);
}

// The inertia tensor of a point mass m at q (from the centre).
ARSIM_HD inline Mat3 point_inertia(Vec3 q, float m) {
  const float q2 = dot(q, q);
  const float xy = -(m * q.x * q.y), xz = -(m * q.x * q.z), yz = -(m * q.y * q.z);
  return Mat3{{m * (q2 - q.x * q.x), xy, xz, xy, m * (q2 - q.y * q.y), yz, xz, yz, m * (q2 - q.z * q.z)}};
}
// Adds a point mass m at q (from the centre) to an inertia tensor.
ARSIM_HD inline void add_point_inertia(Mat3& inertia, Vec3 q, float m) { inertia = inertia + point_inertia(q, m); }

// q turned by the rotation vector r (Rodrigues' formula).
ARSIM_HD inline Vec3 rotate_by(Vec3 r, Vec3 q) {
  const float angle = norm(r);
  if (!(angle > 1e-12f)) return q + cross(r, q);
  const Vec3 a = r / angle;
  const float c = cosf(angle), s = sinf(angle);
  return q * c + cross(a, q) * s + a * (dot(a, q) * (1.0f - c));
}

constexpr float kRotationConverged = 1e-6f;  // radians: a Newton step this small ends extract_rotation

// The rotation of a deformation A (the polar decomposition's R): the R that
// maximises tr(R^T A), found from a guess q (last step's rotation) by
// rotating by the "torque" tau = sum_c R_c x A_c that aligns R's columns with
// A's, as in Mueller, Bender, Chentanez and Macklin 2016, "A robust method to
// extract the rotational part of deformations". Their step is tau / tr(M),
// M = A R^T, which converges slowly about any axis along which A is small
// next to the rest: a box standing on one edge, whose edge particles weigh
// most in the match, then takes thousands of steps to topple and seems to
// balance. Here the step is Newton's, tau solved against the second
// derivative H = tr(M) I - sym(M), which converges in a few steps whatever
// the anisotropy. Near-singular H (flat and collinear shapes, where A leaves
// some rotation free) is damped by a small multiple of tr(M), and where H is
// not positive definite (far from the optimum) the step is Mueller's. Both
// stay defined for singular A, where the guess's freedom is kept.
ARSIM_HD inline Quat extract_rotation(const Mat3& A, Quat q, int iterations) {
  for (int it = 0; it < iterations; ++it) {
    const Mat3 R = quat_to_mat(q);
    Vec3 torque{0, 0, 0};
    float align = 0.0f;
    for (int c = 0; c < 3; ++c) {
      torque += cross(column(R, c), column(A, c));
      align += dot(column(R, c), column(A, c));
    }
    // H = tr(M) I - (M + M^T) / 2 with M = A R^T, plus the damping.
    const Mat3 M = A * transpose(R);
    const float tr = M.m[0] + M.m[4] + M.m[8];
    const float damp = 1e-4f * fabsf(tr) + 1e-12f;
    const float h00 = tr - M.m[0] + damp, h11 = tr - M.m[4] + damp, h22 = tr - M.m[8] + damp;
    const float h01 = -0.5f * (M.m[1] + M.m[3]), h02 = -0.5f * (M.m[2] + M.m[6]), h12 = -0.5f * (M.m[5] + M.m[7]);
    // Cholesky of H; fails where H is not positive definite.
    Vec3 omega;
    const float l00s = h00;
    bool newton = l00s > 0.0f;
    if (newton) {
      const float l00 = sqrtf(l00s), l10 = h01 / l00, l20 = h02 / l00;
      const float l11s = h11 - l10 * l10;
      newton = l11s > 0.0f;
      if (newton) {
        const float l11 = sqrtf(l11s), l21 = (h12 - l20 * l10) / l11;
        const float l22s = h22 - l20 * l20 - l21 * l21;
        newton = l22s > 0.0f;
        if (newton) {
          const float l22 = sqrtf(l22s);
          const float y0 = torque.x / l00, y1 = (torque.y - l10 * y0) / l11, y2 = (torque.z - l20 * y0 - l21 * y1) / l22;
          omega.z = y2 / l22;
          omega.y = (y1 - l21 * omega.z) / l11;
          omega.x = (y0 - l10 * omega.y - l20 * omega.z) / l00;
        }
      }
    }
    if (!newton) omega = torque / (fabsf(align) + 1e-9f);
    float angle = norm(omega);
    if (!(angle > 1e-9f) || !std::isfinite(angle)) break;
    const float step = fminf(angle, 1.0f);  // a Newton step beyond a radian is outside its quadratic model
    q = quat_normalized(quat_axis_angle(omega / angle, step) * q);
    // Near the optimum Newton's steps shrink quadratically: after one under
    // a microradian what is left is below what a float quaternion resolves,
    // and further steps only turn q by its rounding.
    if (newton && angle < kRotationConverged) break;
  }
  return q;
}


// --- shape matching (Mueller, Heidelberger, Teschner and Gross 2005) -------------
constexpr float kContactWeight = 1e4f;  // shape-matching weight of a particle touching the scene

struct ShapeMatch {
  Quat rotation;
  Vec3 center;
};

// The weighted match of a body's particles i in [first, first + count):
// position(i) where the particle is, rest(i) its offset in the body frame,
// weight(i) its mass in the match. The rotation is extract_rotation of
// A = sum m (p - c) (q - q_c)^T (Mueller et al. 2005, eq. 7) from the guess
// (the body's last rotation), and the centre of mass follows from the
// weighted match. Sums are of offsets from the last centre `ref` rather than
// of positions: the float rounding of a centroid at ~1 m from the origin is a
// bias of ~1e-7 m per iteration, which becomes a velocity error of 1e-5 m/s.
// The sums of a match's first pass.
struct MatchSums {
  Vec3 offset, rest_offset;
  float mass;
};
ARSIM_HD inline MatchSums operator+(const MatchSums& a, const MatchSums& b) {
  return MatchSums{a.offset + b.offset, a.rest_offset + b.rest_offset, a.mass + b.mass};
}

// The body's sums over its particles go through lanes (core/lanes.h): in
// order on one thread, or shared by a group of GPU threads.
template <class Lanes, class Position, class Rest, class Weight>
ARSIM_HD inline ShapeMatch match_shape(const Lanes& lanes, int first, int count, Vec3 ref, Quat guess,
                                       Position position, Rest rest, Weight weight) {
  const MatchSums sums = lanes.template sum<MatchSums>(first, count, [&](int i) {
    const float m = weight(i);
    return MatchSums{(position(i) - ref) * m, rest(i) * m, m};
  });
  const Vec3 off = sums.offset / sums.mass;
  const Vec3 rest_off = sums.rest_offset / sums.mass;
  const Mat3 A = lanes.template sum<Mat3>(first, count, [&](int i) {
    const float m = weight(i);
    const Vec3 d = (position(i) - ref - off) * m, q = rest(i) - rest_off;
    return Mat3{{d.x * q.x, d.x * q.y, d.x * q.z, d.y * q.x, d.y * q.y, d.y * q.z, d.z * q.x, d.z * q.y, d.z * q.z}};
  });
  ShapeMatch match;
  match.rotation = extract_rotation(A, guess, 8);
  match.center = ref + off - quat_to_mat(match.rotation) * rest_off;
  return match;
}
template <class Position, class Rest, class Weight>
ARSIM_HD inline ShapeMatch match_shape(int first, int count, Vec3 ref, Quat guess, Position position, Rest rest,
                                       Weight weight) {
  return match_shape(SerialLanes{}, first, count, ref, guess, position, rest, weight);
}

}  // namespace arsim::solver
