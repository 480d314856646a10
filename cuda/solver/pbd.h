#pragma once
// The solver's per-constraint math as small pure functions, each with where it
// comes from, so every one can be tested on its own apart from the
// bookkeeping of the kernels that call it.
#include <cmath>

#include "core/hd.h"
#include "core/math.h"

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

// --- Particle-particle contact ----------------------------------------------
// Non-penetration |p_i - p_j| >= distance with friction, the correction of
// particle i alone (its neighbour computes its own half, so the kernel needs
// no atomics). w are inverse masses; x the positions at the start of the step.
ARSIM_HD inline bool contact_correction(Vec3 pi, Vec3 pj, Vec3 xi, Vec3 xj, float wi, float wj, float distance,
                                        float mu_s, float mu_k, Vec3& correction) {
  const float wsum = wi + wj;
  if (!(wsum > 0.0f) || wi <= 0.0f) return false;
  const Vec3 d = pi - pj;
  const float len2 = dot(d, d);
  if (len2 >= distance * distance || len2 < 1e-20f) return false;
  const float len = sqrtf(len2);
  const Vec3 n = d / len;
  const float depth = distance - len;
  const float share = wi / wsum;
  const Vec3 rel = (pi - xi) - (pj - xj);
  correction = n * (depth * share) - friction_correction(rel, n, depth, mu_s, mu_k) * share;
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

// --- Distance constraint (Mueller et al. 2007, eq. 10-11) --------------------
// C = |p_i - p_j| - rest; the correction of p_i (p_j gets the mirror image
// scaled by its own inverse mass).
ARSIM_HD inline Vec3 distance_correction(Vec3 pi, Vec3 pj, float wi, float wj, float rest, float stiffness) {
  const float wsum = wi + wj;
  const Vec3 d = pi - pj;
  const float len = norm(d);
  if (!(wsum > 0.0f) || len < 1e-12f) return Vec3{0, 0, 0};
  return d * (-(wi / wsum) * (len - rest) / len * stiffness);
}

// --- Dihedral bending (Mueller et al. 2007, section 4.2) ---------------------
// Two triangles (x3, x4, x1) and (x4, x3, x2) share the edge x3-x4; theta is
// the signed angle between their normals. The gradients of theta are those
// of Bridson, Marino and Fedkiw 2003 (section 4): with n1 = (x1-x3)x(x1-x4)
// and n2 = (x2-x4)x(x2-x3),
//   u1 = |E| n1/|n1|^2, u2 = |E| n2/|n2|^2,
//   u3 = ((x1-x4).E/|E|) n1/|n1|^2 + ((x2-x4).E/|E|) n2/|n2|^2,
//   u4 = -((x1-x3).E/|E|) n1/|n1|^2 - ((x2-x3).E/|E|) n2/|n2|^2.
// Returns false for degenerate triangles.
ARSIM_HD inline bool dihedral_angle(Vec3 x1, Vec3 x2, Vec3 x3, Vec3 x4, float& theta, Vec3 u[4]) {
  const Vec3 e = x4 - x3;
  const float elen = norm(e);
  const Vec3 n1 = cross(x1 - x3, x1 - x4), n2 = cross(x2 - x4, x2 - x3);
  const float n1sq = dot(n1, n1), n2sq = dot(n2, n2);
  if (elen < 1e-9f || n1sq < 1e-24f || n2sq < 1e-24f) return false;
  const Vec3 a = n1 / n1sq, b = n2 / n2sq;
  const Vec3 ehat = e / elen;
  u[0] = a * elen;
  u[1] = b * elen;
  u[2] = a * dot(x1 - x4, ehat) + b * dot(x2 - x4, ehat);
  u[3] = -(a * dot(x1 - x3, ehat)) - b * dot(x2 - x3, ehat);
  const Vec3 m1 = n1 / sqrtf(n1sq), m2 = n2 / sqrtf(n2sq);
  theta = atan2f(dot(cross(m2, m1), ehat), dot(m1, m2));  // the sign that makes u its gradient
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
  const float s = -c / denom * stiffness;
  for (int i = 0; i < 4; ++i) dp[i] = u[i] * (s * w[i]);
  return true;
}

// --- SPH kernels (Mueller et al. 2003), radius h --------------------------------
ARSIM_HD inline float poly6(float r2, float h) {
  const float h2 = h * h;
  if (r2 >= h2) return 0.0f;
  const float d = h2 - r2;
  return 315.0f / (64.0f * kPi * powf(h, 9.0f)) * d * d * d;
}
// Gradient of the spiky kernel at offset d = x_i - x_j (|d| = r).
ARSIM_HD inline Vec3 spiky_gradient(Vec3 d, float r, float h) {
  if (r >= h || r < 1e-12f) return Vec3{0, 0, 0};
  const float s = h - r;
  return d * (-45.0f / (kPi * powf(h, 6.0f)) * s * s / r);
}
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

// The rotation of a deformation A (the polar decomposition's R), by Mueller,
// Bender, Chentanez and Macklin 2016, "A robust method to extract the
// rotational part of deformations": starting from a guess q (last step's
// rotation), rotate by the angular "torque" that aligns R's columns with A's.
// Unlike an SVD or a Newton polar iteration it stays defined for flat and
// collinear particle sets (A singular), where it keeps the guess's freedom.
ARSIM_HD inline Quat extract_rotation(const Mat3& A, Quat q, int iterations) {
  for (int it = 0; it < iterations; ++it) {
    const Mat3 R = quat_to_mat(q);
    Vec3 torque{0, 0, 0};
    float align = 0.0f;
    for (int c = 0; c < 3; ++c) {
      torque += cross(column(R, c), column(A, c));
      align += dot(column(R, c), column(A, c));
    }
    const Vec3 omega = torque / (fabsf(align) + 1e-9f);
    const float angle = norm(omega);
    if (!(angle > 1e-9f)) break;
    q = quat_normalized(quat_axis_angle(omega / angle, angle) * q);
  }
  return q;
}

}  // namespace arsim::solver
