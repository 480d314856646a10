#pragma once
// One linearisation of projective point-to-plane ICP (Newcombe et al. 2011,
// section 3.5): every pixel of the current frame is transformed by the pose
// estimate, projected into the model view of the previous frame, associated
// with the raycast model point it lands on, filtered by distance and normal
// angle, and contributes to the 6x6 normal equations of the point-to-plane
// error. The host solves the system and updates the pose.
#include "core/image.h"
#include "core/math.h"
#include "core/intrinsics.h"
#include "fusion/robust.h"

namespace arsim::fusion {

struct IcpParams {
  float max_distance_m = 0.10f;  // reject associations farther apart
  float max_angle_deg = 20.0f;   // reject associations whose normals differ more
  float huber_delta_m = 0.0f;    // fixed Huber threshold on the residual; 0 = none
  // A robust loss whose threshold (robust_threshold_m, k sigma) the tracker
  // sets from the last linearisation's residuals; 0 = least squares this time.
  RobustLoss robust_loss = RobustLoss::None;
  float robust_threshold_m = 0.0f;
  // The threshold at a point is never below robust_noise_k times the Kinect's
  // depth noise at its range (0 = no floor): far points' residuals are large
  // because the sensor is, not because they are outliers.
  float robust_noise_k = 0.0f;
  // Weights each point by the inverse variance of Kinect depth at its range
  // (sigma(z) = 0.0012 + 0.0019 (z - 0.4)^2 m, Nguyen et al. 2012), relative
  // to a point at 1 m, so far and noisy points count for less.
  bool depth_noise_weighting = false;
  // Weights each point by the cosine between the model normal and its viewing
  // ray: surfaces seen at a slant have the least reliable depth.
  bool incidence_weighting = false;
  // Weight of the photometric term (joint geometric and photometric ICP:
  // Whelan et al. 2015, Park et al. 2017) relative to the point-to-plane one,
  // residuals in intensity [0, 1] against metres; 0 = depth only. Used where
  // both intensity images are given. 0.1 is the weight to choose: it is
  // ElasticFusion's ratio (ICP weighted 10 to 1), and the ratio of the two
  // residuals' variances on this sensor, depth noise of about 2 mm at 1 m
  // against an 8-bit colour image's 1.5 levels of 255, (0.002 / 0.006)^2.
  // Off by default: it needs colour registered pixel for pixel, which a
  // recording may have only approximately.
  float photometric_weight = 0.0f;
  float photometric_huber = 0.1f;  // Huber threshold on intensity residuals (exposure changes, highlights)
};

// The photometric term's images at one level: the current frame's intensity
// (registered to its depth) and the model's, raycast with the model maps.
struct IcpIntensity {
  ImageView<const float> current, model;
};

// Sums over inliers, in double on the host. A holds the upper triangle of
// J^T W J row by row (21 values), b = J^T W r, with the 6-vector
// (rotation, translation) of a left-multiplied increment.
struct IcpSystem {
  double A[21];
  double b[6];
  double residual_sq_sum;  // sum of r^2 over inliers (unweighted)
  int photometric_terms;   // inliers that also contributed an intensity residual
  // Inliers counted by residual_bin(r): the robust scale's source.
  double residual_histogram[kResidualBins];
  int inliers;
  int associated;    // points whose projection landed on a model point (before the distance/angle tests)
  int seen_through;  // associated points beyond the distance gate behind the model's surface
  int valid_points;  // pixels of the current frame with a vertex and a normal
};

// current_vertices/normals: camera frame of the current frame at this level.
// model_vertices/normals: world frame, raycast from model_cam_to_world at this level.
IcpSystem icp_linearise(ImageView<const Vec3> current_vertices, ImageView<const Vec3> current_normals,
                        ImageView<const Vec3> model_vertices, ImageView<const Vec3> model_normals,
                        const Intrinsics& k, const Rigid3& cam_to_world_estimate, const Rigid3& model_cam_to_world,
                        const IcpParams& params, IcpIntensity intensity = {});

// The portable version (one Thrust transform-reduce), kept as the reference
// of the tuned CUDA reduction that icp_linearise uses on the GPU; on the CPU
// backend the two are the same code.
IcpSystem icp_linearise_reference(ImageView<const Vec3> current_vertices, ImageView<const Vec3> current_normals,
                                  ImageView<const Vec3> model_vertices, ImageView<const Vec3> model_normals,
                                  const Intrinsics& k, const Rigid3& cam_to_world_estimate,
                                  const Rigid3& model_cam_to_world, const IcpParams& params,
                                  IcpIntensity intensity = {});

// Halves a vertex or normal map by taking the top-left sample of each 2x2
// block (model maps must not be averaged across surfaces).
void subsample_map(ImageView<const Vec3> in, ImageView<Vec3> out);

}  // namespace arsim::fusion
