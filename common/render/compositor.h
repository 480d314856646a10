#pragma once
// The compositing renderer: one picture of the real scene and the virtual
// objects. From the camera's point of view the camera's own colour image is
// the background, at the depth the sensor measured, so real things in front
// of a virtual object hide it; from a free camera the fused mesh is the
// scene. Rigid bodies are shaded meshes at their shape-matching pose, cloth
// a two-sided mesh, fluid is drawn by screen-space fluid rendering (van der
// Laan, Green and Sainz 2009), and any particles can be drawn as spheres.
//
// OpenGL 3.3 core, in whatever context is current (a GLFW window, or
// gl_context.h's headless EGL one). Passes run only when the frame has what
// they draw, and each pass's GPU time is measured.
#include <array>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <tuple>
#include <vector>

#include "render/gl_math.h"

namespace arsim::render {

// One chunk of the fused mesh, world coordinates.
struct MeshChunk {
  std::vector<float> vertices;   // x y z
  std::vector<uint8_t> colors;   // r g b
  std::vector<uint32_t> indices;
  uint64_t version = 0;          // changes whenever the chunk does
};
using ChunkKey = std::tuple<int, int, int>;
using ChunkMap = std::map<ChunkKey, MeshChunk>;

// A rigid body's surface in its body frame, with a normal per vertex.
struct ShapeMesh {
  std::vector<float> positions, normals;  // x y z each
  std::vector<uint32_t> indices;
};

struct RigidDraw {
  int shape = -1;  // from Compositor::add_shape
  Mat4 model = identity4();
  Vec3f color{0.85f, 0.45f, 0.2f};
};

struct ClothDraw {
  const float* positions = nullptr;  // nu x nv particles, x y z, i + nu * j
  int nu = 0, nv = 0;
  Vec3f front{0.8f, 0.15f, 0.2f}, back{0.55f, 0.5f, 0.45f};
};

struct SpheresDraw {
  const float* positions = nullptr;  // x y z
  const uint8_t* colors = nullptr;   // r g b
  int count = 0;
  float radius = 0.01f;
};

struct FluidDraw {
  const float* positions = nullptr;  // x y z
  int count = 0;
  float radius = 0.01f;           // of the drawn spheres
  float particle_volume = 0.0f;   // m^3 a particle stands for (spacing^3); 0: the sphere's own
};

// How fluid looks. absorption is Beer-Lambert's per channel (1/m): light
// crossing t metres keeps exp(-absorption * t) of itself.
struct FluidLook {
  Vec3f absorption{12.0f, 4.0f, 2.0f};
  Vec3f color{0.05f, 0.2f, 0.35f};  // what the lost light is replaced by
  float refraction = 0.3f;           // uv offset per metre of thickness along the normal
  float reflection = 1.0f;           // 0: no reflection or highlight
  // Fluid thinner than this many particle radii reflects less (1 - exp(-t / film)): spray and lone drops,
  // whose screen-space normals are noise, do not glitter.
  float film_radii = 4.0f;
  int smoothing_iterations = 2;      // of the separable bilateral filter
  // Thickness sprites are this many particle radii across: overlapping
  // neighbours add up to an even thickness instead of one bump per particle.
  float thickness_radius_scale = 2.0f;
  // Thickness is drawn at 1/N of the frame's width and height (1 to 4) and
  // filtered up: it varies slowly across the fluid, and its large additive
  // sprites are most of the fluid's cost. arsim-bench-render measures each
  // resolution and how far its picture is from full resolution's.
  int thickness_downsample = 4;
  float depth_sigma_radii = 2.0f;    // its depth range, in particle radii
};

struct RenderFrame {
  int width = 0, height = 0;
  ViewCamera camera;
  // Camera view: the colour image (width x height, RGB, top row first) and,
  // optionally, the depth along the camera's z for each pixel (metres; 0 =
  // unknown, occludes nothing). Without an image, clear_color is the background.
  const uint8_t* background_rgb = nullptr;
  const float* depth_m = nullptr;
  int background_width = 0, background_height = 0;  // the image's size if not the frame's (stretched to fit)
  Vec3f clear_color{0.08f, 0.09f, 0.11f};
  // Free camera: the fused mesh (kept on the GPU between frames by chunk version).
  const ChunkMap* scene_mesh = nullptr;
  std::vector<RigidDraw> rigids;
  std::vector<ClothDraw> cloths;
  SpheresDraw spheres;
  FluidDraw fluid;
};

struct PassTime {
  std::string name;
  double ms = 0.0;        // GPU time of the pass
  double issue_ms = 0.0;  // CPU time spent making its GL calls (uploads included)
};

// Six faces of a cube map around a point, RGB, size x size each, in OpenGL's
// order (+x, -x, +y, -y, +z, -z of the world), rows as OpenGL takes them.
struct Environment {
  int size = 0;
  std::array<std::vector<uint8_t>, 6> faces;
};

// How the camera's colour image goes to the GPU. Drivers differ in which is
// cheaper (docs/performance.md, the renderer's transfers): NVIDIA's converts
// packed RGB for an RGB texture on the CPU, so the same bytes go up faster as
// a one-channel texture that the shader unpacks; Mesa's llvmpipe runs shaders
// on the CPU, where unpacking costs more than the conversion saves.
enum class ColorUpload {
  rgb_texture,   // an RGB8 texture, filtered by the texture unit
  packed_bytes,  // an R8 texture three bytes a pixel, unpacked and filtered by the shader
};

class Compositor {
 public:
  Compositor();  // compiles the shaders; throws std::runtime_error with the compiler's log
  ~Compositor();
  Compositor(const Compositor&) = delete;
  Compositor& operator=(const Compositor&) = delete;

  // A rigid shape's mesh, uploaded once; the id goes in RigidDraw::shape.
  int add_shape(const ShapeMesh& mesh);
  // Frees a shape's buffers (its id is not reused; drawing it is refused).
  void remove_shape(int shape);
  // What the fluid reflects (a cube map of the fused scene); none: a grey sky.
  void set_environment(const Environment& env);
  FluidLook& fluid_look() { return look_; }
  // packed_bytes unless the OpenGL renderer is a software one (llvmpipe, softpipe).
  ColorUpload color_upload() const { return color_upload_; }
  void set_color_upload(ColorUpload c) { color_upload_ = c; }
  // Whether each pass is handed to the GPU (glFlush) as soon as it is issued,
  // so that the GPU draws it while the CPU issues the next; otherwise the
  // driver submits when its command buffer fills or the frame is read back.
  bool flush_passes() const;
  void set_flush_passes(bool on);

  // Draws the frame into the framebuffer bound when called (its viewport of
  // width x height). Throws std::invalid_argument for a frame that names an
  // unknown shape or has a size of zero.
  void render(const RenderFrame& frame);
  // The last frame's passes, in the order they ran. Read once the frame is
  // on the CPU (glReadPixels): render() does not wait for the GPU to finish
  // only to time it, so asked for sooner, this waits.
  const std::vector<PassTime>& pass_times() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  FluidLook look_;
  ColorUpload color_upload_ = ColorUpload::packed_bytes;
  mutable std::vector<PassTime> pass_times_;
};

}  // namespace arsim::render
