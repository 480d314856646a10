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

namespace arsim::fusion {

struct IcpParams {
  float max_distance_m = 0.10f;  // reject associations farther apart
  float max_angle_deg = 20.0f;   // reject associations whose normals differ more
  float huber_delta_m = 0.0f;    // Huber threshold on the residual; 0 = plain least squares
  // Weights each point by the inverse variance of Kinect depth at its range
  // (sigma(z) = 0.0012 + 0.0019 (z - 0.4)^2 m, Nguyen et al. 2012), relative
  // to a point at 1 m, so far and noisy points count for less.
  bool depth_noise_weighting = false;
  // Weights each point by the cosine between the model normal and its viewing
  // ray: surfaces seen at a slant have the least reliable depth.
  bool incidence_weighting = false;
};

// Sums over inliers, in double on the host. A holds the upper triangle of
// J^T W J row by row (21 values), b = J^T W r, with the 6-vector
// (rotation, translation) of a left-multiplied increment.
struct IcpSystem {
  double A[21];
  double b[6];
  double residual_sq_sum;  // sum of r^2 over inliers (unweighted)
  int inliers;
  int associated;    // points whose projection landed on a model point (before the distance/angle tests)
  int valid_points;  // pixels of the current frame with a vertex and a normal
};

// current_vertices/normals: camera frame of the current frame at this level.
// model_vertices/normals: world frame, raycast from model_cam_to_world at this level.
IcpSystem icp_linearise(ImageView<const Vec3> current_vertices, ImageView<const Vec3> current_normals,
                        ImageView<const Vec3> model_vertices, ImageView<const Vec3> model_normals,
                        const Intrinsics& k, const Rigid3& cam_to_world_estimate, const Rigid3& model_cam_to_world,
                        const IcpParams& params);

// The portable version (one Thrust transform-reduce), kept as the reference
// of the tuned CUDA reduction that icp_linearise uses on the GPU; on the CPU
// backend the two are the same code.
IcpSystem icp_linearise_reference(ImageView<const Vec3> current_vertices, ImageView<const Vec3> current_normals,
                                  ImageView<const Vec3> model_vertices, ImageView<const Vec3> model_normals,
                                  const Intrinsics& k, const Rigid3& cam_to_world_estimate,
                                  const Rigid3& model_cam_to_world, const IcpParams& params);

// Halves a vertex or normal map by taking the top-left sample of each 2x2
// block (model maps must not be averaged across surfaces).
void subsample_map(ImageView<const Vec3> in, ImageView<Vec3> out);

}  // namespace arsim::fusion
