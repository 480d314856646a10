#include "synthetic/render.h"

#include "core/parallel.h"

namespace arsim::synthetic {

namespace {

ARSIM_HD inline float pattern_factor(const Material& m, Vec3 p) {
  const float s = m.pattern_scale_m > 0.0f ? m.pattern_scale_m : 1.0f;
  if (m.pattern == 1.0f) {
    const int c = int(floorf(p.x / s)) + int(floorf(p.y / s)) + int(floorf(p.z / s));
    return (c & 1) ? 0.72f : 1.0f;
  }
  if (m.pattern == 2.0f) return 0.82f + 0.18f * sinf(6.2831853f * (p.x + p.z) / s);
  if (m.pattern == 3.0f) return 0.85f + 0.15f * sinf(6.2831853f * (p.x + 0.05f * sinf(p.z * 23.0f)) / s);
  return 1.0f;
}

ARSIM_HD inline uint8_t to_srgb8(float linear, float noise) {
  const float c = linear <= 0.0031308f ? 12.92f * linear : 1.055f * powf(linear, 1.0f / 2.4f) - 0.055f;
  return uint8_t(clampf(c * 255.0f + noise + 0.5f, 0.0f, 255.0f));
}

ARSIM_HD inline float gaussian(uint32_t seed, uint32_t frame, uint32_t pixel, uint32_t stream) {
  const float u1 = uniform01(seed, frame, pixel, stream), u2 = uniform01(seed, frame, pixel, stream + 1);
  return sqrtf(-2.0f * logf(u1)) * cosf(6.2831853f * u2);
}

}  // namespace

void render_kinect_frame(const SceneDesc& scene, const Intrinsics& k, const Rigid3& cam_to_world,
                         const KinectNoise& noise, uint32_t seed, uint32_t frame, const RenderTargets& out) {
  const Rigid3 T = cam_to_world;
  const SceneDesc sc = scene;
  const Vec3 light = normalized(Vec3{0.3f, 1.0f, 0.2f});
  // Pass 1: exact depth, normal and shaded colour by analytic ray casting.
  parallel_for_2d("synthetic_trace", k.width, k.height, [=] ARSIM_DEVICE_LAMBDA(int x, int y) {
    const int pix = y * k.width + x;
    const Vec3 ray_cam = k.unproject(float(x), float(y), 1.0f);
    const float ray_len = norm(ray_cam);
    const Vec3 dir = rotate(T, ray_cam / ray_len);
    float t;
    Vec3 n;
    int mat = 0;
    if (!scene_raycast(sc, T.t, dir, 0.01f, t, n, mat)) {
      out.clean_depth[pix] = 0.0f;
      out.clean_normal[pix] = invalid_vec3();
      out.color[pix] = Rgb8{0, 0, 0};
      return;
    }
    const Vec3 p = T.t + dir * t;
    out.clean_depth[pix] = t / ray_len;
    out.clean_normal[pix] = rotate(inverse(T), n);
    const Material m = sc.materials[mat < 0 ? 0 : mat];
    const float shade = (0.35f + 0.65f * fmaxf(0.0f, dot(n, light))) * pattern_factor(m, p);
    const float cn = noise.enabled ? noise.color_noise : 0.0f;
    out.color[pix] = Rgb8{to_srgb8(m.albedo.x * shade, cn * gaussian(seed, frame, pix, 10)),
                          to_srgb8(m.albedo.y * shade, cn * gaussian(seed, frame, pix, 12)),
                          to_srgb8(m.albedo.z * shade, cn * gaussian(seed, frame, pix, 14))};
  });

  // Pass 2: the sensor's errors, which need the neighbours' exact depth.
  const ImageView<float> clean = out.clean_depth;
  const ImageView<Vec3> normals = out.clean_normal;
  const ImageView<float> depth = out.depth;
  const KinectNoise nz = noise;
  parallel_for_2d("synthetic_kinect_noise", k.width, k.height, [=] ARSIM_DEVICE_LAMBDA(int x, int y) {
    const int pix = y * k.width + x;
    const float z = clean[pix];
    depth[pix] = 0.0f;
    if (z <= 0.0f) return;
    if (!nz.enabled) {
      depth[pix] = z;
      return;
    }
    if (z < nz.min_depth_m || z > nz.max_depth_m) return;
    const Vec3 ray = normalized(k.unproject(float(x), float(y), 1.0f));
    const float incidence = fabsf(dot(normals[pix], ray));
    if (incidence < nz.grazing_hole_cos) return;
    if (incidence < nz.grazing_ramp_cos) {
      const float p_hole = (nz.grazing_ramp_cos - incidence) / (nz.grazing_ramp_cos - nz.grazing_hole_cos);
      if (uniform01(seed, frame, pix, 1) < p_hole) return;
    }
    const int nbx[4] = {-1, 1, 0, 0}, nby[4] = {0, 0, -1, 1};
    for (int i = 0; i < 4; ++i) {
      const int xx = x + nbx[i], yy = y + nby[i];
      if (xx < 0 || yy < 0 || xx >= k.width || yy >= k.height) continue;
      const float zn = clean(xx, yy);
      if (zn <= 0.0f || fabsf(zn - z) > nz.edge_jump_rel * z) {
        if (uniform01(seed, frame, pix, 2) < nz.edge_hole_probability) return;
        break;
      }
    }
    const float dz = z - nz.sigma_z0;
    const float sigma = nz.sigma_a + nz.sigma_b * dz * dz;
    float zm = z + sigma * gaussian(seed, frame, pix, 3);
    if (nz.quantise) {
      const float fb = nz.subpixel * nz.focal_px * nz.baseline_m;  // disparity * z, in 1/8 px * m
      const float disparity = rintf(fb / zm);
      zm = disparity > 0.0f ? fb / disparity : 0.0f;
    }
    depth[pix] = zm;
  });
}

}  // namespace arsim::synthetic
