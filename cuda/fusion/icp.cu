#include "fusion/icp.h"

#include "core/parallel.h"

namespace arsim::fusion {

namespace {

// Device-side accumulator: float sums reduced as a tree are accurate enough
// for 300k terms; the host converts to double before solving.
struct Accum {
  float A[21];
  float b[6];
  float r2;
  int inliers;
  int associated;
  int valid;
};

struct AccumSum {
  ARSIM_HD Accum operator()(const Accum& x, const Accum& y) const {
    Accum s;
    for (int i = 0; i < 21; ++i) s.A[i] = x.A[i] + y.A[i];
    for (int i = 0; i < 6; ++i) s.b[i] = x.b[i] + y.b[i];
    s.r2 = x.r2 + y.r2;
    s.inliers = x.inliers + y.inliers;
    s.associated = x.associated + y.associated;
    s.valid = x.valid + y.valid;
    return s;
  }
};

ARSIM_HD inline Accum zero_accum() {
  Accum a;
  for (int i = 0; i < 21; ++i) a.A[i] = 0.0f;
  for (int i = 0; i < 6; ++i) a.b[i] = 0.0f;
  a.r2 = 0.0f;
  a.inliers = 0;
  a.associated = 0;
  a.valid = 0;
  return a;
}

}  // namespace

IcpSystem icp_linearise(ImageView<const Vec3> current_vertices, ImageView<const Vec3> current_normals,
                        ImageView<const Vec3> model_vertices, ImageView<const Vec3> model_normals,
                        const Intrinsics& k, const Rigid3& cam_to_world_estimate, const Rigid3& model_cam_to_world,
                        const IcpParams& params) {
  const Rigid3 T = cam_to_world_estimate;
  const Rigid3 world_to_model = inverse(model_cam_to_world);
  const float max_d2 = params.max_distance_m * params.max_distance_m;
  const float min_cos = cosf(params.max_angle_deg * 3.14159265f / 180.0f);
  const float huber = params.huber_delta_m;

  Accum total = transform_reduce(
      "icp_linearise", current_vertices.size(),
      [=] ARSIM_DEVICE_LAMBDA(int i) -> Accum {
        Accum a = zero_accum();
        const Vec3 vc = current_vertices[i];
        const Vec3 nc = current_normals[i];
        if (!is_valid(vc) || !is_valid(nc)) return a;
        a.valid = 1;
        const Vec3 p = T * vc;  // current point in world
        const Vec3 pm = world_to_model * p;
        if (pm.z <= 0.0f) return a;
        const int u = int(floorf(k.u(pm) + 0.5f));
        const int v = int(floorf(k.v(pm) + 0.5f));
        if (u < 0 || v < 0 || u >= model_vertices.width || v >= model_vertices.height) return a;
        const Vec3 q = model_vertices(u, v);
        const Vec3 n = model_normals(u, v);
        if (!is_valid(q) || !is_valid(n)) return a;
        a.associated = 1;
        const Vec3 diff = p - q;
        if (dot(diff, diff) > max_d2) return a;
        if (dot(rotate(T, nc), n) < min_cos) return a;
        const float r = dot(n, diff);
        // Point-to-plane error e = n . (exp(xi) p - q); d e / d xi at 0 is
        // [p x n, n] for xi = (omega, t) applied on the left.
        const Vec3 pxn = cross(p, n);
        const float J[6] = {pxn.x, pxn.y, pxn.z, n.x, n.y, n.z};
        float w = 1.0f;
        if (huber > 0.0f && fabsf(r) > huber) w = huber / fabsf(r);
        int idx = 0;
        for (int row = 0; row < 6; ++row)
          for (int col = row; col < 6; ++col) a.A[idx++] = w * J[row] * J[col];
        for (int row = 0; row < 6; ++row) a.b[row] = w * J[row] * r;
        a.r2 = r * r;
        a.inliers = 1;
        return a;
      },
      zero_accum(), AccumSum());

  IcpSystem s;
  for (int i = 0; i < 21; ++i) s.A[i] = total.A[i];
  for (int i = 0; i < 6; ++i) s.b[i] = total.b[i];
  s.residual_sq_sum = total.r2;
  s.inliers = total.inliers;
  s.associated = total.associated;
  s.valid_points = total.valid;
  return s;
}

void subsample_map(ImageView<const Vec3> in, ImageView<Vec3> out) {
  parallel_for_2d("subsample_map", out.width, out.height,
                  [=] ARSIM_DEVICE_LAMBDA(int x, int y) { out(x, y) = in(2 * x, 2 * y); });
}

}  // namespace arsim::fusion
