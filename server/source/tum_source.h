#pragma once
// TUM RGB-D benchmark layout (Sturm et al. 2012): rgb.txt and depth.txt list
// "timestamp filename"; depth PNGs hold 5000 units per metre; colour is
// registered to depth; groundtruth.txt (optional) holds camera-to-world poses.
#include <string>
#include <vector>

#include "source/source.h"

namespace arsim::source {

// Intrinsics of the benchmark's cameras: "fr1", "fr2", "fr3" or "default"
// (the benchmark's ROS default f = 525, c = (319.5, 239.5)).
Intrinsics tum_camera_intrinsics(const std::string& camera);

class TumSource final : public RgbdSource {
 public:
  TumSource(const std::string& dir, const SourceOptions& options);
  std::string describe() const override;
  Intrinsics intrinsics() const override { return intrinsics_; }
  bool is_live() const override { return false; }
  std::optional<int> frame_count() const override { return int(frames_.size()); }
  SourceStep next() override;
  void rewind() override { cursor_ = 0; }
  std::vector<io::StampedPose> ground_truth() const override { return ground_truth_; }

 private:
  struct Entry {
    double depth_time;
    std::string depth_file, color_file;  // color_file empty if no colour within 20 ms
  };
  std::string dir_, camera_;
  Intrinsics intrinsics_;
  double units_per_metre_ = 5000.0;
  std::vector<Entry> frames_;
  std::vector<io::StampedPose> ground_truth_;
  std::size_t cursor_ = 0;
};

}  // namespace arsim::source
