#include "render/gl_math.h"

#include <cmath>

namespace arsim::render {

Mat4 identity4() { return {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1}; }

Mat4 multiply(const Mat4& a, const Mat4& b) {
  Mat4 c{};
  for (int col = 0; col < 4; ++col)
    for (int row = 0; row < 4; ++row) {
      float s = 0;
      for (int k = 0; k < 4; ++k) s += a[k * 4 + row] * b[col * 4 + k];
      c[col * 4 + row] = s;
    }
  return c;
}

Mat4 model_matrix(const Mat3& R, const Vec3f& t) {
  Mat4 m{};
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) m[c * 4 + r] = R[r * 3 + c];
    m[12 + r] = t[r];
  }
  m[15] = 1;
  return m;
}

Mat4 view_from_pose(const Mat3& R, const Vec3f& t) {
  Mat4 m{};
  const float flip[3] = {1, -1, -1};  // camera (y down, z forward) to OpenGL eye (y up, -z forward)
  for (int r = 0; r < 3; ++r) {
    // Row r of R^T is column r of R.
    float dot = 0;
    for (int k = 0; k < 3; ++k) {
      m[k * 4 + r] = flip[r] * R[k * 3 + r];
      dot += R[k * 3 + r] * t[k];
    }
    m[12 + r] = -flip[r] * dot;
  }
  m[15] = 1;
  return m;
}

Mat4 projection_from_intrinsics(float fx, float fy, float cx, float cy, int w, int h, float n, float f) {
  Mat4 p{};
  p[0] = 2 * fx / float(w);
  p[5] = 2 * fy / float(h);
  p[8] = 1 - 2 * cx / float(w);
  p[9] = 2 * cy / float(h) - 1;
  p[10] = -(f + n) / (f - n);
  p[11] = -1;
  p[14] = -2 * f * n / (f - n);
  return p;
}

ViewCamera pinhole_camera(const Mat3& R, const Vec3f& t, float fx, float fy, float cx, float cy, int w, int h,
                          float near_m, float far_m) {
  return {view_from_pose(R, t), projection_from_intrinsics(fx, fy, cx, cy, w, h, near_m, far_m)};
}

Mat3 quaternion_rotation(float x, float y, float z, float w) {
  const float n = std::sqrt(x * x + y * y + z * z + w * w);
  if (n < 1e-6f) return {1, 0, 0, 0, 1, 0, 0, 0, 1};
  const float a = x / n, b = y / n, c = z / n, d = w / n;
  return {1 - 2 * (b * b + c * c), 2 * (a * b - c * d),     2 * (a * c + b * d),
          2 * (a * b + c * d),     1 - 2 * (a * a + c * c), 2 * (b * c - a * d),
          2 * (a * c - b * d),     2 * (b * c + a * d),     1 - 2 * (a * a + b * b)};
}

}  // namespace arsim::render
