#include "fusion/icp.h"

#include <algorithm>
#include <vector>

#include "core/parallel.h"

namespace arsim::fusion {

namespace {

// Sums of one linearisation, all as floats so that one reduction handles
// them: [0, 21) upper triangle of A, [21, 27) b, then r^2, the counts
// (exact in float up to 2^24 pixels), and the histogram of |r|.
constexpr int kA = 0, kB = 21, kR2 = 27, kInliers = 28, kAssociated = 29, kValid = 30, kPhotometric = 31,
              kSeenThrough = 32, kHistogram = 33, kTerms = kHistogram + kResidualBins;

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

// Bilinear sample of an image at (x, y), false where a corner is outside or
// not finite.
ARSIM_HD inline bool sample_bilinear(ImageView<const float> img, float x, float y, float& out) {
  const int x0 = int(floorf(x)), y0 = int(floorf(y));
  if (x0 < 0 || y0 < 0 || x0 + 1 >= img.width || y0 + 1 >= img.height) return false;
  const float a = img(x0, y0), b = img(x0 + 1, y0), c = img(x0, y0 + 1), d = img(x0 + 1, y0 + 1);
  if (!(std::isfinite(a) && std::isfinite(b) && std::isfinite(c) && std::isfinite(d))) return false;
  const float fx = x - float(x0), fy = y - float(y0);
  out = (a * (1 - fx) + b * fx) * (1 - fy) + (c * (1 - fx) + d * fx) * fy;
  return true;
}

template <class Row>
ARSIM_HD inline void add_row(Accum& a, const Row& J, float w, float r) {
  int idx = kA;
  for (int row = 0; row < 6; ++row)
    for (int col = row; col < 6; ++col) a.v[idx++] += w * J[row] * J[col];
  for (int row = 0; row < 6; ++row) a.v[kB + row] += w * J[row] * r;
}

// One pixel's contribution to the point-to-plane normal equations.
struct IcpTerm {
  ImageView<const Vec3> cur_v, cur_n, model_v, model_n;
  ImageView<const float> cur_i, model_i;
  Intrinsics k;
  Rigid3 T, world_to_model;
  float max_d2, min_cos, huber;
  RobustLoss robust_loss;
  float robust_threshold, robust_noise_k;
  bool noise_weighting, incidence_weighting;
  float photometric_weight, photometric_huber;
  Rigid3 model_to_world;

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
    if (dot(diff, diff) > max_d2) {
      // The point lies farther along the model camera's ray than the model's
      // surface by more than the gate: this frame sees through a surface
      // the model holds, which a right pose rarely does.
      if (pm.z - (world_to_model * q).z > 0.0f) a.v[kSeenThrough] = 1.0f;
      return a;
    }
    if (dot(rotate(T, nc), n) < min_cos) return a;
    const float r = dot(n, diff);
    // Point-to-plane error e = n . (exp(xi) p - q); d e / d xi at 0 is
    // [p x n, n] for xi = (omega, t) applied on the left.
    const Vec3 pxn = cross(p, n);
    const float J[6] = {pxn.x, pxn.y, pxn.z, n.x, n.y, n.z};
    const float threshold =
        robust_threshold > 0.0f ? fmaxf(robust_threshold, robust_noise_k * kinect_depth_sigma_m(vc.z)) : 0.0f;
    float w = robust_weight(robust_loss, r, threshold);
    if (huber > 0.0f) w *= robust_weight(RobustLoss::Huber, r, huber);
    if (noise_weighting) w *= kinect_noise_weight_rel_1m(vc.z);
    if (incidence_weighting) w *= fabsf(dot(n, normalized(p - T.t)));
    add_row(a, J, w, r);
    if (photometric_weight > 0.0f) add_photometric(a, i, p, pm);
    a.v[kR2] = r * r;
    a.v[kHistogram + residual_bin(r)] = 1.0f;
    a.v[kInliers] = 1.0f;
    return a;
  }

  // e = I_model(pi(pm)) - I_current: with g the model image's gradient
  // carried back to a world-frame direction (through the projection's
  // Jacobian at pm and the model camera's rotation), d e / d xi = [p x g, g],
  // the point-to-plane row with the normal replaced by g.
  ARSIM_HD void add_photometric(Accum& a, int i, Vec3 p, Vec3 pm) const {
    const float ic = cur_i[i];
    if (!std::isfinite(ic)) return;
    const float uf = k.u(pm), vf = k.v(pm);
    float im, xl, xr, yu, yd;
    if (!sample_bilinear(model_i, uf, vf, im) || !sample_bilinear(model_i, uf - 1.0f, vf, xl) ||
        !sample_bilinear(model_i, uf + 1.0f, vf, xr) || !sample_bilinear(model_i, uf, vf - 1.0f, yu) ||
        !sample_bilinear(model_i, uf, vf + 1.0f, yd))
      return;
    const float gx = 0.5f * (xr - xl), gy = 0.5f * (yd - yu);
    const float iz = 1.0f / pm.z;
    const Vec3 g_cam{gx * k.fx * iz, gy * k.fy * iz, -(gx * k.fx * pm.x + gy * k.fy * pm.y) * iz * iz};
    const Vec3 g = rotate(model_to_world, g_cam);
    const Vec3 pxg = cross(p, g);
    const float J[6] = {pxg.x, pxg.y, pxg.z, g.x, g.y, g.z};
    const float r = im - ic;
    add_row(a, J, photometric_weight * robust_weight(RobustLoss::Huber, r, photometric_huber), r);
    a.v[kPhotometric] = 1.0f;
  }
};

IcpTerm make_term(ImageView<const Vec3> cv, ImageView<const Vec3> cn, ImageView<const Vec3> mv,
                  ImageView<const Vec3> mn, const Intrinsics& k, const Rigid3& T, const Rigid3& model_pose,
                  const IcpParams& p, IcpIntensity intensity) {
  const bool photometric = p.photometric_weight > 0.0f && intensity.current.data && intensity.model.data;
  return IcpTerm{cv, cn, mv, mn, intensity.current, intensity.model, k, T, inverse(model_pose),
                 p.max_distance_m * p.max_distance_m, cosf(p.max_angle_deg * 3.14159265f / 180.0f), p.huber_delta_m,
                 p.robust_loss, p.robust_threshold_m, p.robust_noise_k, p.depth_noise_weighting, p.incidence_weighting,
                 photometric ? p.photometric_weight : 0.0f, p.photometric_huber, model_pose};
}

template <class Sum>
IcpSystem to_system(const Sum& s) {
  IcpSystem out;
  for (int i = 0; i < 21; ++i) out.A[i] = s[kA + i];
  for (int i = 0; i < 6; ++i) out.b[i] = s[kB + i];
  out.residual_sq_sum = s[kR2];
  for (int i = 0; i < kResidualBins; ++i) out.residual_histogram[i] = s[kHistogram + i];
  out.inliers = int(s[kInliers] + 0.5);
  out.photometric_terms = int(s[kPhotometric] + 0.5);
  out.associated = int(s[kAssociated] + 0.5);
  out.seen_through = int(s[kSeenThrough] + 0.5);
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
                                  const Rigid3& model_cam_to_world, const IcpParams& params,
                                  IcpIntensity intensity) {
  const IcpTerm term = make_term(current_vertices, current_normals, model_vertices, model_normals, k,
                                 cam_to_world_estimate, model_cam_to_world, params, intensity);
  const Accum total = transform_reduce("icp_linearise", current_vertices.size(), term, zero_accum(), AccumSum());
  return to_system(total.v);
}

IcpSystem icp_linearise(ImageView<const Vec3> current_vertices, ImageView<const Vec3> current_normals,
                        ImageView<const Vec3> model_vertices, ImageView<const Vec3> model_normals,
                        const Intrinsics& k, const Rigid3& cam_to_world_estimate, const Rigid3& model_cam_to_world,
                        const IcpParams& params, IcpIntensity intensity) {
#if defined(ARSIM_BACKEND_CUDA)
  const IcpTerm term = make_term(current_vertices, current_normals, model_vertices, model_normals, k,
                                 cam_to_world_estimate, model_cam_to_world, params, intensity);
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
                                 cam_to_world_estimate, model_cam_to_world, params, intensity);
#endif
}

void subsample_map(ImageView<const Vec3> in, ImageView<Vec3> out) {
  parallel_for_2d("subsample_map", out.width, out.height,
                  [=] ARSIM_DEVICE_LAMBDA(int x, int y) { out(x, y) = in(2 * x, 2 * y); });
}

}  // namespace arsim::fusion
