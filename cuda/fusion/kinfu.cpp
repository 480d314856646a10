#include "fusion/kinfu.h"

#include <Eigen/Dense>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>

namespace arsim::fusion {

const char* to_string(TrackState s) {
  switch (s) {
    case TrackState::First: return "first";
    case TrackState::Tracked: return "tracked";
    case TrackState::Lost: return "lost";
    case TrackState::Reset: return "reset";
  }
  return "?";
}

const char* to_string(RecoveryPolicy p) {
  return p == RecoveryPolicy::KeepLastGood ? "keep-last-good" : "reset";
}

namespace {

Eigen::Matrix3d to_eigen(const Mat3& m) {
  Eigen::Matrix3d r;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) r(i, j) = m(i, j);
  return r;
}

Mat3 from_eigen(const Eigen::Matrix3d& r) {
  Mat3 m;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) m(i, j) = float(r(i, j));
  return m;
}

// Applies the increment xi = (omega, t) on the left: T' = [R(omega) | t] * T.
Rigid3 apply_increment(const Rigid3& T, const Eigen::Matrix<double, 6, 1>& xi) {
  const Eigen::Vector3d w = xi.head<3>();
  const double angle = w.norm();
  Eigen::Matrix3d dR = Eigen::Matrix3d::Identity();
  if (angle > 1e-12) dR = Eigen::AngleAxisd(angle, w / angle).toRotationMatrix();
  const Eigen::Matrix3d R = dR * to_eigen(T.R);
  const Eigen::Vector3d t = dR * Eigen::Vector3d(T.t.x, T.t.y, T.t.z) + xi.tail<3>();
  // Re-orthonormalise so float round-off does not accumulate over frames.
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(R, Eigen::ComputeFullU | Eigen::ComputeFullV);
  return Rigid3{from_eigen(svd.matrixU() * svd.matrixV().transpose()), Vec3{float(t.x()), float(t.y()), float(t.z())}};
}

double rotation_angle_deg(const Rigid3& a, const Rigid3& b) {
  const Eigen::Matrix3d d = to_eigen(a.R).transpose() * to_eigen(b.R);
  const double c = std::max(-1.0, std::min(1.0, (d.trace() - 1.0) / 2.0));
  return std::acos(c) * 180.0 / M_PI;
}

}  // namespace

KinectFusion::KinectFusion(const KinfuConfig& config, const Intrinsics& k, const Rigid3& initial_pose)
    : config_(config), intrinsics_(k), pose_(initial_pose), model_pose_(initial_pose) {
  if (k.width <= 0 || k.height <= 0 || !(k.fx > 0) || !(k.fy > 0))
    throw std::invalid_argument("KinectFusion: invalid intrinsics");
  if (k.width % (1 << (kPyramidLevels - 1)) || k.height % (1 << (kPyramidLevels - 1)))
    throw std::invalid_argument("KinectFusion: image size must be divisible by 4 for the pyramid");
  VolumeConfig vc = config_.volume;
  if (config_.place_volume_from_first_camera) {
    const Vec3 c = initial_pose * config_.volume_center_in_first_camera;
    const Vec3 half = Vec3{float(vc.dims.x), float(vc.dims.y), float(vc.dims.z)} * (0.5f * vc.voxel_size_m);
    vc.origin = c - half;
  }
  config_.volume = vc;
  if (vc.kind == VolumeKind::Hashed) {
    const std::size_t need = blocks_for_one_frame(vc, k);
    if (std::size_t(vc.hash.block_capacity) < need) {
      char message[256];
      std::snprintf(message, sizeof message,
                    "volume.block_capacity: %d blocks cannot hold one frame: a wall across the view at "
                    "volume.max_depth_m (%.2f m) needs %zu",
                    vc.hash.block_capacity, vc.integration.max_depth_m, need);
      throw std::invalid_argument(message);
    }
  }
  volume_ = make_volume(vc);
  const IntegrationParams& ip = vc.integration;
  const float track_max = config_.tracking.max_depth_m;
  const bool shorter = track_max > 0.0f && track_max < ip.max_depth_m;
  const bool model_weighting = config_.tracking.model_depth_noise_weighting || ip.depth_noise_weighting;
  if (shorter || model_weighting != ip.depth_noise_weighting) {
    VolumeConfig tc = vc;
    if (shorter) tc.integration.max_depth_m = track_max;
    tc.integration.depth_noise_weighting = model_weighting;
    tc.smooth_collision_field = false;
    tc.store_colors = photometric();
    tracking_volume_ = make_volume(tc);
  }
  raw_depth_.resize(k.width, k.height);
  raycast_hint_.resize(k.width, k.height);
  color_.resize(k.width, k.height);
  for (int l = 0; l < kPyramidLevels; ++l) {
    const Intrinsics kl = k.level(l);
    Level& L = levels_[l];
    L.depth.resize(kl.width, kl.height);
    L.vertices.resize(kl.width, kl.height);
    L.normals.resize(kl.width, kl.height);
    L.model_vertices.resize(kl.width, kl.height);
    L.model_normals.resize(kl.width, kl.height);
    if (photometric()) {
      L.intensity.resize(kl.width, kl.height);
      L.model_intensity.resize(kl.width, kl.height);
    }
  }
  if (photometric()) model_color_.resize(k.width, k.height);
}

KinectFusion::~KinectFusion() = default;

void KinectFusion::preprocess(const float* depth_m, const Rgb8* color, bool color_registered) {
  {
    ScopedStage s(times_, "upload");
    raw_depth_.buffer().upload(depth_m, raw_depth_.buffer().size());
    has_color_ = color != nullptr;
    if (has_color_) color_.buffer().upload(color, color_.buffer().size());
    color_for_tracking_ = has_color_ && color_registered && photometric();
  }
  ScopedStage s(times_, "preprocess");
  const auto& ip = config_.volume.integration;
  clip_depth(raw_depth_.view(), ip.min_depth_m, ip.max_depth_m, raycast_hint_.view());
  bilateral_filter(raw_depth_.view(), levels_[0].depth.view(), config_.bilateral);
  const float track_max = tracking_model().params().max_depth_m;
  if (track_max < ip.max_depth_m) clip_depth(levels_[0].depth.view(), ip.min_depth_m, track_max);
  for (int l = 1; l < kPyramidLevels; ++l)
    pyramid_down(levels_[l - 1].depth.view(), levels_[l].depth.view(), config_.bilateral.sigma_depth_m);
  for (int l = 0; l < kPyramidLevels; ++l) {
    Level& L = levels_[l];
    vertex_map(L.depth.view(), intrinsics_.level(l), L.vertices.view());
    normal_map(L.vertices.view(), L.normals.view(), config_.normal_max_jump_m * float(1 << l));
  }
  if (color_for_tracking_) {
    intensity_image(color_.view(), levels_[0].intensity.view());
    for (int l = 1; l < kPyramidLevels; ++l)
      intensity_down(levels_[l - 1].intensity.view(), levels_[l].intensity.view());
  }
}

struct KinectFusion::IcpOutcome {
  Rigid3 T = rigid_identity();
  IcpSystem last{};
  int last_pixels = 1;
  Eigen::Matrix<double, 6, 6> A_last = Eigen::Matrix<double, 6, 6>::Zero();
  int iterations = 0;
  float sigma_m = 0;
  int degenerate_directions = 0;
};

// Solves A xi = -b. Where A is ill-conditioned, only along the eigenvectors
// whose eigenvalues are within max_condition of the largest: the geometry in
// view says nothing about the other directions, and a least-squares step
// along them would be noise.
static Eigen::Matrix<double, 6, 1> solve_update(const Eigen::Matrix<double, 6, 6>& A,
                                                const Eigen::Matrix<double, 6, 1>& b, double max_condition,
                                                bool fallback, int& degenerate) {
  degenerate = 0;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> eig(A);
  const auto& lambda = eig.eigenvalues();
  const double emax = lambda.maxCoeff(), emin = lambda.minCoeff();
  if (!fallback || (emin > 0 && emax / emin <= max_condition)) return A.ldlt().solve(-b);
  Eigen::Matrix<double, 6, 1> xi = Eigen::Matrix<double, 6, 1>::Zero();
  for (int i = 0; i < 6; ++i) {
    if (!(lambda(i) > emax / max_condition)) {
      ++degenerate;
      continue;
    }
    const auto v = eig.eigenvectors().col(i);
    xi += v * (v.dot(-b) / lambda(i));
  }
  return xi;
}

KinectFusion::IcpOutcome KinectFusion::run_icp(const Rigid3& start, bool widened) {
  const TrackingParams& tp = config_.tracking;
  IcpOutcome out;
  out.T = start;
  IcpParams icp = tp.icp;
  const bool robust = tp.any_robust_loss();
  float sigma = 0.0f;  // unknown until the first linearisation
  for (int l = kPyramidLevels - 1; l >= 0; --l) {
    Level& L = levels_[l];
    icp.robust_loss = tp.robust_loss[l];
    const float k = icp.robust_loss == RobustLoss::Tukey ? kTukeyK : kHuberK;
    icp.robust_noise_k = tp.robust_noise_floor ? k : 0.0f;
    int iterations = tp.iterations[l];
    icp.max_distance_m = tp.icp.max_distance_m;
    icp.max_angle_deg = tp.icp.max_angle_deg;
    if (widened && l > 0) {
      // The coarse levels find the basin; the finest keeps its gates.
      iterations = int(std::ceil(iterations * tp.relocalise_widening));
      icp.max_distance_m *= tp.relocalise_widening;
      icp.max_angle_deg = std::min(80.0f, icp.max_angle_deg * tp.relocalise_widening);
    }
    for (int it = 0; it < iterations; ++it) {
      icp.robust_threshold_m = icp.robust_loss == RobustLoss::None ? 0.0f : k * sigma;
      const IcpIntensity intensity = color_for_tracking_ && model_intensity_valid_
                                         ? IcpIntensity{L.intensity.view(), L.model_intensity.view()}
                                         : IcpIntensity{};
      const IcpSystem sys = icp_linearise(L.vertices.view(), L.normals.view(), L.model_vertices.view(),
                                          L.model_normals.view(), intrinsics_.level(l), out.T, model_pose_, icp,
                                          intensity);
      ++out.iterations;
      out.last_pixels = L.vertices.width() * L.vertices.height();
      out.last = sys;
      if (sys.inliers < 6) break;
      if (robust)
        sigma = std::max(tp.robust_min_sigma_m, 1.4826f * median_abs_residual_m(sys.residual_histogram));
      Eigen::Matrix<double, 6, 6> A;
      Eigen::Matrix<double, 6, 1> b;
      int idx = 0;
      for (int r = 0; r < 6; ++r)
        for (int c = r; c < 6; ++c) A(r, c) = A(c, r) = sys.A[idx++];
      for (int r = 0; r < 6; ++r) b(r) = sys.b[r];
      const Eigen::Matrix<double, 6, 1> xi =
          solve_update(A, b, tp.max_condition, tp.degenerate_fallback, out.degenerate_directions);
      if (!xi.allFinite()) break;
      out.T = apply_increment(out.T, xi);
      out.A_last = A;
      if (xi.norm() < tp.convergence) break;
    }
  }
  out.sigma_m = sigma;
  return out;
}

bool KinectFusion::track(FrameReport& report) {
  ScopedStage s(times_, "track");
  const TrackingParams& tp = config_.tracking;
  // ICP starts from the last pose, or from the last pose moved once more by
  // the last frame's motion (a constant-velocity prediction). After lost
  // frames it searches wider from the last good pose: the camera has moved
  // for more than a frame since.
  const bool relocalising = consecutive_lost_ > 0;
  const Rigid3 start = tp.constant_velocity && have_velocity_ && !relocalising ? velocity_ * pose_ : pose_;
  const IcpOutcome o = run_icp(start, relocalising);
  const Rigid3& T = o.T;
  const IcpSystem& last = o.last;
  report.icp_iterations = o.iterations;
  report.residual_sigma_m = o.sigma_m;
  report.degenerate_directions = o.degenerate_directions;
  report.valid_pixels = last.valid_points;
  report.inlier_ratio = last.associated ? float(last.inliers) / float(last.associated) : 0.0f;
  report.seen_through_ratio = last.associated ? float(last.seen_through) / float(last.associated) : 0.0f;
  report.inlier_fraction = float(last.inliers) / float(o.last_pixels);
  report.rmse_m = last.inliers ? float(std::sqrt(last.residual_sq_sum / last.inliers)) : 0.0f;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> eig(o.A_last);
  const double emin = eig.eigenvalues().minCoeff(), emax = eig.eigenvalues().maxCoeff();
  report.condition = emin > 0 ? emax / emin : INFINITY;

  // Plausibility: the motion since the last good pose, which may span the
  // lost frames too.
  const Vec3 dt = T.t - pose_.t;
  const double moved = norm(dt), turned = rotation_angle_deg(T, pose_);
  double frames_since_good = 1 + consecutive_lost_;
  const double elapsed = timestamp_ - last_good_timestamp_;
  if (elapsed > 0) frames_since_good = std::max(1.0, elapsed * 30.0);
  if (last.inliers < 6) report.loss_reason = "no correspondences";
  else if (report.inlier_ratio < tp.min_inlier_ratio) report.loss_reason = "inlier ratio below threshold";
  else if (report.seen_through_ratio > tp.max_seen_through_ratio)
    report.loss_reason = "the frame sees through the model's surfaces";
  else if (report.inlier_fraction < tp.min_inlier_fraction) report.loss_reason = "too little of the model in view";
  else if (report.rmse_m > tp.max_rmse_m) report.loss_reason = "residual above threshold";
  else if (!tp.degenerate_fallback && !(report.condition <= tp.max_condition))
    report.loss_reason = "ill-conditioned ICP system";
  else if (moved > tp.max_translation_m * frames_since_good || turned > tp.max_rotation_deg * frames_since_good)
    report.loss_reason = "implausible motion";
  if (!report.loss_reason.empty()) return false;
  // A motion over several frames says nothing about the next one.
  velocity_ = T * inverse(pose_);
  have_velocity_ = !relocalising;
  report.relocalised = relocalising;
  pose_ = T;
  return true;
}

void KinectFusion::raycast_model() {
  ScopedStage s(times_, "raycast");
  Level& L0 = levels_[0];
  // Where this frame measured nothing, the last raycast's surface is the
  // best guess of where the ray meets the model; a wrong guess only costs
  // the full march it would have needed anyway.
  if (model_valid_) fill_hint_from_model(raycast_hint_.view(), L0.model_vertices.view(), inverse(pose_));
  const bool with_intensity = color_for_tracking_;
  tracking_model().raycast(intrinsics_, pose_, L0.model_vertices.view(), L0.model_normals.view(),
                   with_intensity ? model_color_.view() : ImageView<Rgb8>{}, raycast_hint_.view());
  for (int l = 1; l < kPyramidLevels; ++l) {
    subsample_map(levels_[l - 1].model_vertices.view(), levels_[l].model_vertices.view());
    subsample_map(levels_[l - 1].model_normals.view(), levels_[l].model_normals.view());
  }
  if (with_intensity) {
    model_intensity_image(model_color_.view(), L0.model_vertices.view(), L0.model_intensity.view());
    for (int l = 1; l < kPyramidLevels; ++l)
      intensity_down(levels_[l - 1].model_intensity.view(), levels_[l].model_intensity.view());
  }
  model_intensity_valid_ = with_intensity;
  model_pose_ = pose_;
  model_valid_ = true;
}

FrameReport KinectFusion::process(const float* depth_m, const Rgb8* color, bool color_registered,
                                  double timestamp_s) {
  FrameReport report;
  timestamp_ = timestamp_s;
  preprocess(depth_m, color, color_registered);
  ++frames_;

  if (model_valid_) {
    if (track(report)) {
      report.state = TrackState::Tracked;
      consecutive_lost_ = 0;
    } else {
      report.state = TrackState::Lost;
      ++consecutive_lost_;
      if (config_.recovery == RecoveryPolicy::Reset && consecutive_lost_ >= config_.reset_after_lost) {
        volume_->reset();
        if (tracking_volume_) tracking_volume_->reset();
        model_valid_ = false;
        consecutive_lost_ = 0;
        report.state = TrackState::Reset;
      }
    }
  }
  if (report.state == TrackState::Lost) {
    // Keep the last good pose and the model maps seen from it; the next frame
    // re-acquires against them. Nothing is fused from an untracked frame.
    report.pose = pose_;
    return report;
  }
  {
    ScopedStage s(times_, "integrate");
    const auto& ip = config_.volume.integration;
    const bool needs_normals = ip.perpendicular_sdf || ip.min_incidence_cos > 0.0f;
    const ImageView<const Vec3> normals = needs_normals ? levels_[0].normals.view() : ImageView<const Vec3>{};
    volume_->integrate(raw_depth_.view(), has_color_ ? color_.view() : ImageView<const Rgb8>{}, intrinsics_, pose_,
                       normals);
    // Its own range and weights; colour only for the photometric term.
    if (tracking_volume_)
      tracking_volume_->integrate(raw_depth_.view(), color_for_tracking_ ? color_.view() : ImageView<const Rgb8>{},
                                  intrinsics_, pose_, normals);
  }
  report.integrated = true;
  last_good_timestamp_ = timestamp_;
  raycast_model();
  report.pose = pose_;
  return report;
}

void KinectFusion::occlusion_depth(std::vector<float>& out) const {
  out.assign(std::size_t(intrinsics_.width) * std::size_t(intrinsics_.height), 0.0f);
  if (frames_ == 0) return;
  occlusion_.resize(intrinsics_.width, intrinsics_.height);
  backend::copy_device_to_device(occlusion_.buffer().data(), raw_depth_.buffer().data(), raw_depth_.buffer().bytes());
  if (model_valid_) fill_hint_from_model(occlusion_.view(), levels_[0].model_vertices.view(), inverse(model_pose_));
  occlusion_.buffer().download(out.data());
}

}  // namespace arsim::fusion
