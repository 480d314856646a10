#pragma once
// Per-residual weights of ICP's iteratively reweighted least squares, shared
// by both backends and by the host that estimates the scale.
#include <cmath>

#include "core/hd.h"

namespace arsim::fusion {

enum class RobustLoss {
  None,   // plain least squares
  Huber,  // quadratic within k sigma, linear beyond (Huber 1964)
  Tukey,  // Tukey's biweight: outliers beyond k sigma get no weight at all
};

// The usual tuning constants: 95% of least squares' efficiency on Gaussian
// residuals (Holland & Welsch 1977).
constexpr float kHuberK = 1.345f;
constexpr float kTukeyK = 4.685f;

// Standard deviation of Kinect v1 depth at range z metres, along the axis
// (Nguyen, Izadi & Lovell 2012: 0.0012 + 0.0019 (z - 0.4)^2).
ARSIM_HD inline float kinect_depth_sigma_m(float z_m) {
  const float dz = z_m - 0.4f;
  return 0.0012f + 0.0019f * dz * dz;
}

// The inverse variance of that noise at z, relative to a point at 1 m: the
// weight of a depth measurement in ICP and, clamped at 1 m, in integration.
ARSIM_HD inline float kinect_noise_weight_rel_1m(float z_m) {
  const float sigma = kinect_depth_sigma_m(z_m), sigma_1m = kinect_depth_sigma_m(1.0f);
  return (sigma_1m * sigma_1m) / (sigma * sigma);
}

// The residuals' scale is estimated robustly, as 1.4826 times their median
// absolute value (the MAD of a zero-median distribution), from a histogram
// the linearisation fills: bin 0 below kResidualBinFloor_m (0.2 mm), then
// bins 36% wide, the last (from 5.4 cm) open-ended. The scale needs no finer.
constexpr int kResidualBins = 20;
constexpr float kResidualBinFloor_m = 0.0002f;
constexpr float kResidualBinRatio = 1.3646f;

ARSIM_HD inline int residual_bin(float r) {
  const float a = fabsf(r);
  if (!(a > kResidualBinFloor_m)) return 0;
  const int b = int(logf(a / kResidualBinFloor_m) / logf(kResidualBinRatio)) + 1;
  return b < kResidualBins ? b : kResidualBins - 1;
}

// Lower edge of bin b (b >= 1); bin 0 spans [0, floor).
inline float residual_bin_lower_m(int b) {
  return b <= 0 ? 0.0f : kResidualBinFloor_m * std::pow(kResidualBinRatio, float(b - 1));
}

// The median of |r| from a histogram of residual_bin counts, interpolated
// within its bin (linearly in the first, geometrically in the others); 0 for
// an empty histogram.
inline float median_abs_residual_m(const double* counts) {
  double total = 0;
  for (int b = 0; b < kResidualBins; ++b) total += counts[b];
  if (total <= 0) return 0.0f;
  double below = 0;
  for (int b = 0; b < kResidualBins; ++b) {
    if (below + counts[b] >= 0.5 * total) {
      const double f = counts[b] > 0 ? (0.5 * total - below) / counts[b] : 0.0;
      if (b == 0) return float(f * kResidualBinFloor_m);
      return float(residual_bin_lower_m(b) * std::pow(double(kResidualBinRatio), f));
    }
    below += counts[b];
  }
  return residual_bin_lower_m(kResidualBins - 1);
}

// IRLS weight of residual r for a loss whose threshold is k sigma
// (threshold_m > 0; any loss with threshold_m <= 0 is least squares).
ARSIM_HD inline float robust_weight(RobustLoss loss, float r, float threshold_m) {
  if (threshold_m <= 0.0f) return 1.0f;
  const float a = fabsf(r);
  switch (loss) {
    case RobustLoss::Huber: return a <= threshold_m ? 1.0f : threshold_m / a;
    case RobustLoss::Tukey: {
      if (a >= threshold_m) return 0.0f;
      const float u = 1.0f - (r / threshold_m) * (r / threshold_m);
      return u * u;
    }
    case RobustLoss::None: break;
  }
  return 1.0f;
}

}  // namespace arsim::fusion
