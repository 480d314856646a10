#pragma once
// What the server shows: each processed frame from the camera's point of
// view, the colour image with the virtual objects composited into it
// (occluded by what the sensor measured, or the fused model where it
// measured nothing), drawn by the compositor in a headless OpenGL context.
// Gathers from the pipeline what the compositor needs: the camera's pose and
// images, every rigid body's surface and pose, the cloth sheets, the fluid,
// and a cube map of the fused room for the fluid to reflect.
#include <chrono>
#include <map>
#include <memory>
#include <utility>
#include <vector>

#include "core/stage_timer.h"
#include "fusion/kinfu.h"
#include "render/compositor.h"
#include "render/gl_context.h"
#include "sim_runner.h"
#include "source/source.h"

namespace arsim {

struct SceneRenderSettings {
  bool particles_as_spheres = false;  // the debug view: every particle a sphere, no meshes or fluid surface
  int environment_size = 64;          // cube-map face, pixels (0: no reflection of the room)
  double environment_interval_s = 2.0;  // seconds of source time between cube-map refreshes
};

class SceneRenderer {
 public:
  SceneRenderer(int width, int height, SceneRenderSettings settings = {});
  // The frame composited; RGB, top row first, width x height (kept until the
  // next picture replaces it).
  const std::vector<uint8_t>& render(const source::RgbdFrame& frame, const fusion::KinectFusion& fusion,
                                     const SimRunner* sim);
  // The same in two halves, so that the CPU can do other work (encode the
  // picture before) while the GPU draws: draw() issues the frame and starts
  // reading it back, picture() waits for it. These, and render() between
  // them, throw std::logic_error when called out of turn.
  void draw(const source::RgbdFrame& frame, const fusion::KinectFusion& fusion, const SimRunner* sim);
  const std::vector<uint8_t>& picture();
  int width() const { return context_.width(); }
  int height() const { return context_.height(); }
  // "render" (the frame's wall time on the CPU: the sum of its parts) and its
  // parts "render.gather" (the occlusion depth and the objects, from the
  // pipeline), "render.draw" (the passes issued) and "render.read" (waiting
  // for the GPU, and the picture to the CPU; what the CPU did between draw()
  // and picture() is not counted), and "render.PASS" (each pass's GPU time),
  // ms per frame.
  const StageTimes& times() const { return times_; }
  render::Compositor& compositor() { return *compositor_; }
  std::string gl_renderer() const { return context_.renderer(); }

 private:
  void gather_objects(const SimRunner& sim, render::RenderFrame& rf);
  void refresh_environment(const fusion::TsdfVolume& volume, double time_s);
  void issue(const source::RgbdFrame& frame, const fusion::KinectFusion& fusion, const SimRunner* sim);
  void record_read(std::chrono::steady_clock::time_point read_started);

  render::HeadlessContext context_;
  std::unique_ptr<render::Compositor> compositor_;
  SceneRenderSettings settings_;
  StageTimes times_;
  std::vector<uint8_t> rgb_, background_;
  std::vector<float> depth_;
  std::vector<Vec3> positions_;
  std::vector<uint32_t> phases_;
  std::vector<float> fluid_, spheres_;
  std::vector<uint8_t> sphere_colors_;
  std::map<std::pair<int, int>, int> shapes_;  // (sim generation, object id) -> compositor shape
  Vec3 fluid_center_{0, 0, 0};
  double environment_time_ = -1e30;
  double issued_ms_ = 0;  // the frame's gather and draw, until its picture is read
};

// The shape's triangles with a normal for each vertex (flat: each triangle
// its own three vertices), for the compositor.
render::ShapeMesh shape_mesh(const solver::TriangleSurface& surface);
// Six cube-map faces of the fused model seen from `center` (raycasts with
// the model's colours; where a ray meets nothing, a grey sky).
render::Environment capture_environment(const fusion::TsdfVolume& volume, Vec3 center, int size);

}  // namespace arsim
