#include "source/kinect_depth_model.h"

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>

#include "source/source.h"

namespace arsim::source {

bool read_fakenect_device_json(const std::string& path, KinectZeroPlane& out) {
  std::ifstream f(path);
  if (!f) return false;
  nlohmann::json j;
  try {
    f >> j;
    const auto& reg = j.at("reg_info");
    KinectZeroPlane zp = out;
    if (reg.contains("zero_plane_info")) {
      const auto& z = reg.at("zero_plane_info");
      zp.dcmos_emitter_dist_cm = z.at("dcmos_emitter_dist").get<double>();
      zp.dcmos_rcmos_dist_cm = z.at("dcmos_rcmos_dist").get<double>();
      zp.reference_distance_mm = z.at("reference_distance").get<double>();
      zp.reference_pixel_size_mm = z.at("reference_pixel_size").get<double>();
    }
    if (reg.contains("const_shift")) zp.const_shift = reg.at("const_shift").get<double>();
    if (!(zp.reference_distance_mm > 0) || !(zp.reference_pixel_size_mm > 0) || !(zp.dcmos_emitter_dist_cm > 0))
      throw SourceError(path + ": registration values must be positive");
    out = zp;
  } catch (const nlohmann::json::exception& e) {
    throw SourceError(path + ": malformed fakenect device.json (" + e.what() + ")");
  }
  return true;
}

KinectDepthModel::KinectDepthModel(const KinectZeroPlane& zp) : zp_(zp), lut_(2048, 0) {
  // Zero-plane model: the raw value is a fixed-point disparity relative to a
  // reference plane at reference_distance; similar triangles over the
  // projector-camera baseline give the metric depth.
  const double param_coeff = 4.0, shift_scale = 10.0, s2d_offset = 0.375;
  for (int raw = 0; raw < 2047; ++raw) {
    const double fixed_ref_x = (raw - param_coeff * zp.const_shift) / param_coeff - s2d_offset;
    const double metric = fixed_ref_x * zp.reference_pixel_size_mm;
    const double denom = zp.dcmos_emitter_dist_cm - metric;
    if (denom <= 0) continue;
    const double mm = shift_scale * (metric * zp.reference_distance_mm / denom + zp.reference_distance_mm);
    if (mm > 0 && mm < 10000) lut_[raw] = uint16_t(std::lround(mm));
  }
}

Intrinsics KinectDepthModel::depth_intrinsics() const {
  // libfreenect's camera_to_world: the 640x480 image is the 1280x1024 sensor
  // cropped to 1280x960 and halved, so a pixel is twice the sensor pixel.
  const float f = float(zp_.reference_distance_mm / (2.0 * zp_.reference_pixel_size_mm));
  return Intrinsics{f, f, 319.5f, 239.5f, 640, 480};
}

void KinectDepthModel::convert(const uint16_t* raw, const uint8_t* rgb, const Intrinsics& rgb_k,
                               std::vector<float>& depth_m, std::vector<Rgb8>& color) const {
  const Intrinsics dk = depth_intrinsics();
  const int n = dk.width * dk.height;
  depth_m.assign(n, 0.0f);
  for (int i = 0; i < n; ++i) depth_m[i] = raw_to_mm(raw[i] & 0x07ff) * 0.001f;
  color.clear();
  if (!rgb) return;
  color.assign(n, Rgb8{0, 0, 0});
  // The RGB camera sits dcmos_rcmos_dist to the IR camera's right (+x).
  const float baseline = float(zp_.dcmos_rcmos_dist_cm * 0.01);
  for (int y = 0; y < dk.height; ++y)
    for (int x = 0; x < dk.width; ++x) {
      const int i = y * dk.width + x;
      if (depth_m[i] <= 0) continue;
      Vec3 p = dk.unproject(float(x), float(y), depth_m[i]);
      p.x -= baseline;
      const int u = int(std::lround(rgb_k.u(p))), v = int(std::lround(rgb_k.v(p)));
      if (u < 0 || v < 0 || u >= rgb_k.width || v >= rgb_k.height) continue;
      const uint8_t* c = rgb + 3 * (std::size_t(v) * rgb_k.width + u);
      color[i] = Rgb8{c[0], c[1], c[2]};
    }
}

}  // namespace arsim::source
