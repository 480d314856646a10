#pragma once
// Draws a SceneState with the compositing renderer (render/compositor.h, the
// server's own): the fused mesh with its colours and the particles as
// spheres, seen from the server's camera or an orbit camera. Needs a current
// OpenGL 3.3 core context (a GLFW window, or render/gl_context.h).
#include <map>
#include <utility>

#include "render/compositor.h"
#include "view/scene_state.h"

namespace arsim::view {

using Mat4 = render::Mat4;
using ViewCamera = render::ViewCamera;

// The server's camera (Kinect frame: x right, y down, z forward) at its
// intrinsics, for an image of width x height.
ViewCamera camera_view(const SceneState& s, int width, int height);
// Looking at the scene's centre from yaw/pitch (radians) and distance
// (metres), with up opposite the camera's y axis (down in the image).
ViewCamera orbit_view(const SceneState& s, float yaw, float pitch, float distance, int width, int height);

class Renderer {
 public:
  // particles_as_spheres: the debug view, every particle a sphere; otherwise
  // rigid bodies with surfaces as meshes, cloth as sheets, fluid as fluid.
  explicit Renderer(bool particles_as_spheres = false) : spheres_only_(particles_as_spheres) {}
  // Draws into the bound framebuffer's viewport of width x height.
  void draw(const SceneState& s, const ViewCamera& cam, int width, int height);
  // A decoded video picture (RGB, top row first, pw x ph) stretched over the viewport.
  void draw_picture(const uint8_t* rgb, int pw, int ph, int width, int height);
  const std::vector<render::PassTime>& pass_times() const { return compositor_.pass_times(); }

 private:
  render::Compositor compositor_;
  bool spheres_only_;
  std::map<uint32_t, std::pair<uint64_t, int>> shapes_;  // object -> (surface version, compositor shape)
};

}  // namespace arsim::view
