#include "fusion/preprocess.h"

#include "core/parallel.h"

namespace arsim::fusion {

void bilateral_filter(ImageView<const float> in, ImageView<float> out, const BilateralParams& p) {
  const float inv_s = -0.5f / (p.sigma_space_px * p.sigma_space_px);
  const float inv_d = -0.5f / (p.sigma_depth_m * p.sigma_depth_m);
  const int r = p.radius_px;
  parallel_for_2d("bilateral_filter", in.width, in.height, [=] ARSIM_DEVICE_LAMBDA(int x, int y) {
    const float c = in(x, y);
    if (c <= 0.0f) {
      out(x, y) = 0.0f;
      return;
    }
    float sum = 0.0f, wsum = 0.0f;
    for (int dy = -r; dy <= r; ++dy) {
      const int yy = y + dy;
      if (yy < 0 || yy >= in.height) continue;
      for (int dx = -r; dx <= r; ++dx) {
        const int xx = x + dx;
        if (xx < 0 || xx >= in.width) continue;
        const float d = in(xx, yy);
        if (d <= 0.0f) continue;
        const float w = expf(float(dx * dx + dy * dy) * inv_s + (d - c) * (d - c) * inv_d);
        sum += w * d;
        wsum += w;
      }
    }
    out(x, y) = sum / wsum;
  });
}

void pyramid_down(ImageView<const float> in, ImageView<float> out, float sigma_depth_m) {
  const float thresh = 3.0f * sigma_depth_m;
  parallel_for_2d("pyramid_down", out.width, out.height, [=] ARSIM_DEVICE_LAMBDA(int x, int y) {
    float ref = 0.0f, sum = 0.0f;
    int n = 0;
    for (int dy = 0; dy < 2; ++dy)
      for (int dx = 0; dx < 2; ++dx) {
        const float d = in(2 * x + dx, 2 * y + dy);
        if (d <= 0.0f) continue;
        if (n == 0) ref = d;
        if (fabsf(d - ref) <= thresh) {
          sum += d;
          ++n;
        }
      }
    out(x, y) = n ? sum / float(n) : 0.0f;
  });
}

void vertex_map(ImageView<const float> depth, const Intrinsics& k, ImageView<Vec3> vertices) {
  parallel_for_2d("vertex_map", depth.width, depth.height, [=] ARSIM_DEVICE_LAMBDA(int x, int y) {
    const float d = depth(x, y);
    vertices(x, y) = d > 0.0f ? k.unproject(float(x), float(y), d) : invalid_vec3();
  });
}

void normal_map(ImageView<const Vec3> vertices, ImageView<Vec3> normals, float max_jump_m) {
  parallel_for_2d("normal_map", vertices.width, vertices.height, [=] ARSIM_DEVICE_LAMBDA(int x, int y) {
    normals(x, y) = invalid_vec3();
    if (x < 1 || y < 1 || x + 1 >= vertices.width || y + 1 >= vertices.height) return;
    const Vec3 c = vertices(x, y);
    const Vec3 l = vertices(x - 1, y), r = vertices(x + 1, y);
    const Vec3 u = vertices(x, y - 1), d = vertices(x, y + 1);
    if (!is_valid(c) || !is_valid(l) || !is_valid(r) || !is_valid(u) || !is_valid(d)) return;
    if (fabsf(l.z - c.z) > max_jump_m || fabsf(r.z - c.z) > max_jump_m || fabsf(u.z - c.z) > max_jump_m ||
        fabsf(d.z - c.z) > max_jump_m)
      return;
    Vec3 n = normalized(cross(r - l, d - u));
    if (dot(n, c) > 0.0f) n = -n;  // face the camera at the origin
    normals(x, y) = n;
  });
}

namespace {
ARSIM_HD inline float luma(Rgb8 c) { return (0.299f * c.r + 0.587f * c.g + 0.114f * c.b) * (1.0f / 255.0f); }
}  // namespace

void intensity_image(ImageView<const Rgb8> color, ImageView<float> intensity) {
  parallel_for("intensity_image", intensity.size(),
               [=] ARSIM_DEVICE_LAMBDA(int i) { intensity[i] = luma(color[i]); });
}

void model_intensity_image(ImageView<const Rgb8> colors, ImageView<const Vec3> vertices, ImageView<float> intensity) {
  parallel_for("model_intensity_image", intensity.size(), [=] ARSIM_DEVICE_LAMBDA(int i) {
    const Rgb8 c = colors[i];
    const bool coloured = c.r != 0 || c.g != 0 || c.b != 0;
    intensity[i] = is_valid(vertices[i]) && coloured ? luma(c) : NAN;
  });
}

void intensity_down(ImageView<const float> in, ImageView<float> out) {
  parallel_for_2d("intensity_down", out.width, out.height, [=] ARSIM_DEVICE_LAMBDA(int x, int y) {
    float sum = 0.0f;
    int n = 0;
    for (int dy = 0; dy < 2; ++dy)
      for (int dx = 0; dx < 2; ++dx) {
        const float v = in(2 * x + dx, 2 * y + dy);
        if (std::isfinite(v)) sum += v, ++n;
      }
    out(x, y) = n ? sum / float(n) : NAN;
  });
}

int clip_depth(ImageView<float> depth, float min_m, float max_m, ImageView<float> raycast_hint) {
  const bool hint = raycast_hint.data != nullptr;
  parallel_for("clip_depth", depth.size(), [=] ARSIM_DEVICE_LAMBDA(int i) {
    const float d = depth[i];
    if (hint) raycast_hint[i] = d >= min_m ? fminf(d, max_m) : 0.0f;  // NaN compares false: no hint
    if (!(d >= min_m && d <= max_m)) depth[i] = 0.0f;  // also rejects NaN
  });
  return transform_reduce(
      "count_valid_depth", depth.size(),
      [=] ARSIM_DEVICE_LAMBDA(int i) -> int { return depth[i] > 0.0f ? 1 : 0; }, 0, thrust::plus<int>());
}

void fill_hint_from_model(ImageView<float> hint, ImageView<const Vec3> model_vertices, const Rigid3& world_to_camera) {
  const Rigid3 T = world_to_camera;
  parallel_for("fill_hint_from_model", hint.size(), [=] ARSIM_DEVICE_LAMBDA(int i) {
    if (hint[i] > 0.0f) return;
    const Vec3 v = model_vertices[i];
    if (!is_finite(v)) return;
    const float z = (T * v).z;
    if (z > 0.0f) hint[i] = z;
  });
}

}  // namespace arsim::fusion
