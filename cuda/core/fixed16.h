#pragma once
// 16-bit fixed point over a box, per coordinate: the step of v over [lo, hi]
// is round((v - lo) * 65535 / (hi - lo)), clamped to [0, 65535] (NaN to 0).
// The stream's FIXED16 positions (proto/wire/particle_codec.h), quantised on
// the host or, by the solver (ParticleSolver::quantised_positions), on the
// device: the same per-element arithmetic on both.
#include <cstdint>

#include "core/hd.h"

namespace arsim {

constexpr float kFixed16Steps = 65535.0f;

// scale = kFixed16Steps / (hi - lo), or 0 where the box is flat.
ARSIM_HD inline uint16_t fixed16_step(float v, float lo, float scale) {
  // Clamped by comparisons, which also send NaN to the low end (a host loop
  // of them vectorises).
  float s = (v - lo) * scale + 0.5f;
  s = s > 0.0f ? s : 0.0f;
  return uint16_t(int(s < kFixed16Steps ? s : kFixed16Steps));
}

}  // namespace arsim
