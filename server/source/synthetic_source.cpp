#include "source/synthetic_source.h"

#include <sstream>

#include "core/image.h"
#include "synthetic/render.h"
#include "synthetic/room.h"

namespace arsim::source {

namespace {

class SyntheticSource final : public RgbdSource {
 public:
  SyntheticSource(const synthetic::BuiltinScene& scene, const SourceOptions& o)
      : scene_(scene), frames_(o.synthetic_frames > 0 ? o.synthetic_frames : scene.default_frames), seed_(o.synthetic_seed) {
    intrinsics_ = o.intrinsics ? *o.intrinsics : Intrinsics{525.0f, 525.0f, 319.5f, 239.5f, 640, 480};
    noise_.enabled = o.synthetic_noise;
    const int w = intrinsics_.width, h = intrinsics_.height;
    clean_depth_.resize(w, h);
    clean_normal_.resize(w, h);
    depth_.resize(w, h);
    color_.resize(w, h);
  }

  std::string describe() const override {
    std::ostringstream s;
    s << "synthetic:" << scene_.name << " (" << frames_ << " frames at " << scene_.fps << " Hz, "
      << (noise_.enabled ? "Kinect noise model" : "noise off") << ", seed " << seed_ << ")";
    return s.str();
  }
  Intrinsics intrinsics() const override { return intrinsics_; }
  bool is_live() const override { return false; }
  std::optional<int> frame_count() const override { return frames_; }
  void rewind() override { cursor_ = 0; }

  std::vector<io::StampedPose> ground_truth() const override {
    std::vector<io::StampedPose> out;
    for (int i = 0; i < frames_; ++i) out.push_back({i / scene_.fps, scene_.camera_pose(i / scene_.fps)});
    return out;
  }

  SourceStep next() override {
    if (cursor_ >= frames_) return SourceStep::end();
    const int i = cursor_++;
    const double t = i / scene_.fps;
    const Rigid3 pose = scene_.camera_pose(t);
    synthetic::render_kinect_frame(scene_.scene, intrinsics_, pose, noise_, seed_, uint32_t(i),
                                   {clean_depth_.view(), clean_normal_.view(), depth_.view(), color_.view()});
    RgbdFrame f;
    f.index = i;
    f.timestamp = t;
    f.intrinsics = intrinsics_;
    f.depth = depth_.buffer().download();
    f.color = color_.buffer().download();
    f.ground_truth = pose;
    return SourceStep::of(std::move(f));
  }

 private:
  const synthetic::BuiltinScene& scene_;
  int frames_;
  uint32_t seed_;
  int cursor_ = 0;
  Intrinsics intrinsics_;
  synthetic::KinectNoise noise_;
  DeviceImage<float> clean_depth_;
  DeviceImage<Vec3> clean_normal_;
  DeviceImage<float> depth_;
  DeviceImage<Rgb8> color_;
};

}  // namespace

std::unique_ptr<RgbdSource> open_synthetic(const std::string& name, const SourceOptions& options) {
  const synthetic::BuiltinScene* scene = synthetic::find_builtin_scene(name);
  if (!scene) {
    std::string known;
    for (const auto& n : synthetic::builtin_scene_names()) known += (known.empty() ? "" : ", ") + n;
    throw SourceError("synthetic:" + name + ": no built-in scene of that name (known: " + known + ")");
  }
  return std::make_unique<SyntheticSource>(*scene, options);
}

}  // namespace arsim::source
