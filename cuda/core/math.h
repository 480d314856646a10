#pragma once
// Small POD math types for device code (Eigen stays on the host).
#include <cmath>
#include <cstdint>

#include "core/hd.h"

namespace arsim {

struct Vec3 {
  float x, y, z;
};

struct Vec4 {
  float x, y, z, w;
};

struct Int3 {
  int x, y, z;
};

struct Rgb8 {
  uint8_t r, g, b;
};

ARSIM_HD inline Vec3 vec3(float x, float y, float z) { return Vec3{x, y, z}; }
ARSIM_HD inline Vec3 operator+(Vec3 a, Vec3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
ARSIM_HD inline Vec3 operator-(Vec3 a, Vec3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
ARSIM_HD inline Vec3 operator-(Vec3 a) { return {-a.x, -a.y, -a.z}; }
ARSIM_HD inline Vec3 operator*(Vec3 a, float s) { return {a.x * s, a.y * s, a.z * s}; }
ARSIM_HD inline Vec3 operator*(float s, Vec3 a) { return {a.x * s, a.y * s, a.z * s}; }
ARSIM_HD inline Vec3 operator/(Vec3 a, float s) { return a * (1.0f / s); }
ARSIM_HD inline Vec3& operator+=(Vec3& a, Vec3 b) { a = a + b; return a; }
ARSIM_HD inline Vec3& operator-=(Vec3& a, Vec3 b) { a = a - b; return a; }
ARSIM_HD inline Vec3 mul(Vec3 a, Vec3 b) { return {a.x * b.x, a.y * b.y, a.z * b.z}; }
ARSIM_HD inline float dot(Vec3 a, Vec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
ARSIM_HD inline Vec3 cross(Vec3 a, Vec3 b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
ARSIM_HD inline float norm(Vec3 a) { return sqrtf(dot(a, a)); }
// 1 / sqrt(x): on the GPU the hardware's approximation (rsqrtf, within 2
// ulp), on the CPU the correctly rounded quotient.
ARSIM_HD inline float reciprocal_sqrt(float x) {
#if defined(__CUDA_ARCH__)
  return rsqrtf(x);
#else
  return 1.0f / sqrtf(x);
#endif
}
// 1 / x: on the GPU the hardware's approximation (within 2 ulp; a
// correctly rounded division is a refinement and a slow path's branch), on
// the CPU the correctly rounded quotient.
ARSIM_HD inline float reciprocal(float x) {
#if defined(__CUDA_ARCH__)
  return __fdividef(1.0f, x);
#else
  return 1.0f / x;
#endif
}
ARSIM_HD inline Vec3 normalized(Vec3 a) {
  float n = norm(a);
  return n > 0.0f ? a / n : Vec3{0.0f, 0.0f, 0.0f};
}
ARSIM_HD inline Vec3 vmin(Vec3 a, Vec3 b) { return {fminf(a.x, b.x), fminf(a.y, b.y), fminf(a.z, b.z)}; }
ARSIM_HD inline Vec3 vmax(Vec3 a, Vec3 b) { return {fmaxf(a.x, b.x), fmaxf(a.y, b.y), fmaxf(a.z, b.z)}; }
ARSIM_HD inline Vec3 vabs(Vec3 a) { return {fabsf(a.x), fabsf(a.y), fabsf(a.z)}; }
ARSIM_HD inline float max_component(Vec3 a) { return fmaxf(a.x, fmaxf(a.y, a.z)); }
ARSIM_HD inline bool is_finite(Vec3 a) { return std::isfinite(a.x) && std::isfinite(a.y) && std::isfinite(a.z); }
ARSIM_HD inline float clampf(float v, float lo, float hi) { return fminf(fmaxf(v, lo), hi); }

// Minimum, maximum and clamp of operands that are never NaN, for per-voxel
// and per-sample loops: a comparison the host compiler inlines, where fminf
// and fmaxf are calls into libm (for their rules on NaN); on the GPU the same
// instruction as fminf.
ARSIM_HD inline float min_finite(float a, float b) { return a < b ? a : b; }
ARSIM_HD inline float max_finite(float a, float b) { return a > b ? a : b; }
ARSIM_HD inline float clamp_finite(float v, float lo, float hi) { return v < lo ? lo : (v > hi ? hi : v); }
ARSIM_HD inline int clampi(int v, int lo, int hi) { return v < lo ? lo : (v > hi ? hi : v); }

// Row-major 3x3 matrix.
struct Mat3 {
  float m[9];
  ARSIM_HD float operator()(int r, int c) const { return m[3 * r + c]; }
  ARSIM_HD float& operator()(int r, int c) { return m[3 * r + c]; }
};

ARSIM_HD inline Mat3 mat3_identity() { return Mat3{{1, 0, 0, 0, 1, 0, 0, 0, 1}}; }
ARSIM_HD inline Vec3 operator*(const Mat3& a, Vec3 v) {
  return {a.m[0] * v.x + a.m[1] * v.y + a.m[2] * v.z, a.m[3] * v.x + a.m[4] * v.y + a.m[5] * v.z,
          a.m[6] * v.x + a.m[7] * v.y + a.m[8] * v.z};
}
ARSIM_HD inline Mat3 operator*(const Mat3& a, const Mat3& b) {
  Mat3 c;
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < 3; ++k)
      c.m[3 * r + k] = a.m[3 * r] * b.m[k] + a.m[3 * r + 1] * b.m[3 + k] + a.m[3 * r + 2] * b.m[6 + k];
  return c;
}
ARSIM_HD inline Mat3 operator+(const Mat3& a, const Mat3& b) {
  Mat3 c;
  for (int k = 0; k < 9; ++k) c.m[k] = a.m[k] + b.m[k];
  return c;
}
ARSIM_HD inline Mat3 transpose(const Mat3& a) {
  return Mat3{{a.m[0], a.m[3], a.m[6], a.m[1], a.m[4], a.m[7], a.m[2], a.m[5], a.m[8]}};
}

// Rigid transform x' = R x + t (camera-to-world when it is a camera pose).
struct Rigid3 {
  Mat3 R;
  Vec3 t;
};

ARSIM_HD inline Rigid3 rigid_identity() { return Rigid3{mat3_identity(), Vec3{0, 0, 0}}; }
ARSIM_HD inline Vec3 operator*(const Rigid3& T, Vec3 p) { return T.R * p + T.t; }
ARSIM_HD inline Vec3 rotate(const Rigid3& T, Vec3 v) { return T.R * v; }
ARSIM_HD inline Rigid3 operator*(const Rigid3& a, const Rigid3& b) { return Rigid3{a.R * b.R, a.R * b.t + a.t}; }
ARSIM_HD inline Rigid3 inverse(const Rigid3& T) {
  Mat3 Rt = transpose(T.R);
  return Rigid3{Rt, -(Rt * T.t)};
}

}  // namespace arsim
