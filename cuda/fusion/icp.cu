#include "fusion/icp.h"

#include <algorithm>
#include <vector>

#include "core/parallel.h"

namespace arsim::fusion {

namespace {

// Sums of one linearisation, all as floats so that one reduction handles
// them: [0, 21) upper triangle of A, [21, 27) b, then r^2 and three counts
// (exact in float up to 2^24 pixels).
constexpr int kA = 0, kB = 21, kR2 = 27, kInliers = 28, kAssociated = 29, kValid = 30, kTerms = 31;

struct Accum {
  float v[kTerms];
};

ARSIM_HD inline Accum zero_accum() {
  Accum a;
  for (int i = 0; i < kTerms; ++i) a.v[i] = 0.0f;
  return a;
}

struct AccumSum {
  ARSIM_HD Accum operator()(const Accum& x, const Accum& y) const {
    Accum s;
    for (int i = 0; i < kTerms; ++i) s.v[i] = x.v[i] + y.v[i];
    return s;
  }
};

// One pixel's contribution to the point-to-plane normal equations.
struct IcpTerm {
  ImageView<const Vec3> cur_v, cur_n, model_v, model_n;
  Intrinsics k;
  Rigid3 T, world_to_model;
  float max_d2, min_cos, huber;
  bool noise_weighting, incidence_weighting;

  ARSIM_HD Accum operator()(int i) const {
    Accum a = zero_accum();
    const Vec3 vc = cur_v[i];
    const Vec3 nc = cur_n[i];
    if (!is_valid(vc) || !is_valid(nc)) return a;
    a.v[kValid] = 1.0f;
    const Vec3 p = T * vc;  // current point in world
    const Vec3 pm = world_to_model * p;
    if (pm.z <= 0.0f) return a;
    const int u = int(floorf(k.u(pm) + 0.5f));
    const int v = int(floorf(k.v(pm) + 0.5f));
    if (u < 0 || v < 0 || u >= model_v.width || v >= model_v.height) return a;
    const Vec3 q = model_v(u, v);
    const Vec3 n = model_n(u, v);
    if (!is_valid(q) || !is_valid(n)) return a;
    a.v[kAssociated] = 1.0f;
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
    if (noise_weighting) {
      const float dz = vc.z - 0.4f, sigma = 0.0012f + 0.0019f * dz * dz;
      const float sigma_1m = 0.0012f + 0.0019f * 0.36f;
      w *= (sigma_1m * sigma_1m) / (sigma * sigma);
    }
    if (incidence_weighting) w *= fabsf(dot(n, normalized(p - T.t)));
    int idx = kA;
    for (int row = 0; row < 6; ++row)
      for (int col = row; col < 6; ++col) a.v[idx++] = w * J[row] * J[col];
    for (int row = 0; row < 6; ++row) a.v[kB + row] = w * J[row] * r;
    a.v[kR2] = r * r;
    a.v[kInliers] = 1.0f;
    return a;
  }
};

IcpTerm make_term(ImageView<const Vec3> cv, ImageView<const Vec3> cn, ImageView<const Vec3> mv,
                  ImageView<const Vec3> mn, const Intrinsics& k, const Rigid3& T, const Rigid3& model_pose,
                  const IcpParams& p) {
  return IcpTerm{cv, cn, mv, mn, k, T, inverse(model_pose), p.max_distance_m * p.max_distance_m,
                 cosf(p.max_angle_deg * 3.14159265f / 180.0f), p.huber_delta_m, p.depth_noise_weighting,
                 p.incidence_weighting};
}

template <class Sum>
IcpSystem to_system(const Sum& s) {
  IcpSystem out;
  for (int i = 0; i < 21; ++i) out.A[i] = s[kA + i];
  for (int i = 0; i < 6; ++i) out.b[i] = s[kB + i];
  out.residual_sq_sum = s[kR2];
  out.inliers = int(s[kInliers] + 0.5);
  out.associated = int(s[kAssociated] + 0.5);
  out.valid_points = int(s[kValid] + 0.5);
  return out;
}

#if defined(ARSIM_BACKEND_CUDA)
constexpr int kBlock = 256;

// Grid-stride accumulation per thread, then a warp-shuffle and shared-memory
// reduction per block; each block writes its kTerms partial sums, which the
// host adds in double. Deterministic, unlike float atomics.
__global__ void __launch_bounds__(kBlock) icp_reduce_kernel(IcpTerm term, int n, float* partials) {
  float acc[kTerms];
  for (int t = 0; t < kTerms; ++t) acc[t] = 0.0f;
  for (int i = blockIdx.x * blockDim.x + threadIdx.x; i < n; i += gridDim.x * blockDim.x) {
    const Accum a = term(i);
    for (int t = 0; t < kTerms; ++t) acc[t] += a.v[t];
  }
  __shared__ float warp_sums[kBlock / 32][kTerms];
  const int lane = threadIdx.x & 31, warp = threadIdx.x >> 5;
  for (int t = 0; t < kTerms; ++t) {
    float v = acc[t];
    for (int off = 16; off > 0; off >>= 1) v += __shfl_down_sync(0xffffffffu, v, off);
    if (lane == 0) warp_sums[warp][t] = v;
  }
  __syncthreads();
  if (threadIdx.x < kTerms) {
    float v = 0.0f;
    for (int w = 0; w < kBlock / 32; ++w) v += warp_sums[w][threadIdx.x];
    partials[blockIdx.x * kTerms + threadIdx.x] = v;
  }
}
#endif

}  // namespace

IcpSystem icp_linearise_reference(ImageView<const Vec3> current_vertices, ImageView<const Vec3> current_normals,
                                  ImageView<const Vec3> model_vertices, ImageView<const Vec3> model_normals,
                                  const Intrinsics& k, const Rigid3& cam_to_world_estimate,
                                  const Rigid3& model_cam_to_world, const IcpParams& params) {
  const IcpTerm term = make_term(current_vertices, current_normals, model_vertices, model_normals, k,
                                 cam_to_world_estimate, model_cam_to_world, params);
  const Accum total = transform_reduce("icp_linearise", current_vertices.size(), term, zero_accum(), AccumSum());
  return to_system(total.v);
}

IcpSystem icp_linearise(ImageView<const Vec3> current_vertices, ImageView<const Vec3> current_normals,
                        ImageView<const Vec3> model_vertices, ImageView<const Vec3> model_normals,
                        const Intrinsics& k, const Rigid3& cam_to_world_estimate, const Rigid3& model_cam_to_world,
                        const IcpParams& params) {
#if defined(ARSIM_BACKEND_CUDA)
  const IcpTerm term = make_term(current_vertices, current_normals, model_vertices, model_normals, k,
                                 cam_to_world_estimate, model_cam_to_world, params);
  const int n = current_vertices.size();
  static int sms = 0;
  if (!sms) {
    int dev = 0;
    cudaGetDevice(&dev);
    cudaDeviceGetAttribute(&sms, cudaDevAttrMultiProcessorCount, dev);
    if (sms <= 0) sms = 1;
  }
  const int blocks = std::max(1, std::min(2 * sms, (n + kBlock - 1) / kBlock));
  static thread_local DeviceBuffer<float> partials;
  partials.resize(std::size_t(blocks) * kTerms);
  icp_reduce_kernel<<<blocks, kBlock>>>(term, n, partials.data());
  check_launch("icp_reduce_kernel");
  std::vector<float> host(std::size_t(blocks) * kTerms);
  partials.download(host.data());
  double sum[kTerms] = {};
  for (int b = 0; b < blocks; ++b)
    for (int t = 0; t < kTerms; ++t) sum[t] += host[std::size_t(b) * kTerms + t];
  return to_system(sum);
#else
  return icp_linearise_reference(current_vertices, current_normals, model_vertices, model_normals, k,
                                 cam_to_world_estimate, model_cam_to_world, params);
#endif
}

void subsample_map(ImageView<const Vec3> in, ImageView<Vec3> out) {
  parallel_for_2d("subsample_map", out.width, out.height,
                  [=] ARSIM_DEVICE_LAMBDA(int x, int y) { out(x, y) = in(2 * x, 2 * y); });
}

}  // namespace arsim::fusion
