#include "view/renderer.h"

#include <epoxy/gl.h>

#include <cmath>
#include <stdexcept>
#include <string>

#include "view_shaders.h"  // generated from shaders/ at configure time

namespace arsim::view {
namespace {

Mat4 multiply(const Mat4& a, const Mat4& b) {
  Mat4 c{};
  for (int col = 0; col < 4; ++col)
    for (int row = 0; row < 4; ++row) {
      float s = 0;
      for (int k = 0; k < 4; ++k) s += a[k * 4 + row] * b[col * 4 + k];
      c[col * 4 + row] = s;
    }
  return c;
}

// Rotation of a unit quaternion as a 3x3 (row-major) matrix.
std::array<float, 9> rotation(const v1::Quat& q) {
  const float x = q.x(), y = q.y(), z = q.z(), w = q.w();
  const float n = std::sqrt(x * x + y * y + z * z + w * w);
  if (n < 1e-6f) return {1, 0, 0, 0, 1, 0, 0, 0, 1};
  const float a = x / n, b = y / n, c = z / n, d = w / n;
  return {1 - 2 * (b * b + c * c), 2 * (a * b - c * d),     2 * (a * c + b * d),
          2 * (a * b + c * d),     1 - 2 * (a * a + c * c), 2 * (b * c - a * d),
          2 * (a * c - b * d),     2 * (b * c + a * d),     1 - 2 * (a * a + b * b)};
}

// World to the OpenGL eye (x right, y up, looking down -z) of a camera-to-world
// pose whose camera frame is x right, y down, z forward.
Mat4 view_of_pose(const std::array<float, 9>& R, const float t[3]) {
  Mat4 m{};
  const float flip[3] = {1, -1, -1};
  for (int r = 0; r < 3; ++r) {
    // Row r of R^T is column r of R.
    float dot = 0;
    for (int k = 0; k < 3; ++k) {
      m[k * 4 + r] = flip[r] * R[k * 3 + r];
      dot += R[k * 3 + r] * t[k];
    }
    m[12 + r] = -flip[r] * dot;
  }
  m[15] = 1;
  return m;
}

Mat4 projection_from_intrinsics(float fx, float fy, float cx, float cy, int w, int h, float n, float f) {
  Mat4 p{};
  p[0] = 2 * fx / float(w);
  p[5] = 2 * fy / float(h);
  p[8] = 1 - 2 * cx / float(w);
  p[9] = 2 * cy / float(h) - 1;
  p[10] = -(f + n) / (f - n);
  p[11] = -1;
  p[14] = -2 * f * n / (f - n);
  return p;
}

unsigned compile(const char* vertex, const char* fragment, const char* name) {
  auto stage = [&](GLenum type, const char* src) {
    const GLuint s = glCreateShader(type);
    glShaderSource(s, 1, &src, nullptr);
    glCompileShader(s);
    GLint ok = 0;
    glGetShaderiv(s, GL_COMPILE_STATUS, &ok);
    if (!ok) {
      char log[2048];
      glGetShaderInfoLog(s, sizeof log, nullptr, log);
      throw std::runtime_error(std::string("shader ") + name + (type == GL_VERTEX_SHADER ? ".vert" : ".frag") +
                               " does not compile: " + log);
    }
    return s;
  };
  const GLuint p = glCreateProgram();
  const GLuint v = stage(GL_VERTEX_SHADER, vertex), fr = stage(GL_FRAGMENT_SHADER, fragment);
  glAttachShader(p, v);
  glAttachShader(p, fr);
  glLinkProgram(p);
  glDeleteShader(v);
  glDeleteShader(fr);
  GLint ok = 0;
  glGetProgramiv(p, GL_LINK_STATUS, &ok);
  if (!ok) {
    char log[2048];
    glGetProgramInfoLog(p, sizeof log, nullptr, log);
    throw std::runtime_error(std::string("shader program ") + name + " does not link: " + log);
  }
  return p;
}

void set_matrices(unsigned program, const ViewCamera& cam) {
  glUniformMatrix4fv(glGetUniformLocation(program, "view"), 1, GL_FALSE, cam.view.data());
  glUniformMatrix4fv(glGetUniformLocation(program, "projection"), 1, GL_FALSE, cam.projection.data());
}

// Two vertex attributes: float positions and normalised byte colours.
void attributes(unsigned vao, unsigned vbo[2]) {
  glBindVertexArray(vao);
  glBindBuffer(GL_ARRAY_BUFFER, vbo[0]);
  glEnableVertexAttribArray(0);
  glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 0, nullptr);
  glBindBuffer(GL_ARRAY_BUFFER, vbo[1]);
  glEnableVertexAttribArray(1);
  glVertexAttribPointer(1, 3, GL_UNSIGNED_BYTE, GL_TRUE, 0, nullptr);
}


}  // namespace

ViewCamera camera_view(const SceneState& s, int width, int height) {
  const auto& k = s.header().intrinsics();
  // The image is scaled to the output: the intrinsics scale with it.
  const float sx = k.width() > 0 ? float(width) / float(k.width()) : 1.0f;
  const float sy = k.height() > 0 ? float(height) / float(k.height()) : 1.0f;
  const bool known = k.fx() > 0 && k.fy() > 0;
  const float fx = known ? k.fx() * sx : 0.8f * float(width), fy = known ? k.fy() * sy : 0.8f * float(width);
  const float cx = known ? k.cx() * sx : 0.5f * float(width), cy = known ? k.cy() * sy : 0.5f * float(height);
  const float t[3] = {s.camera().translation().x(), s.camera().translation().y(), s.camera().translation().z()};
  return {view_of_pose(rotation(s.camera().rotation()), t),
          projection_from_intrinsics(fx, fy, cx, cy, width, height, 0.05f, 50.0f)};
}

ViewCamera orbit_view(const SceneState& s, float yaw, float pitch, float distance, int width, int height) {
  const auto& b = s.header().scene_bounds();
  const float c[3] = {0.5f * (b.min().x() + b.max().x()), 0.5f * (b.min().y() + b.max().y()),
                      0.5f * (b.min().z() + b.max().z())};
  // The camera's up (minus its y axis) is the scene's up; its forward, turned by yaw and pitch, the view's.
  const auto R = rotation(s.camera().rotation());
  const float up[3] = {-R[1], -R[4], -R[7]}, fwd[3] = {R[2], R[5], R[8]};
  const float side[3] = {up[1] * fwd[2] - up[2] * fwd[1], up[2] * fwd[0] - up[0] * fwd[2], up[0] * fwd[1] - up[1] * fwd[0]};
  float dir[3];
  for (int a = 0; a < 3; ++a)
    dir[a] = std::cos(pitch) * (std::cos(yaw) * fwd[a] + std::sin(yaw) * side[a]) - std::sin(pitch) * up[a];
  // A camera frame (x right, y down, z forward) looking along dir: x = down x z, y = z x x.
  const float z[3] = {dir[0], dir[1], dir[2]}, down[3] = {-up[0], -up[1], -up[2]};
  float x[3] = {down[1] * z[2] - down[2] * z[1], down[2] * z[0] - down[0] * z[2], down[0] * z[1] - down[1] * z[0]};
  const float xn = std::sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2]);
  for (float& v : x) v = xn > 1e-6f ? v / xn : 0.0f;
  if (xn <= 1e-6f) x[0] = 1;  // looking straight up or down
  const float y[3] = {z[1] * x[2] - z[2] * x[1], z[2] * x[0] - z[0] * x[2], z[0] * x[1] - z[1] * x[0]};
  const std::array<float, 9> Rc = {x[0], y[0], z[0], x[1], y[1], z[1], x[2], y[2], z[2]};
  const float t[3] = {c[0] - distance * dir[0], c[1] - distance * dir[1], c[2] - distance * dir[2]};
  const float f = 0.5f * float(height) / std::tan(0.5f * 1.0f);  // 57 degrees vertical
  return {view_of_pose(Rc, t), projection_from_intrinsics(f, f, 0.5f * float(width), 0.5f * float(height), width,
                                                          height, 0.05f, 100.0f)};
}

Renderer::Renderer() {
  mesh_program_ = compile(shaders::kViewMeshVert, shaders::kViewMeshFrag, "view_mesh");
  point_program_ = compile(shaders::kViewPointsVert, shaders::kViewPointsFrag, "view_points");
  glGenVertexArrays(1, &points_vao_);
  glGenBuffers(2, points_vbo_);
  attributes(points_vao_, points_vbo_);
  glBindVertexArray(0);
}

Renderer::~Renderer() {
  for (auto& [k, c] : chunks_) {
    glDeleteVertexArrays(1, &c.vao);
    glDeleteBuffers(2, c.vbo);
    glDeleteBuffers(1, &c.ebo);
  }
  glDeleteVertexArrays(1, &points_vao_);
  glDeleteBuffers(2, points_vbo_);
  glDeleteProgram(mesh_program_);
  glDeleteProgram(point_program_);
}

void Renderer::sync_mesh(const SceneState& s) {
  // Buffers follow the chunks: new or changed ones uploaded, lost ones freed.
  for (auto it = chunks_.begin(); it != chunks_.end();) {
    if (s.mesh().count(it->first)) {
      ++it;
      continue;
    }
    glDeleteVertexArrays(1, &it->second.vao);
    glDeleteBuffers(2, it->second.vbo);
    glDeleteBuffers(1, &it->second.ebo);
    it = chunks_.erase(it);
  }
  for (const auto& [key, chunk] : s.mesh()) {
    ChunkBuffers& b = chunks_[key];
    if (b.vao && b.version == chunk.version) continue;
    if (!b.vao) {
      glGenVertexArrays(1, &b.vao);
      glGenBuffers(2, b.vbo);
      glGenBuffers(1, &b.ebo);
      attributes(b.vao, b.vbo);
    }
    glBindVertexArray(b.vao);
    glBindBuffer(GL_ARRAY_BUFFER, b.vbo[0]);
    glBufferData(GL_ARRAY_BUFFER, GLsizeiptr(chunk.vertices.size() * sizeof(float)), chunk.vertices.data(), GL_STATIC_DRAW);
    glBindBuffer(GL_ARRAY_BUFFER, b.vbo[1]);
    glBufferData(GL_ARRAY_BUFFER, GLsizeiptr(chunk.colors.size()), chunk.colors.data(), GL_STATIC_DRAW);
    glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, b.ebo);
    glBufferData(GL_ELEMENT_ARRAY_BUFFER, GLsizeiptr(chunk.indices.size() * sizeof(uint32_t)), chunk.indices.data(),
                 GL_STATIC_DRAW);
    b.count = int(chunk.indices.size());
    b.version = chunk.version;
  }
  glBindVertexArray(0);
}

void Renderer::draw(const SceneState& s, const ViewCamera& cam, int width, int height) {
  glViewport(0, 0, width, height);
  glClearColor(0.08f, 0.09f, 0.11f, 1.0f);
  glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
  glEnable(GL_DEPTH_TEST);
  sync_mesh(s);
  glUseProgram(mesh_program_);
  set_matrices(mesh_program_, cam);
  for (const auto& [key, b] : chunks_) {
    glBindVertexArray(b.vao);
    glDrawElements(GL_TRIANGLES, b.count, GL_UNSIGNED_INT, nullptr);
  }
  const auto& pos = s.particle_positions();
  if (!pos.empty()) {
    glEnable(GL_PROGRAM_POINT_SIZE);
    glUseProgram(point_program_);
    set_matrices(point_program_, cam);
    const float radius = s.header().particle_radius() > 0 ? s.header().particle_radius() : 0.01f;
    glUniform1f(glGetUniformLocation(point_program_, "radius"), radius);
    glUniform1f(glGetUniformLocation(point_program_, "point_scale"), 0.5f * cam.projection[5] * float(height));
    glBindVertexArray(points_vao_);
    glBindBuffer(GL_ARRAY_BUFFER, points_vbo_[0]);
    glBufferData(GL_ARRAY_BUFFER, GLsizeiptr(pos.size() * sizeof(float)), pos.data(), GL_STREAM_DRAW);
    glBindBuffer(GL_ARRAY_BUFFER, points_vbo_[1]);
    glBufferData(GL_ARRAY_BUFFER, GLsizeiptr(s.particle_colors().size()), s.particle_colors().data(), GL_STREAM_DRAW);
    glDrawArrays(GL_POINTS, 0, GLsizei(pos.size() / 3));
  }
  glBindVertexArray(0);
}

}  // namespace arsim::view
