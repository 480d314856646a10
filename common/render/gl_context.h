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
  // Reading back without waiting: start_read() queues the copy of the
  // framebuffer into a pixel buffer and returns at once; finish_read() waits
  // for the oldest one started and hands over its picture (RGB, top row
  // first). Two may be in flight, so that the GPU draws and copies one frame
  // while the CPU works on the one before. Both throw std::logic_error when
  // called out of turn (a third start, a finish with none started).
  void start_read();
  void finish_read(std::vector<uint8_t>& rgb);
  int reads_in_flight() const { return in_flight_; }
  std::string renderer() const;  // GL_RENDERER
  int width() const { return width_; }
  int height() const { return height_; }

 private:
  int width_, height_;
  void* display_ = nullptr;
  void* context_ = nullptr;
  unsigned fbo_ = 0, color_ = 0, depth_ = 0;
  mutable std::vector<uint8_t> flipped_;
  unsigned pixel_buffers_[2] = {0, 0};
  void* fences_[2] = {nullptr, nullptr};
  int first_ = 0, in_flight_ = 0;  // the oldest read in flight, and how many
};

}  // namespace arsim::render
