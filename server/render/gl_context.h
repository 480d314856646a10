#pragma once
// An OpenGL 3.3 core context without a window (EGL: Mesa's llvmpipe through
// its surfaceless platform on a machine without a display, the NVIDIA driver
// through the EGL device platform on a GPU server) and a framebuffer of a
// fixed size to draw into and read back. ARSIM_EGL_PLATFORM picks the way in.
#include <cstdint>
#include <string>
#include <vector>

namespace arsim::render {

class HeadlessContext {
 public:
  HeadlessContext(int width, int height);  // throws std::runtime_error saying which EGL step failed
  ~HeadlessContext();
  HeadlessContext(const HeadlessContext&) = delete;
  HeadlessContext& operator=(const HeadlessContext&) = delete;
  // Makes this context's framebuffer the one drawn into (renderers bind their
  // own on the way).
  void bind() const;
  // The framebuffer's pixels, RGB, top row first.
  std::vector<uint8_t> read_rgb() const;
  void read_rgb(std::vector<uint8_t>& rgb) const;  // into a buffer the caller keeps
  std::string renderer() const;  // GL_RENDERER
  int width() const { return width_; }
  int height() const { return height_; }

 private:
  int width_, height_;
  void* display_ = nullptr;
  void* context_ = nullptr;
  unsigned fbo_ = 0, color_ = 0, depth_ = 0;
  mutable std::vector<uint8_t> flipped_;
};

}  // namespace arsim::render
