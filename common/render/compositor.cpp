#include "render/compositor.h"

#include <epoxy/gl.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>
#include <string>

#include "arsim_shaders.h"  // generated from shaders/ at configure time

namespace arsim::render {
namespace {

GLuint compile(const char* vertex, const char* fragment, const char* name) {
  auto stage = [&](GLenum type, const char* src) {
    const GLuint s = glCreateShader(type);
    glShaderSource(s, 1, &src, nullptr);
    glCompileShader(s);
    GLint ok = 0;
    glGetShaderiv(s, GL_COMPILE_STATUS, &ok);
    if (!ok) {
      char log[4096];
      glGetShaderInfoLog(s, sizeof log, nullptr, log);
      glDeleteShader(s);
      throw std::runtime_error(std::string("shader ") + name + (type == GL_VERTEX_SHADER ? " (vertex)" : " (fragment)") +
                               " does not compile: " + log);
    }
    return s;
  };
  const GLuint v = stage(GL_VERTEX_SHADER, vertex), f = stage(GL_FRAGMENT_SHADER, fragment);
  const GLuint p = glCreateProgram();
  glAttachShader(p, v);
  glAttachShader(p, f);
  glLinkProgram(p);
  glDeleteShader(v);
  glDeleteShader(f);
  GLint ok = 0;
  glGetProgramiv(p, GL_LINK_STATUS, &ok);
  if (!ok) {
    char log[4096];
    glGetProgramInfoLog(p, sizeof log, nullptr, log);
    glDeleteProgram(p);
    throw std::runtime_error(std::string("shader program ") + name + " does not link: " + log);
  }
  return p;
}

// A linked program and the locations of the uniforms asked for so far. Asked
// of the driver every frame, each would be a string lookup on its side and,
// where the driver runs GL calls on a thread of its own, a wait for that
// thread to catch up.
class Program {
 public:
  Program(const char* vertex, const char* fragment, const char* name) : id_(compile(vertex, fragment, name)) {}
  ~Program() { glDeleteProgram(id_); }
  Program(const Program&) = delete;
  Program& operator=(const Program&) = delete;
  GLuint id() const { return id_; }
  GLint operator[](const char* uniform) {
    for (const auto& [name, location] : locations_)
      if (name == uniform) return location;
    locations_.emplace_back(uniform, glGetUniformLocation(id_, uniform));
    return locations_.back().second;
  }

 private:
  GLuint id_;
  std::vector<std::pair<std::string, GLint>> locations_;
};

void set_camera(Program& program, const ViewCamera& cam) {
  glUniformMatrix4fv(program["view"], 1, GL_FALSE, cam.view.data());
  glUniformMatrix4fv(program["projection"], 1, GL_FALSE, cam.projection.data());
}

void bind_texture(int unit, GLenum target, GLuint texture) {
  glActiveTexture(GLenum(GL_TEXTURE0 + unit));
  glBindTexture(target, texture);
}

GLuint make_texture(GLenum internal, GLenum format, GLenum type, int w, int h, GLint filter) {
  GLuint t = 0;
  glGenTextures(1, &t);
  glBindTexture(GL_TEXTURE_2D, t);
  glTexImage2D(GL_TEXTURE_2D, 0, GLint(internal), w, h, 0, format, type, nullptr);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, filter);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, filter);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
  return t;
}

GLuint make_framebuffer(GLuint color, GLuint depth_texture, GLuint depth_renderbuffer) {
  GLuint f = 0;
  glGenFramebuffers(1, &f);
  glBindFramebuffer(GL_FRAMEBUFFER, f);
  glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, color, 0);
  if (depth_texture) glFramebufferTexture2D(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_TEXTURE_2D, depth_texture, 0);
  if (depth_renderbuffer) glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, depth_renderbuffer);
  if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE)
    throw std::runtime_error("renderer: an intermediate framebuffer is incomplete");
  return f;
}

// Mesh buffers: positions and a second attribute (normals as floats, or
// colours as normalised bytes), and indices.
struct MeshBuffers {
  GLuint vao = 0, vbo[2] = {0, 0}, ebo = 0;
  int count = 0;
  uint64_t version = 0;
  void create(bool byte_colors) {
    glGenVertexArrays(1, &vao);
    glGenBuffers(2, vbo);
    glGenBuffers(1, &ebo);
    glBindVertexArray(vao);
    glBindBuffer(GL_ARRAY_BUFFER, vbo[0]);
    glEnableVertexAttribArray(0);
    glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 0, nullptr);
    glBindBuffer(GL_ARRAY_BUFFER, vbo[1]);
    glEnableVertexAttribArray(1);
    if (byte_colors) glVertexAttribPointer(1, 3, GL_UNSIGNED_BYTE, GL_TRUE, 0, nullptr);
    else glVertexAttribPointer(1, 3, GL_FLOAT, GL_FALSE, 0, nullptr);
    glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, ebo);
    glBindVertexArray(0);
  }
  void draw() const {
    glBindVertexArray(vao);
    glDrawElements(GL_TRIANGLES, count, GL_UNSIGNED_INT, nullptr);
  }
  void destroy() {
    glDeleteVertexArrays(1, &vao);
    glDeleteBuffers(2, vbo);
    glDeleteBuffers(1, &ebo);
    vao = 0;
  }
  void upload(const void* a, std::size_t a_bytes, const void* b, std::size_t b_bytes, const uint32_t* idx,
              std::size_t n_idx, GLenum usage) {
    glBindVertexArray(vao);
    glBindBuffer(GL_ARRAY_BUFFER, vbo[0]);
    glBufferData(GL_ARRAY_BUFFER, GLsizeiptr(a_bytes), a, usage);
    glBindBuffer(GL_ARRAY_BUFFER, vbo[1]);
    glBufferData(GL_ARRAY_BUFFER, GLsizeiptr(b_bytes), b, usage);
    if (idx) glBufferData(GL_ELEMENT_ARRAY_BUFFER, GLsizeiptr(n_idx * sizeof(uint32_t)), idx, usage);
    count = int(n_idx);
    glBindVertexArray(0);
  }
};

// GPU time of each pass, by timer queries read back once the frame is drawn,
// and the CPU time spent issuing it.
class PassTimer {
 public:
  ~PassTimer() {
    if (!queries_.empty()) glDeleteQueries(GLsizei(queries_.size()), queries_.data());
  }
  void begin(const char* name) {
    if (used_ == queries_.size()) {
      queries_.push_back(0);
      glGenQueries(1, &queries_.back());
    }
    names_.resize(used_ + 1);
    issue_ms_.resize(used_ + 1);
    names_[used_] = name;
    started_ = std::chrono::steady_clock::now();
    glBeginQuery(GL_TIME_ELAPSED, queries_[used_++]);
  }
  void end() {
    glEndQuery(GL_TIME_ELAPSED);
    if (flush_) glFlush();
    issue_ms_[used_ - 1] = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - started_).count();
  }
  // Whether each pass goes to the GPU (glFlush) as it ends.
  bool flush() const { return flush_; }
  void set_flush(bool on) { flush_ = on; }
  void collect(std::vector<PassTime>& out) {
    out.clear();
    for (std::size_t i = 0; i < used_; ++i) {
      GLuint64 ns = 0;
      glGetQueryObjectui64v(queries_[i], GL_QUERY_RESULT, &ns);
      const double ms = double(ns) * 1e-6;
      // Passes of one name (the smoothing iterations) add up.
      auto same = std::find_if(out.begin(), out.end(), [&](const PassTime& p) { return p.name == names_[i]; });
      if (same != out.end()) {
        same->ms += ms;
        same->issue_ms += issue_ms_[i];
      } else {
        out.push_back({names_[i], ms, issue_ms_[i]});
      }
    }
    used_ = 0;
  }

 private:
  std::vector<GLuint> queries_;
  std::vector<std::string> names_;
  std::vector<double> issue_ms_;
  std::chrono::steady_clock::time_point started_;
  std::size_t used_ = 0;
  bool flush_ = true;
};

// One timed pass: the GL calls made while it is in scope.
struct Pass {
  PassTimer& t;
  Pass(PassTimer& timer, const char* name) : t(timer) { t.begin(name); }
  ~Pass() { t.end(); }
};

// Per-particle normals of a cloth grid: the sum of its triangles' (area
// weighted) normals, so the sheet shades smoothly.
void cloth_normals(const float* p, int nu, int nv, const std::vector<uint32_t>& idx, std::vector<float>& n) {
  n.assign(std::size_t(nu) * nv * 3, 0.0f);
  for (std::size_t k = 0; k + 2 < idx.size(); k += 3) {
    const float* a = p + 3 * idx[k];
    const float* b = p + 3 * idx[k + 1];
    const float* c = p + 3 * idx[k + 2];
    const float u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, v[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    const float f[3] = {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
    for (int j = 0; j < 3; ++j)
      for (int a3 = 0; a3 < 3; ++a3) n[3 * idx[k + std::size_t(j)] + std::size_t(a3)] += f[a3];
  }
}

std::vector<uint32_t> grid_triangles(int nu, int nv) {
  std::vector<uint32_t> idx;
  idx.reserve(std::size_t(nu - 1) * std::size_t(nv - 1) * 6);
  for (int j = 0; j + 1 < nv; ++j)
    for (int i = 0; i + 1 < nu; ++i) {
      const uint32_t a = uint32_t(i + nu * j), b = a + 1, c = a + uint32_t(nu), d = c + 1;
      idx.insert(idx.end(), {a, b, d, a, d, c});
    }
  return idx;
}

}  // namespace

struct Compositor::Impl {
  Program background{shaders::kFullscreenVert, shaders::kBackgroundFrag, "background"};
  Program scene_mesh{shaders::kSceneMeshVert, shaders::kSceneMeshFrag, "scene_mesh"};
  Program object{shaders::kObjectVert, shaders::kObjectFrag, "object"};
  Program spheres{shaders::kSpheresVert, shaders::kSpheresFrag, "spheres"};
  Program fluid_depth{shaders::kFluidSpriteVert, shaders::kFluidDepthFrag, "fluid_depth"};
  Program fluid_thickness{shaders::kFluidSpriteVert, shaders::kFluidThicknessFrag, "fluid_thickness"};
  Program fluid_smooth{shaders::kFullscreenVert, shaders::kFluidSmoothFrag, "fluid_smooth"};
  Program fluid_composite{shaders::kFullscreenVert, shaders::kFluidCompositeFrag, "fluid_composite"};
  Program present{shaders::kFullscreenVert, shaders::kPresentFrag, "present"};
  GLuint empty_vao = 0;
  // The picture before the fluid goes over it, and the fluid's own targets.
  int width = 0, height = 0;
  GLuint scene_color = 0, scene_depth = 0, scene_fbo = 0;
  GLuint fluid_tex[2] = {0, 0}, fluid_depth_rb = 0, fluid_fbo[2] = {0, 0};
  GLuint thickness_tex = 0, thickness_fbo = 0;
  int thickness_width = 0, thickness_height = 0;
  // The camera's images.
  GLuint bg_color = 0, bg_depth = 0;
  int bg_width = 0, bg_height = 0;
  ColorUpload bg_upload = ColorUpload::packed_bytes;
  bool times_pending = false;  // the last frame's timer queries, not read yet
  GLuint environment = 0;
  std::vector<MeshBuffers> shapes;
  std::map<ChunkKey, MeshBuffers> chunks;
  MeshBuffers cloth, points;
  std::map<std::pair<int, int>, std::vector<uint32_t>> grids;
  std::vector<float> normals_scratch;
  PassTimer timer;

  void resize(int w, int h, int thickness_downsample) {
    if (w != width || h != height) {
      release_targets();
      width = w;
      height = h;
      scene_color = make_texture(GL_RGBA8, GL_RGBA, GL_UNSIGNED_BYTE, w, h, GL_LINEAR);
      scene_depth = make_texture(GL_DEPTH_COMPONENT32F, GL_DEPTH_COMPONENT, GL_FLOAT, w, h, GL_NEAREST);
      scene_fbo = make_framebuffer(scene_color, scene_depth, 0);
      glGenRenderbuffers(1, &fluid_depth_rb);
      glBindRenderbuffer(GL_RENDERBUFFER, fluid_depth_rb);
      glRenderbufferStorage(GL_RENDERBUFFER, GL_DEPTH_COMPONENT24, w, h);
      for (int i = 0; i < 2; ++i) {
        fluid_tex[i] = make_texture(GL_R32F, GL_RED, GL_FLOAT, w, h, GL_NEAREST);
        fluid_fbo[i] = make_framebuffer(fluid_tex[i], 0, i == 0 ? fluid_depth_rb : 0);
      }
    }
    const int tw = (w + thickness_downsample - 1) / thickness_downsample;
    const int th = (h + thickness_downsample - 1) / thickness_downsample;
    if (tw == thickness_width && th == thickness_height) return;
    release_thickness();
    thickness_tex = make_texture(GL_R32F, GL_RED, GL_FLOAT, tw, th, GL_LINEAR);
    thickness_fbo = make_framebuffer(thickness_tex, 0, 0);
    thickness_width = tw;
    thickness_height = th;
  }

  void release_targets() {
    release_thickness();
    if (!width) return;
    GLuint tex[] = {scene_color, scene_depth, fluid_tex[0], fluid_tex[1]};
    glDeleteTextures(4, tex);
    GLuint fbos[] = {scene_fbo, fluid_fbo[0], fluid_fbo[1]};
    glDeleteFramebuffers(3, fbos);
    glDeleteRenderbuffers(1, &fluid_depth_rb);
    width = height = 0;
  }

  void release_thickness() {
    if (!thickness_width) return;
    glDeleteTextures(1, &thickness_tex);
    glDeleteFramebuffers(1, &thickness_fbo);
    thickness_width = thickness_height = 0;
  }

  void sync_chunks(const ChunkMap& mesh) {
    for (auto it = chunks.begin(); it != chunks.end();) {
      if (mesh.count(it->first)) {
        ++it;
        continue;
      }
      it->second.destroy();
      it = chunks.erase(it);
    }
    for (const auto& [key, chunk] : mesh) {
      MeshBuffers& b = chunks[key];
      if (b.vao && b.version == chunk.version) continue;
      if (!b.vao) b.create(true);
      b.upload(chunk.vertices.data(), chunk.vertices.size() * sizeof(float), chunk.colors.data(), chunk.colors.size(),
               chunk.indices.data(), chunk.indices.size(), GL_STATIC_DRAW);
      b.version = chunk.version;
    }
  }

  void upload_background(const RenderFrame& f, ColorUpload upload) {
    const int w = f.background_width > 0 ? f.background_width : f.width;
    const int h = f.background_height > 0 ? f.background_height : f.height;
    if (!bg_color || bg_width != w || bg_height != h || bg_upload != upload) {
      if (bg_color) {
        glDeleteTextures(1, &bg_color);
        glDeleteTextures(1, &bg_depth);
      }
      bg_color = upload == ColorUpload::packed_bytes ? make_texture(GL_R8, GL_RED, GL_UNSIGNED_BYTE, 3 * w, h, GL_NEAREST)
                                                     : make_texture(GL_RGB8, GL_RGB, GL_UNSIGNED_BYTE, w, h, GL_LINEAR);
      bg_depth = make_texture(GL_R32F, GL_RED, GL_FLOAT, w, h, GL_NEAREST);
      bg_width = w;
      bg_height = h;
      bg_upload = upload;
    }
    glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
    glBindTexture(GL_TEXTURE_2D, bg_color);
    if (upload == ColorUpload::packed_bytes)
      glTexSubImage2D(GL_TEXTURE_2D, 0, 0, 0, 3 * w, h, GL_RED, GL_UNSIGNED_BYTE, f.background_rgb);
    else
      glTexSubImage2D(GL_TEXTURE_2D, 0, 0, 0, w, h, GL_RGB, GL_UNSIGNED_BYTE, f.background_rgb);
    if (f.depth_m) {
      glBindTexture(GL_TEXTURE_2D, bg_depth);
      glTexSubImage2D(GL_TEXTURE_2D, 0, 0, 0, w, h, GL_RED, GL_FLOAT, f.depth_m);
    }
  }

  // Pixels per metre at unit depth, along the image's rows.
  static float point_scale(const RenderFrame& f) { return 0.5f * f.camera.projection[5] * float(f.height); }
};

Compositor::Compositor() : impl_(std::make_unique<Impl>()) {  // Impl compiles the shaders
  Impl& s = *impl_;
  glGenVertexArrays(1, &s.empty_vao);
  const std::string renderer = reinterpret_cast<const char*>(glGetString(GL_RENDERER));
  if (renderer.find("llvmpipe") != std::string::npos || renderer.find("softpipe") != std::string::npos)
    color_upload_ = ColorUpload::rgb_texture;
  s.cloth.create(false);
  s.points.create(true);
}

Compositor::~Compositor() {
  Impl& s = *impl_;
  s.release_targets();
  for (auto& b : s.shapes)
    if (b.vao) b.destroy();
  for (auto& [k, b] : s.chunks) b.destroy();
  s.cloth.destroy();
  s.points.destroy();
  if (s.bg_color) {
    glDeleteTextures(1, &s.bg_color);
    glDeleteTextures(1, &s.bg_depth);
  }
  if (s.environment) glDeleteTextures(1, &s.environment);
  glDeleteVertexArrays(1, &s.empty_vao);
}

int Compositor::add_shape(const ShapeMesh& mesh) {
  if (mesh.positions.size() % 3 || mesh.normals.size() != mesh.positions.size() || mesh.indices.size() % 3)
    throw std::invalid_argument("renderer: a shape needs x y z positions, a normal for each and whole triangles");
  const std::size_t n = mesh.positions.size() / 3;
  for (uint32_t i : mesh.indices)
    if (i >= n) throw std::invalid_argument("renderer: a shape's triangle names vertex " + std::to_string(i) +
                                            " of " + std::to_string(n));
  MeshBuffers b;
  b.create(false);
  b.upload(mesh.positions.data(), mesh.positions.size() * sizeof(float), mesh.normals.data(),
           mesh.normals.size() * sizeof(float), mesh.indices.data(), mesh.indices.size(), GL_STATIC_DRAW);
  impl_->shapes.push_back(b);
  return int(impl_->shapes.size()) - 1;
}

void Compositor::remove_shape(int shape) {
  if (shape < 0 || shape >= int(impl_->shapes.size()) || !impl_->shapes[std::size_t(shape)].vao) return;
  impl_->shapes[std::size_t(shape)].destroy();
}

void Compositor::set_environment(const Environment& env) {
  Impl& s = *impl_;
  if (env.size <= 0) {
    if (s.environment) glDeleteTextures(1, &s.environment);
    s.environment = 0;
    return;
  }
  for (const auto& f : env.faces)
    if (f.size() != std::size_t(env.size) * env.size * 3)
      throw std::invalid_argument("renderer: a cube-map face is not " + std::to_string(env.size) + " x " +
                                  std::to_string(env.size) + " RGB");
  if (!s.environment) glGenTextures(1, &s.environment);
  glBindTexture(GL_TEXTURE_CUBE_MAP, s.environment);
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  for (int i = 0; i < 6; ++i)
    glTexImage2D(GLenum(GL_TEXTURE_CUBE_MAP_POSITIVE_X + i), 0, GL_RGB8, env.size, env.size, 0, GL_RGB,
                 GL_UNSIGNED_BYTE, env.faces[std::size_t(i)].data());
  glTexParameteri(GL_TEXTURE_CUBE_MAP, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
  glTexParameteri(GL_TEXTURE_CUBE_MAP, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
  glTexParameteri(GL_TEXTURE_CUBE_MAP, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  glTexParameteri(GL_TEXTURE_CUBE_MAP, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
  glTexParameteri(GL_TEXTURE_CUBE_MAP, GL_TEXTURE_WRAP_R, GL_CLAMP_TO_EDGE);
}

void Compositor::render(const RenderFrame& f) {
  if (f.width <= 0 || f.height <= 0)
    throw std::invalid_argument("renderer: a frame of " + std::to_string(f.width) + " x " + std::to_string(f.height));
  for (const RigidDraw& r : f.rigids)
    if (r.shape < 0 || r.shape >= int(impl_->shapes.size()) || !impl_->shapes[std::size_t(r.shape)].vao)
      throw std::invalid_argument("renderer: rigid body shape " + std::to_string(r.shape) + " was never added or is removed");
  for (const ClothDraw& c : f.cloths)
    if (c.nu < 2 || c.nv < 2 || !c.positions)
      throw std::invalid_argument("renderer: a cloth needs positions of at least 2 x 2 particles");
  Impl& s = *impl_;
  pass_times();  // the frame before's, if nobody read them: its queries are reused
  GLint target = 0;
  glGetIntegerv(GL_DRAW_FRAMEBUFFER_BINDING, &target);
  const int downsample = std::clamp(look_.thickness_downsample, 1, 4);
  s.resize(f.width, f.height, downsample);
  const float proj_a = f.camera.projection[10], proj_b = f.camera.projection[14];

  // The picture without the fluid, into the scene target.
  glBindFramebuffer(GL_FRAMEBUFFER, s.scene_fbo);
  glViewport(0, 0, f.width, f.height);
  glDisable(GL_BLEND);
  glEnable(GL_DEPTH_TEST);
  glDepthFunc(GL_LESS);
  glDepthMask(GL_TRUE);
  glClearColor(f.clear_color[0], f.clear_color[1], f.clear_color[2], 1.0f);
  glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
  if (f.background_rgb) {
    Pass p(s.timer, "background");
    s.upload_background(f, color_upload_);
    glUseProgram(s.background.id());
    const bool packed = color_upload_ == ColorUpload::packed_bytes;
    bind_texture(0, GL_TEXTURE_2D, s.bg_color);
    bind_texture(1, GL_TEXTURE_2D, s.bg_depth);
    glUniform1i(s.background["packed_color"], packed);
    glUniform1i(s.background["color_image"], 0);  // the one of the two that the shader reads
    glUniform1i(s.background["color_bytes"], 0);
    glUniform1i(s.background["depth_image"], 1);
    glUniform1i(s.background["has_depth"], f.depth_m != nullptr);
    glUniform2i(s.background["frame_size"], f.width, f.height);
    glUniform1f(s.background["proj_a"], proj_a);
    glUniform1f(s.background["proj_b"], proj_b);
    glDepthFunc(GL_ALWAYS);
    glBindVertexArray(s.empty_vao);
    glDrawArrays(GL_TRIANGLES, 0, 3);
    glDepthFunc(GL_LESS);
  }
  if (f.scene_mesh && !f.scene_mesh->empty()) {
    Pass p(s.timer, "scene_mesh");
    s.sync_chunks(*f.scene_mesh);
    glUseProgram(s.scene_mesh.id());
    set_camera(s.scene_mesh, f.camera);
    for (const auto& [key, b] : s.chunks) b.draw();
  }
  if (!f.rigids.empty()) {
    Pass p(s.timer, "rigid");
    glUseProgram(s.object.id());
    set_camera(s.object, f.camera);
    glUniform1i(s.object["two_sided"], 0);
    for (const RigidDraw& r : f.rigids) {
      glUniformMatrix4fv(s.object["model"], 1, GL_FALSE, r.model.data());
      glUniform3fv(s.object["front_color"], 1, r.color.data());
      s.shapes[std::size_t(r.shape)].draw();
    }
  }
  if (!f.cloths.empty()) {
    Pass p(s.timer, "cloth");
    glUseProgram(s.object.id());
    set_camera(s.object, f.camera);
    const Mat4 id = identity4();
    glUniformMatrix4fv(s.object["model"], 1, GL_FALSE, id.data());
    glUniform1i(s.object["two_sided"], 1);
    for (const ClothDraw& c : f.cloths) {
      auto& idx = s.grids[{c.nu, c.nv}];
      if (idx.empty()) idx = grid_triangles(c.nu, c.nv);
      cloth_normals(c.positions, c.nu, c.nv, idx, s.normals_scratch);
      const std::size_t bytes = std::size_t(c.nu) * c.nv * 3 * sizeof(float);
      s.cloth.upload(c.positions, bytes, s.normals_scratch.data(), bytes, idx.data(), idx.size(), GL_STREAM_DRAW);
      glUniform3fv(s.object["front_color"], 1, c.front.data());
      glUniform3fv(s.object["back_color"], 1, c.back.data());
      s.cloth.draw();
    }
  }
  if (f.spheres.count > 0) {
    Pass p(s.timer, "spheres");
    glEnable(GL_PROGRAM_POINT_SIZE);
    glUseProgram(s.spheres.id());
    set_camera(s.spheres, f.camera);
    glUniform1f(s.spheres["radius"], f.spheres.radius);
    glUniform1f(s.spheres["point_scale"], Impl::point_scale(f));
    const std::size_t n = std::size_t(f.spheres.count);
    s.points.upload(f.spheres.positions, n * 3 * sizeof(float), f.spheres.colors, n * 3, nullptr, 0, GL_STREAM_DRAW);
    glBindVertexArray(s.points.vao);
    glDrawArrays(GL_POINTS, 0, GLsizei(n));
  }

  const bool fluid = f.fluid.count > 0;
  if (fluid) {
    const float r = f.fluid.radius, rt = r * std::max(look_.thickness_radius_scale, 1.0f);
    const float particle_volume = f.fluid.particle_volume > 0 ? f.fluid.particle_volume : 4.0f / 3.0f * 3.14159265f * r * r * r;
    const float volume_scale = particle_volume / (4.0f / 3.0f * 3.14159265f * rt * rt * rt);
    const std::size_t n = std::size_t(f.fluid.count);
    glEnable(GL_PROGRAM_POINT_SIZE);
    s.points.upload(f.fluid.positions, n * 3 * sizeof(float), nullptr, 0, nullptr, 0, GL_STREAM_DRAW);
    auto sprites = [&](Program& program, float radius) {
      glUseProgram(program.id());
      set_camera(program, f.camera);
      glUniform1f(program["radius"], radius);
      glUniform1f(program["point_scale"], Impl::point_scale(f));
      bind_texture(0, GL_TEXTURE_2D, s.scene_depth);
      glUniform1i(program["scene_depth"], 0);
      glBindVertexArray(s.points.vao);
      glDisableVertexAttribArray(1);
    };
    {
      Pass p(s.timer, "fluid_depth");
      // Cleared, with the scene's depth tested in the shader: starting the
      // depth buffer as a copy of the scene's (glBlitFramebuffer) made this
      // pass slower on NVIDIA's driver (CHANGELOG.md, 97a34d1).
      glBindFramebuffer(GL_FRAMEBUFFER, s.fluid_fbo[0]);
      glClearColor(0, 0, 0, 0);
      glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
      sprites(s.fluid_depth, r);
      glDrawArrays(GL_POINTS, 0, GLsizei(n));
    }
    {
      Pass p(s.timer, "fluid_thickness");
      glBindFramebuffer(GL_FRAMEBUFFER, s.thickness_fbo);
      glViewport(0, 0, s.thickness_width, s.thickness_height);
      glClear(GL_COLOR_BUFFER_BIT);
      glDisable(GL_DEPTH_TEST);
      glEnable(GL_BLEND);
      glBlendFunc(GL_ONE, GL_ONE);
      sprites(s.fluid_thickness, rt);
      const float to_frame = float(f.width) / float(s.thickness_width);
      glUniform1f(s.fluid_thickness["point_scale"], Impl::point_scale(f) / to_frame);
      glUniform1f(s.fluid_thickness["to_frame"], to_frame);
      glUniform1f(s.fluid_thickness["volume_scale"], volume_scale);
      glDrawArrays(GL_POINTS, 0, GLsizei(n));
      glDisable(GL_BLEND);
      glViewport(0, 0, f.width, f.height);
    }
    glEnableVertexAttribArray(1);
    glUseProgram(s.fluid_smooth.id());
    glUniform1i(s.fluid_smooth["depth_in"], 0);
    glUniform1f(s.fluid_smooth["radius_px_at_1m"], r * Impl::point_scale(f));
    glUniform1f(s.fluid_smooth["depth_sigma"], look_.depth_sigma_radii * r);
    glBindVertexArray(s.empty_vao);
    for (int it = 0; it < look_.smoothing_iterations; ++it)
      for (int dir = 0; dir < 2; ++dir) {
        Pass p(s.timer, "fluid_smooth");
        // Ping-pong: 0 -> 1 along x, 1 -> 0 along y.
        glBindFramebuffer(GL_FRAMEBUFFER, s.fluid_fbo[1 - dir]);
        bind_texture(0, GL_TEXTURE_2D, s.fluid_tex[dir]);
        glUniform2i(s.fluid_smooth["direction"], dir == 0 ? 1 : 0, dir == 0 ? 0 : 1);
        glDrawArrays(GL_TRIANGLES, 0, 3);
      }
  }

  // The picture, with the fluid over it where there is some, into the caller's framebuffer.
  glBindFramebuffer(GL_FRAMEBUFFER, GLuint(target));
  glViewport(0, 0, f.width, f.height);
  glEnable(GL_DEPTH_TEST);
  glDepthFunc(GL_ALWAYS);
  glBindVertexArray(s.empty_vao);
  if (fluid) {
    Pass p(s.timer, "fluid_composite");
    Program& c = s.fluid_composite;
    glUseProgram(c.id());
    bind_texture(0, GL_TEXTURE_2D, s.scene_color);
    bind_texture(1, GL_TEXTURE_2D, s.scene_depth);
    bind_texture(2, GL_TEXTURE_2D, s.fluid_tex[0]);
    bind_texture(3, GL_TEXTURE_2D, s.thickness_tex);
    bind_texture(4, GL_TEXTURE_CUBE_MAP, s.environment);
    glUniform1i(c["scene_color"], 0);
    glUniform1i(c["scene_depth"], 1);
    glUniform1i(c["fluid_depth"], 2);
    glUniform1i(c["thickness"], 3);
    glUniform1i(c["environment"], 4);
    glUniform1i(c["has_environment"], s.environment != 0);
    glUniformMatrix4fv(c["projection"], 1, GL_FALSE, f.camera.projection.data());
    // Eye to world: the transpose of the view's rotation.
    float e2w[9];
    for (int r = 0; r < 3; ++r)
      for (int col = 0; col < 3; ++col) e2w[col * 3 + r] = f.camera.view[r * 4 + col];
    glUniformMatrix3fv(c["eye_to_world"], 1, GL_FALSE, e2w);
    glUniform3fv(c["absorption"], 1, look_.absorption.data());
    glUniform3fv(c["fluid_color"], 1, look_.color.data());
    glUniform1f(c["refraction"], look_.refraction);
    glUniform1f(c["reflection"], look_.reflection);
    glUniform1f(c["film"], look_.film_radii * f.fluid.radius);
    glDrawArrays(GL_TRIANGLES, 0, 3);
  } else {
    Pass p(s.timer, "present");
    glUseProgram(s.present.id());
    bind_texture(0, GL_TEXTURE_2D, s.scene_color);
    bind_texture(1, GL_TEXTURE_2D, s.scene_depth);
    glUniform1i(s.present["scene_color"], 0);
    glUniform1i(s.present["scene_depth"], 1);
    glDrawArrays(GL_TRIANGLES, 0, 3);
  }
  glDepthFunc(GL_LESS);
  glBindVertexArray(0);
  glActiveTexture(GL_TEXTURE0);
  s.times_pending = true;
}

bool Compositor::flush_passes() const { return impl_->timer.flush(); }
void Compositor::set_flush_passes(bool on) { impl_->timer.set_flush(on); }

const std::vector<PassTime>& Compositor::pass_times() const {
  if (impl_->times_pending) {
    impl_->timer.collect(pass_times_);
    impl_->times_pending = false;
  }
  return pass_times_;
}

}  // namespace arsim::render
