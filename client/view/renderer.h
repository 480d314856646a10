#pragma once
// Draws a SceneState with OpenGL 3.3 core: the fused mesh with its colours and
// the particles as spheres, seen from the server's camera or an orbit camera.
// Needs a current context (a GLFW window, or headless_context.h); the shaders
// are those of shaders/view_*.
#include <array>
#include <map>
#include <tuple>
#include <vector>

#include "view/scene_state.h"

namespace arsim::view {

using Mat4 = std::array<float, 16>;  // column-major, as OpenGL takes it

struct ViewCamera {
  Mat4 view, projection;
};

// The server's camera (Kinect frame: x right, y down, z forward) at its
// intrinsics, for an image of width x height.
ViewCamera camera_view(const SceneState& s, int width, int height);
// Looking at the scene's centre from yaw/pitch (radians) and distance
// (metres), with up opposite the camera's y axis (down in the image).
ViewCamera orbit_view(const SceneState& s, float yaw, float pitch, float distance, int width, int height);

class Renderer {
 public:
  Renderer();  // compiles the shaders; throws std::runtime_error with the compiler's log
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;
  // Draws into the bound framebuffer's viewport of width x height.
  void draw(const SceneState& s, const ViewCamera& cam, int width, int height);

 private:
  struct ChunkBuffers {
    unsigned vao = 0, vbo[2] = {0, 0}, ebo = 0;
    int count = 0;
    uint64_t version = 0;
  };
  void sync_mesh(const SceneState& s);
  unsigned mesh_program_ = 0, point_program_ = 0;
  unsigned points_vao_ = 0, points_vbo_[2] = {0, 0};
  std::map<std::tuple<int, int, int>, ChunkBuffers> chunks_;
};

}  // namespace arsim::view
