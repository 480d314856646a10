#pragma once
// The matrices the renderer hands OpenGL (column-major 4x4), built from the
// poses and intrinsics of the rest of arsim: camera frames are x right,
// y down, z forward (the Kinect's); OpenGL's eye looks down -z with y up.
#include <array>

namespace arsim::render {

using Mat4 = std::array<float, 16>;
using Mat3 = std::array<float, 9>;  // row-major, as arsim's Mat3
using Vec3f = std::array<float, 3>;

struct ViewCamera {
  Mat4 view;        // world to OpenGL eye
  Mat4 projection;  // eye to clip
};

Mat4 identity4();
Mat4 multiply(const Mat4& a, const Mat4& b);
// Body (or camera) frame to world as a model matrix.
Mat4 model_matrix(const Mat3& R, const Vec3f& t);
// World to the OpenGL eye of a camera-to-world pose (R, t).
Mat4 view_from_pose(const Mat3& R, const Vec3f& t);
// The pinhole camera of these intrinsics (pixels) for an image of w x h,
// with depth kept between near and far (metres).
Mat4 projection_from_intrinsics(float fx, float fy, float cx, float cy, int w, int h, float near_m, float far_m);
// Both for a camera at pose (R, t) with these intrinsics.
ViewCamera pinhole_camera(const Mat3& R, const Vec3f& t, float fx, float fy, float cx, float cy, int w, int h,
                          float near_m = 0.05f, float far_m = 50.0f);
// The rotation of a unit quaternion (x, y, z, w), row-major; identity for a zero one.
Mat3 quaternion_rotation(float x, float y, float z, float w);

}  // namespace arsim::render
