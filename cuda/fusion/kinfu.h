#pragma once
// KinectFusion (Newcombe et al. 2011): each depth frame is filtered, tracked
// against the raycast model by coarse-to-fine point-to-plane ICP, fused into
// the TSDF volume, and the model is raycast again for the next frame.
#include <array>
#include <memory>
#include <string>
#include <vector>

#include "core/image.h"
#include "core/math.h"
#include "core/stage_timer.h"
#include "fusion/icp.h"
#include "core/intrinsics.h"
#include "fusion/preprocess.h"
#include "fusion/volume.h"

namespace arsim::fusion {

constexpr int kPyramidLevels = 3;

struct TrackingParams {
  // ICP iterations per pyramid level, finest first (the paper's 10/5/4).
  std::array<int, kPyramidLevels> iterations{10, 5, 4};
  IcpParams icp;
  // Tracking-loss tests on the final, finest-level linearisation.
  float min_inlier_ratio = 0.30f;   // inliers / points that project onto the model
  float min_inlier_fraction = 0.02f;  // inliers / pixels of the finest level (enough model in view)
  float max_rmse_m = 0.02f;         // point-to-plane residual
  // Associated points that lie behind the model's surface beyond the distance
  // gate, as a fraction of the associated points. From a right pose the
  // frame sees through a surface only where the model is wrong or at its
  // silhouettes; a pose that fits one part of a view (the floor after a
  // turn, which a robust loss can settle on with a small residual) puts the
  // rest behind or in front of what the model holds.
  float max_seen_through_ratio = 0.20f;
  // Of the 6x6 normal equations. Beyond it the geometry leaves some motion
  // unconstrained (a wall, a floor, a corridor): with degenerate_fallback the
  // update is solved only along the directions the geometry constrains and
  // the rest keep the prediction; without it the frame is lost.
  double max_condition = 1.0e7;
  bool degenerate_fallback = true;
  // Motion in one 30 Hz frame's time beyond this is a failure, not motion.
  // The bounds grow with the time since the last good frame (a recording at
  // 4 fps, lost frames).
  float max_translation_m = 0.20f;
  float max_rotation_deg = 30.0f;
  // The model ICP tracks against can hold only the depth Kinect v1 measures
  // reliably: observations to max_depth_m, each weighted by its depth noise
  // (model_depth_noise_weighting, or where the volume's are), the frame
  // tracked to the same range.
  // Beyond 2.55 m the noise (Nguyen et al. 2012) exceeds a third of the 3 cm
  // truncation band, which then no longer holds its spread, and the
  // disparity steps pass 1.9 cm. The volume (what physics, occlusion and
  // meshes see) keeps its own range and weights; where the two differ, a
  // tracking-only volume on the same grid holds the model (4 bytes a voxel
  // more). 0 and false: the volume is the model.
  // docs/performance.md has what it does on every recording.
  float max_depth_m = 2.55f;
  bool model_depth_noise_weighting = true;
  // Start ICP from the pose the last frame-to-frame motion predicts, rather
  // than from the last pose.
  bool constant_velocity = false;
  // Residual weights, with the scale (sigma) estimated from the residuals of
  // the last linearisation (the first of a frame is least squares); the
  // loss's threshold is kHuberK or kTukeyK sigma, sigma at least this floor.
  // One loss per pyramid level, finest first. Tukey gives what the model
  // cannot explain (a hand, a moved chair, a surface the model holds only
  // blurred) no weight once the scale has settled, where least squares lets
  // it pull the pose. But a redescending loss has a local minimum for every
  // part of a view that fits on its own (a floor after a turn), so it wants
  // a start inside the right basin: Huber, convex, on the coarse levels; the
  // seen-through test above catches a fit of part of the view. Least squares
  // by default: docs/performance.md says what the others change, physics
  // against the fused room included.
  std::array<RobustLoss, kPyramidLevels> robust_loss{RobustLoss::None, RobustLoss::None, RobustLoss::None};
  bool any_robust_loss() const {
    for (RobustLoss l : robust_loss)
      if (l != RobustLoss::None) return true;
    return false;
  }
  float robust_min_sigma_m = 0.001f;
  // With it, a point's scale is at least the Kinect's depth noise at its
  // range (Nguyen et al. 2012), so the loss down-weights what the sensor's
  // noise does not explain rather than whatever is far away.
  bool robust_noise_floor = false;
  // After a lost frame: re-acquire from the last good pose with a wider
  // search (the coarse levels' gates and iterations scaled by this) and
  // plausibility bounds that grow with the frames lost.
  float relocalise_widening = 2.0f;
  // A level's iterations stop once the pose increment is this small (the
  // norm of the 6-vector: radians and metres); the rest would not move the
  // pose by a measurable amount and cost a GPU round trip each.
  double convergence = 1e-5;
};

enum class RecoveryPolicy {
  KeepLastGood,  // hold the last good pose and re-acquire against the model seen from it
  Reset,         // after reset_after_lost lost frames, clear the volume and restart there
};

struct KinfuConfig {
  VolumeConfig volume;
  // Where the volume goes: its centre at this point of the first camera's
  // frame. The default volume (3.84 m at 1 cm) reaches from 0.42 m behind
  // the camera to 3.42 m ahead of it and 1.92 m to each side: what a
  // hand-held Kinect sees of a room as it turns and rises stays inside it.
  bool place_volume_from_first_camera = true;
  Vec3 volume_center_in_first_camera{0.0f, 0.0f, 1.5f};
  BilateralParams bilateral;
  TrackingParams tracking;
  RecoveryPolicy recovery = RecoveryPolicy::KeepLastGood;
  int reset_after_lost = 30;
  float normal_max_jump_m = 0.05f;
};

enum class TrackState { First, Tracked, Lost, Reset };
const char* to_string(TrackState s);
const char* to_string(RecoveryPolicy p);

struct FrameReport {
  TrackState state = TrackState::First;
  Rigid3 pose = rigid_identity();  // camera-to-world after this frame
  bool integrated = false;
  float inlier_ratio = 0;     // inliers / associated points
  float seen_through_ratio = 0;  // associated points seen through the model's surface / associated points
  float inlier_fraction = 0;  // inliers / pixels
  float rmse_m = 0;
  double condition = 0;
  int icp_iterations = 0;
  float residual_sigma_m = 0;  // the robust scale at the end (0 without a robust loss)
  int degenerate_directions = 0;  // of the last solve, left at the prediction (0-6)
  bool relocalised = false;       // tracked again after lost frames, by the wider search
  int valid_pixels = 0;
  std::string loss_reason;  // why tracking was declared lost
};

class KinectFusion {
 public:
  KinectFusion(const KinfuConfig& config, const Intrinsics& depth_intrinsics,
               const Rigid3& initial_pose = rigid_identity());
  ~KinectFusion();

  // depth: metres (0 = invalid), width x height of the intrinsics; color:
  // RGB of the same size, or null; color_registered: it is registered to the
  // depth, pixel for pixel, so the photometric term may use it.
  // timestamp_s: the frame's time on the source's clock, where known (NaN
  // otherwise: frames are then taken to be 1/30 s apart).
  FrameReport process(const float* depth_m, const Rgb8* color, bool color_registered = true,
                      double timestamp_s = NAN);

  const Rigid3& pose() const { return pose_; }
  // The last frame's depth (metres along the camera's z, 0 where neither
  // knows) as the sensor measured it, with the fused model's surface seen
  // from the current pose where it measured nothing: what real things hide
  // virtual ones behind, for the compositing renderer.
  void occlusion_depth(std::vector<float>& out) const;
  const TsdfVolume& volume() const { return *volume_; }
  // What ICP tracks against: the volume itself, or the tracking-only one
  // (TrackingParams::max_depth_m).
  const TsdfVolume& tracking_model() const { return tracking_volume_ ? *tracking_volume_ : *volume_; }
  TsdfVolume& volume() { return *volume_; }
  const KinfuConfig& config() const { return config_; }
  const StageTimes& times() const { return times_; }
  int frames() const { return frames_; }

 private:
  struct Level {
    DeviceImage<float> depth;
    DeviceImage<Vec3> vertices, normals;              // current frame, camera frame
    DeviceImage<Vec3> model_vertices, model_normals;  // raycast model, world frame
    DeviceImage<float> intensity, model_intensity;    // the photometric term's (when it is on)
  };
  bool photometric() const { return config_.tracking.icp.photometric_weight > 0.0f; }

  void preprocess(const float* depth_m, const Rgb8* color, bool color_registered);
  struct IcpOutcome;
  IcpOutcome run_icp(const Rigid3& start, bool widened);
  bool track(FrameReport& report);
  void raycast_model();

  KinfuConfig config_;
  Intrinsics intrinsics_;
  std::unique_ptr<TsdfVolume> volume_;
  std::unique_ptr<TsdfVolume> tracking_volume_;  // null where the volume is the tracking model
  std::array<Level, kPyramidLevels> levels_;
  DeviceImage<float> raw_depth_;
  DeviceImage<float> raycast_hint_;  // where each ray is known free up to (see clip_depth)
  DeviceImage<Rgb8> color_;
  DeviceImage<Rgb8> model_color_;  // raycast colours, for the photometric term
  bool model_intensity_valid_ = false;
  mutable DeviceImage<float> occlusion_;  // scratch of occlusion_depth()
  bool has_color_ = false;
  bool color_for_tracking_ = false;  // has_color_, registered, and the photometric term is on
  Rigid3 pose_;
  Rigid3 model_pose_;  // pose the model maps were raycast from
  bool model_valid_ = false;
  int frames_ = 0;
  int consecutive_lost_ = 0;
  double timestamp_ = NAN, last_good_timestamp_ = NAN;
  Rigid3 velocity_ = rigid_identity();  // last frame-to-frame motion, world frame, left-multiplied
  bool have_velocity_ = false;
  StageTimes times_;
};

}  // namespace arsim::fusion
