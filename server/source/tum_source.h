#pragma once
// TUM RGB-D benchmark layout (Sturm et al. 2012): rgb.txt and depth.txt list
// "timestamp filename"; depth PNGs hold 5000 units per metre; colour is
// registered to depth; groundtruth.txt (optional) holds camera-to-world poses.
#include <string>
#include <vector>

#include "source/file_source_util.h"

namespace arsim::source {

// Intrinsics of the benchmark's cameras: "fr1", "fr2", "fr3" or "default"
// (the benchmark's ROS default f = 525, c = (319.5, 239.5)).
Intrinsics tum_camera_intrinsics(const std::string& camera);

class TumSource final : public DatasetSource {
 public:
  TumSource(const std::string& dir, const SourceOptions& options);
  std::string describe() const override;
  std::vector<io::StampedPose> ground_truth() const override { return ground_truth_; }

 private:
  std::size_t frame_total() const override { return frames_.size(); }
  SourceStep read_frame(std::size_t position) const override;

  struct Entry {
    double depth_time;
    std::string depth_file, color_file;  // color_file empty if no colour within 20 ms
  };
  std::string camera_;
  std::vector<Entry> frames_;
  std::vector<io::StampedPose> ground_truth_;
};

}  // namespace arsim::source
