#include "render/gl_context.h"

#include <epoxy/egl.h>
#include <epoxy/gl.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <stdexcept>

namespace arsim::render {
namespace {

[[noreturn]] void fail(const char* step) {
  char code[32];
  std::snprintf(code, sizeof code, "0x%04x", eglGetError());
  throw std::runtime_error(std::string("headless OpenGL: ") + step + " failed (EGL error " + code + ")");
}

// (Extension entry points are called through their own pointers: libepoxy
// dispatches on the display's EGL version, and before there is a display it
// knows none.)
EGLDisplay initialised(EGLDisplay d) {
  if (d != EGL_NO_DISPLAY && eglInitialize(d, nullptr, nullptr)) return d;
  return EGL_NO_DISPLAY;
}

EGLDisplay platform_display(EGLenum platform, void* native) {
  auto get = reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(eglGetProcAddress("eglGetPlatformDisplayEXT"));
  return get ? initialised(get(platform, native, nullptr)) : EGL_NO_DISPLAY;
}

// Mesa without a display server (no GPU needed).
EGLDisplay surfaceless_display() {
  if (!epoxy_has_egl_extension(EGL_NO_DISPLAY, "EGL_MESA_platform_surfaceless")) return EGL_NO_DISPLAY;
  return platform_display(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY);
}

// The first device that initialises: the way NVIDIA's driver documents for a
// server without an X server.
EGLDisplay device_display() {
  if (!epoxy_has_egl_extension(EGL_NO_DISPLAY, "EGL_EXT_platform_device")) return EGL_NO_DISPLAY;
  auto query = reinterpret_cast<PFNEGLQUERYDEVICESEXTPROC>(eglGetProcAddress("eglQueryDevicesEXT"));
  EGLDeviceEXT devices[16];
  EGLint n = 0;
  if (!query || !query(16, devices, &n)) return EGL_NO_DISPLAY;
  for (EGLint i = 0; i < n; ++i)
    if (EGLDisplay d = platform_display(EGL_PLATFORM_DEVICE_EXT, devices[i]); d != EGL_NO_DISPLAY) return d;
  return EGL_NO_DISPLAY;
}

// ARSIM_EGL_PLATFORM (surfaceless, device or default) picks one way to reach
// the driver; without it they are tried in that order.
EGLDisplay open_display() {
  const char* env = std::getenv("ARSIM_EGL_PLATFORM");
  const std::string only = env ? env : "";
  if (!only.empty() && only != "surfaceless" && only != "device" && only != "default")
    throw std::runtime_error("headless OpenGL: ARSIM_EGL_PLATFORM is '" + only +
                             "'; it takes surfaceless, device or default");
  if (only.empty() || only == "surfaceless")
    if (EGLDisplay d = surfaceless_display(); d != EGL_NO_DISPLAY) return d;
  if (only.empty() || only == "device")
    if (EGLDisplay d = device_display(); d != EGL_NO_DISPLAY) return d;
  if (only.empty() || only == "default")
    if (EGLDisplay d = initialised(eglGetDisplay(EGL_DEFAULT_DISPLAY)); d != EGL_NO_DISPLAY) return d;
  fail(only.empty() ? "eglInitialize (surfaceless, device and default displays)"
                    : ("eglInitialize (" + only + " display)").c_str());
}

// OpenGL's rows run bottom up; the picture's, top down.
void copy_rows_flipped(const uint8_t* bottom_up, std::size_t row_bytes, std::size_t rows, uint8_t* top_down) {
  for (std::size_t y = 0; y < rows; ++y)
    std::memcpy(top_down + y * row_bytes, bottom_up + (rows - 1 - y) * row_bytes, row_bytes);
}

}  // namespace

HeadlessContext::HeadlessContext(int width, int height) : width_(width), height_(height) {
  if (width <= 0 || height <= 0 || width > 16384 || height > 16384)
    throw std::runtime_error("headless OpenGL: a " + std::to_string(width) + " x " + std::to_string(height) +
                             " image is not one it can make");
  EGLDisplay d = open_display();
  display_ = d;
  if (!eglBindAPI(EGL_OPENGL_API)) fail("eglBindAPI(OpenGL)");
  const EGLint config_attribs[] = {EGL_SURFACE_TYPE, EGL_PBUFFER_BIT, EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_NONE};
  EGLConfig config;
  EGLint n = 0;
  if (!eglChooseConfig(d, config_attribs, &config, 1, &n) || n < 1) fail("eglChooseConfig");
  const EGLint context_attribs[] = {EGL_CONTEXT_MAJOR_VERSION, 3, EGL_CONTEXT_MINOR_VERSION, 3,
                                    EGL_CONTEXT_OPENGL_PROFILE_MASK, EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT, EGL_NONE};
  EGLContext c = eglCreateContext(d, config, EGL_NO_CONTEXT, context_attribs);
  if (c == EGL_NO_CONTEXT) fail("eglCreateContext(OpenGL 3.3 core)");
  context_ = c;
  if (!eglMakeCurrent(d, EGL_NO_SURFACE, EGL_NO_SURFACE, c)) fail("eglMakeCurrent (surfaceless)");
  glGenFramebuffers(1, &fbo_);
  glBindFramebuffer(GL_FRAMEBUFFER, fbo_);
  glGenRenderbuffers(1, &color_);
  glBindRenderbuffer(GL_RENDERBUFFER, color_);
  glRenderbufferStorage(GL_RENDERBUFFER, GL_RGBA8, width, height);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, color_);
  glGenRenderbuffers(1, &depth_);
  glBindRenderbuffer(GL_RENDERBUFFER, depth_);
  glRenderbufferStorage(GL_RENDERBUFFER, GL_DEPTH_COMPONENT24, width, height);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, depth_);
  if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE)
    throw std::runtime_error("headless OpenGL: the framebuffer is incomplete");
}

HeadlessContext::~HeadlessContext() {
  for (void*& f : fences_)
    if (f) glDeleteSync(static_cast<GLsync>(f));
  if (pixel_buffers_[0]) glDeleteBuffers(2, pixel_buffers_);
  glDeleteFramebuffers(1, &fbo_);
  glDeleteRenderbuffers(1, &color_);
  glDeleteRenderbuffers(1, &depth_);
  eglMakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
  eglDestroyContext(display_, context_);
  eglTerminate(display_);
}

void HeadlessContext::bind() const {
  glBindFramebuffer(GL_FRAMEBUFFER, fbo_);
  glViewport(0, 0, width_, height_);
}

std::vector<uint8_t> HeadlessContext::read_rgb() const {
  std::vector<uint8_t> rgb;
  read_rgb(rgb);
  return rgb;
}

void HeadlessContext::read_rgb(std::vector<uint8_t>& rgb) const {
  const std::size_t row = std::size_t(width_) * 3;
  flipped_.resize(row * std::size_t(height_));
  rgb.resize(row * std::size_t(height_));
  glBindFramebuffer(GL_READ_FRAMEBUFFER, fbo_);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glReadPixels(0, 0, width_, height_, GL_RGB, GL_UNSIGNED_BYTE, flipped_.data());
  copy_rows_flipped(flipped_.data(), row, std::size_t(height_), rgb.data());
}

void HeadlessContext::start_read() {
  if (in_flight_ == 2) throw std::logic_error("headless OpenGL: a third read started before the first finished");
  const std::size_t bytes = std::size_t(width_) * std::size_t(height_) * 3;
  if (!pixel_buffers_[0]) {
    glGenBuffers(2, pixel_buffers_);
    for (unsigned b : pixel_buffers_) {
      glBindBuffer(GL_PIXEL_PACK_BUFFER, b);
      glBufferData(GL_PIXEL_PACK_BUFFER, GLsizeiptr(bytes), nullptr, GL_STREAM_READ);
    }
  }
  const int slot = (first_ + in_flight_) % 2;
  glBindFramebuffer(GL_READ_FRAMEBUFFER, fbo_);
  glBindBuffer(GL_PIXEL_PACK_BUFFER, pixel_buffers_[slot]);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glReadPixels(0, 0, width_, height_, GL_RGB, GL_UNSIGNED_BYTE, nullptr);
  glBindBuffer(GL_PIXEL_PACK_BUFFER, 0);
  fences_[slot] = glFenceSync(GL_SYNC_GPU_COMMANDS_COMPLETE, 0);
  glFlush();  // the GPU starts on the frame now, not when the CPU next waits
  ++in_flight_;
}

void HeadlessContext::finish_read(std::vector<uint8_t>& rgb) {
  if (in_flight_ == 0) throw std::logic_error("headless OpenGL: a read finished that was never started");
  const int slot = first_;
  auto fence = static_cast<GLsync>(fences_[slot]);
  GLenum waited = GL_TIMEOUT_EXPIRED;
  while (waited == GL_TIMEOUT_EXPIRED) waited = glClientWaitSync(fence, GL_SYNC_FLUSH_COMMANDS_BIT, 100'000'000);
  glDeleteSync(fence);
  fences_[slot] = nullptr;
  first_ = (first_ + 1) % 2;
  --in_flight_;
  if (waited == GL_WAIT_FAILED) throw std::runtime_error("headless OpenGL: waiting for a read-back failed");
  const std::size_t row = std::size_t(width_) * 3, h = std::size_t(height_);
  rgb.resize(row * h);
  glBindBuffer(GL_PIXEL_PACK_BUFFER, pixel_buffers_[slot]);
  const auto* pixels =
      static_cast<const uint8_t*>(glMapBufferRange(GL_PIXEL_PACK_BUFFER, 0, GLsizeiptr(row * h), GL_MAP_READ_BIT));
  if (!pixels) {
    glBindBuffer(GL_PIXEL_PACK_BUFFER, 0);
    throw std::runtime_error("headless OpenGL: the read-back buffer could not be mapped");
  }
  copy_rows_flipped(pixels, row, h, rgb.data());
  glUnmapBuffer(GL_PIXEL_PACK_BUFFER);
  glBindBuffer(GL_PIXEL_PACK_BUFFER, 0);
}

std::string HeadlessContext::renderer() const { return reinterpret_cast<const char*>(glGetString(GL_RENDERER)); }

}  // namespace arsim::render
