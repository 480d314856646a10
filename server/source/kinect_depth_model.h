#pragma once
// The Kinect v1 depth model libfreenect's registration uses, for raw 11-bit
// disparity that arrives without conversion (Debian's fakenect 0.5.3 replays
// only FREENECT_DEPTH_11BIT): the zero-plane model turns a disparity into
// millimetres, and colour is registered to depth through the 2.3 cm baseline
// between the IR and RGB cameras.
#include <cstdint>
#include <string>
#include <vector>

#include "core/math.h"
#include "core/intrinsics.h"

namespace arsim::source {

struct KinectZeroPlane {
  // libfreenect's defaults for a device it cannot query; a recording's
  // device.json overrides them.
  double dcmos_emitter_dist_cm = 7.5;  // IR camera to IR projector
  double dcmos_rcmos_dist_cm = 2.3;    // IR camera to RGB camera
  double reference_distance_mm = 120.0;
  double reference_pixel_size_mm = 0.1042;  // on the 1280x1024 sensor
  double const_shift = 200.0;
};

// Reads reg_info.zero_plane_info and const_shift from a fakenect device.json;
// returns false (and leaves `out` alone) if the file is absent.
bool read_fakenect_device_json(const std::string& path, KinectZeroPlane& out);

class KinectDepthModel {
 public:
  explicit KinectDepthModel(const KinectZeroPlane& zp = {});
  // Millimetres for a raw 11-bit value; 0 for 2047 (no data) and out-of-range values.
  uint16_t raw_to_mm(uint16_t raw) const { return raw < lut_.size() ? lut_[raw] : 0; }
  // Intrinsics of the 640x480 IR image the depth lives in.
  Intrinsics depth_intrinsics() const;
  // Converts a raw frame to metres and samples, for every depth pixel, the
  // colour the RGB camera (rgb_k, nominal) saw at the same 3D point.
  void convert(const uint16_t* raw, const uint8_t* rgb, const Intrinsics& rgb_k, std::vector<float>& depth_m,
               std::vector<Rgb8>& color) const;
  const KinectZeroPlane& zero_plane() const { return zp_; }

 private:
  KinectZeroPlane zp_;
  std::vector<uint16_t> lut_;
};

}  // namespace arsim::source
