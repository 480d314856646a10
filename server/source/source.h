#pragma once
// RGB-D sources: one interface, many backends. A source yields timestamped
// metric depth with registered colour and its intrinsics; nothing downstream
// knows which backend produced it.
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/math.h"
#include "core/intrinsics.h"
#include "io/trajectory.h"

namespace arsim::source {

// A source that cannot be opened, or a fault that ends it.
struct SourceError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct RgbdFrame {
  int index = 0;           // position in the source, counting skipped frames
  double timestamp = 0.0;  // seconds, the source's own clock
  Intrinsics intrinsics;
  std::vector<float> depth;  // metres, 0 = no measurement, width x height
  std::vector<Rgb8> color;   // registered to depth, same size; empty if none
  // False where the source has no calibration between its colour and depth
  // cameras: the colour is then good for the picture, not for tracking.
  bool color_registered = true;
  std::optional<Rigid3> ground_truth;  // camera-to-world, where the source knows it
  uint64_t received_unix_ns = 0;       // server clock (ns since the Unix epoch) when the frame was read
};

// What next() produced: a frame, a bad frame that was skipped (with the
// reason, naming the file), or the end of a recorded source.
struct SourceStep {
  enum class Kind { Frame, Skipped, End } kind = Kind::End;
  RgbdFrame frame;
  std::string reason;
  static SourceStep end() { return {}; }
  static SourceStep skipped(std::string why) {
    SourceStep s;
    s.kind = Kind::Skipped;
    s.reason = std::move(why);
    return s;
  }
  static SourceStep of(RgbdFrame f) {
    SourceStep s;
    s.kind = Kind::Frame;
    s.frame = std::move(f);
    return s;
  }
};

class RgbdSource {
 public:
  virtual ~RgbdSource() = default;
  virtual std::string describe() const = 0;
  virtual Intrinsics intrinsics() const = 0;
  // Live sources run until stopped; recorded ones end.
  virtual bool is_live() const = 0;
  // Number of frames when known (recorded sources), else nullopt.
  virtual std::optional<int> frame_count() const = 0;
  // Blocks until the next frame (live) or reads it (recorded).
  virtual SourceStep next() = 0;
  // Starts a recorded source again from its first frame (for --loop).
  virtual void rewind() = 0;
  // Asks a blocking next() to return End soon (Ctrl-C); safe from any thread.
  virtual void request_stop() {}
  // The source's whole true trajectory, where it has one.
  virtual std::vector<io::StampedPose> ground_truth() const { return {}; }
  // Frames a live source dropped because the pipeline was still busy with
  // earlier ones (it keeps the newest, never stalling the sensor); any thread.
  virtual uint64_t dropped_frames() const { return 0; }
};

struct SourceOptions {
  std::optional<Intrinsics> intrinsics;  // overrides the source's own
  std::optional<double> depth_units_per_metre;  // overrides TUM 5000 / 7-Scenes 1000
  std::string tum_camera;  // "fr1", "fr2", "fr3", "default" or "" (guess from the folder name)
  std::string freenect_library;  // overrides the search for libfreenect / fakenect
  int synthetic_frames = 0;      // 0 = the scene's default length
  uint32_t synthetic_seed = 1;
  bool synthetic_noise = true;
};

// Opens "kinect[:INDEX]", "fakenect:DIR", "tum:DIR", "7scenes:DIR" or
// "synthetic:NAME". Throws SourceError naming the URI and what is wrong.
std::unique_ptr<RgbdSource> open_source(const std::string& uri, const SourceOptions& options = {});

// Checks of a decoded metric depth image shared by the file sources: returns
// an empty string if usable, else why not (naming `what`).
std::string check_depth(const std::vector<float>& depth, const std::string& what, double units_per_metre);

}  // namespace arsim::source
