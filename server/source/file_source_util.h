#pragma once
// Helpers shared by the file-backed sources (TUM, 7-Scenes).
#include <string>
#include <vector>

#include "core/math.h"
#include "media/image_io.h"
#include "source/source.h"

namespace arsim::source {

// Joins a directory and a relative file name.
std::string join_path(const std::string& dir, const std::string& name);
bool is_directory(const std::string& path);
bool is_file(const std::string& path);

// Decodes a 16-bit depth PNG into metres; returns "" or why it is unusable.
std::string load_depth_png(const std::string& path, int width, int height, double units_per_metre,
                           const std::vector<uint16_t>& invalid_values, std::vector<float>& out);

// Decodes an 8-bit RGB image of the given size (resampled by nearest
// neighbour if its size differs); returns "" or why it is unusable.
std::string load_color(const std::string& path, int width, int height, std::vector<Rgb8>& out);

// A recorded dataset in a folder, a depth and a colour image a frame (TUM
// RGB-D, 7-Scenes): its length is known, it never runs live, and rewind()
// starts it again. A dataset lists its frames and reads one by position.
class DatasetSource : public RgbdSource {
 public:
  Intrinsics intrinsics() const override { return intrinsics_; }
  bool is_live() const override { return false; }
  std::optional<int> frame_count() const override { return int(frame_total()); }
  SourceStep next() override { return cursor_ < frame_total() ? read_frame(cursor_++) : SourceStep::end(); }
  void rewind() override { cursor_ = 0; }

 protected:
  DatasetSource(std::string dir, double units_per_metre) : dir_(std::move(dir)), units_per_metre_(units_per_metre) {}
  virtual std::size_t frame_total() const = 0;
  virtual SourceStep read_frame(std::size_t position) const = 0;
  // The frame's depth in metres (invalid_values read as no measurement) and
  // its colour, at the source's intrinsics; "" or why the frame is skipped.
  std::string read_depth(const std::string& file, const std::vector<uint16_t>& invalid_values, RgbdFrame& f) const;
  std::string read_color(const std::string& file, RgbdFrame& f) const;

  std::string dir_;
  double units_per_metre_;
  Intrinsics intrinsics_;

 private:
  std::size_t cursor_ = 0;
};

}  // namespace arsim::source
