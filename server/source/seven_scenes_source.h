#pragma once
// Microsoft 7-Scenes layout (Shotton et al. 2013): frame-NNNNNN.color.jpg,
// frame-NNNNNN.depth.png (16-bit millimetres, 0 and 65535 invalid) and
// frame-NNNNNN.pose.txt (4x4 camera-to-world). The colour camera is not
// registered to depth and the dataset ships no calibration between them, so
// colour is used as it is (the offset is a few pixels at table distance).
#include <string>
#include <vector>

#include "source/source.h"

namespace arsim::source {

class SevenScenesSource final : public RgbdSource {
 public:
  SevenScenesSource(const std::string& dir, const SourceOptions& options);
  std::string describe() const override;
  Intrinsics intrinsics() const override { return intrinsics_; }
  bool is_live() const override { return false; }
  std::optional<int> frame_count() const override { return int(frames_.size()); }
  SourceStep next() override;
  void rewind() override { cursor_ = 0; }
  std::vector<io::StampedPose> ground_truth() const override;

  // The dataset has no timestamps; frames are 30 Hz, so frame N is at N / 30 s.
  static constexpr double kFps = 30.0;

 private:
  std::string stem(int n) const;
  std::string dir_;
  Intrinsics intrinsics_;
  double units_per_metre_ = 1000.0;
  std::vector<int> frames_;  // frame numbers present
  std::size_t cursor_ = 0;
};

// Reads a 7-Scenes pose file (4x4 row-major camera-to-world).
Rigid3 read_seven_scenes_pose(const std::string& path);

}  // namespace arsim::source
