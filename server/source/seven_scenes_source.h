#pragma once
// Microsoft 7-Scenes layout (Shotton et al. 2013): frame-NNNNNN.color.jpg,
// frame-NNNNNN.depth.png (16-bit millimetres, 0 and 65535 invalid) and
// frame-NNNNNN.pose.txt (4x4 camera-to-world). The colour camera is not
// registered to depth and the dataset ships no calibration between them, so
// colour is used as it is (the offset is a few pixels at table distance).
#include <string>
#include <vector>

#include "source/file_source_util.h"

namespace arsim::source {

class SevenScenesSource final : public DatasetSource {
 public:
  SevenScenesSource(const std::string& dir, const SourceOptions& options);
  std::string describe() const override;
  std::vector<io::StampedPose> ground_truth() const override;

  // The dataset has no timestamps; frames are 30 Hz, so frame N is at N / 30 s.
  static constexpr double kFps = 30.0;

 private:
  std::size_t frame_total() const override { return frames_.size(); }
  SourceStep read_frame(std::size_t position) const override;
  std::string stem(int n) const;
  std::vector<int> frames_;  // frame numbers present
};

// Reads a 7-Scenes pose file (4x4 row-major camera-to-world).
Rigid3 read_seven_scenes_pose(const std::string& path);

}  // namespace arsim::source
