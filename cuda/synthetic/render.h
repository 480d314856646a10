#pragma once
// Rendering of a synthetic scene as a Kinect v1 would see it.
#include <cstdint>

#include "core/image.h"
#include "core/math.h"
#include "core/intrinsics.h"
#include "synthetic/scene.h"

namespace arsim::synthetic {

// Kinect v1 depth error model. Axial noise grows with depth squared (Nguyen,
// Izadi, Lovell 2012: sigma_z = 0.0012 + 0.0019 (z - 0.4)^2 m); depth is
// quantised in disparity (1/8 pixel over a 7.5 cm baseline and 580 px focal
// length, so the step is about z^2 / 348 m); surfaces seen at grazing angles
// and pixels on depth edges return no measurement.
struct KinectNoise {
  bool enabled = true;
  float min_depth_m = 0.5f, max_depth_m = 5.0f;
  float sigma_a = 0.0012f, sigma_b = 0.0019f, sigma_z0 = 0.4f;
  bool quantise = true;
  float baseline_m = 0.075f, focal_px = 580.0f, subpixel = 8.0f;
  float grazing_hole_cos = 0.20f;  // always a hole below this cosine of incidence
  float grazing_ramp_cos = 0.35f;  // holes become likely from here down
  float edge_jump_rel = 0.04f;     // a neighbour this much nearer/farther (relative) makes an edge
  float edge_hole_probability = 0.6f;
  float color_noise = 2.0f;  // 8-bit units, std-dev
};

struct RenderTargets {
  ImageView<float> clean_depth;  // scratch: exact depth
  ImageView<Vec3> clean_normal;  // scratch: camera-frame normal
  ImageView<float> depth;        // output: metres, 0 = no measurement
  ImageView<Rgb8> color;         // output: registered colour
};

void render_kinect_frame(const SceneDesc& scene, const Intrinsics& k, const Rigid3& cam_to_world,
                         const KinectNoise& noise, uint32_t seed, uint32_t frame, const RenderTargets& targets);

// Counter-based random numbers, the same on both backends.
ARSIM_HD inline uint32_t hash_u32(uint32_t x) {
  x ^= x >> 16;
  x *= 0x7feb352du;
  x ^= x >> 15;
  x *= 0x846ca68bu;
  x ^= x >> 16;
  return x;
}
ARSIM_HD inline float uniform01(uint32_t seed, uint32_t frame, uint32_t pixel, uint32_t stream) {
  const uint32_t h = hash_u32(hash_u32(hash_u32(seed ^ (stream * 0x9e3779b9u)) + frame) + pixel);
  return (float(h >> 8) + 0.5f) * (1.0f / 16777216.0f);
}

}  // namespace arsim::synthetic
