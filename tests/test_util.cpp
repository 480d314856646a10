#include "test_util.h"

#include <sys/stat.h>
#include <sys/wait.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>

namespace arsim::test {

std::string data_dir() {
  const char* env = std::getenv("ARSIM_DATA_DIR");
  return env && *env ? env : ARSIM_DATA_DIR;
}

bool data_required() {
  const char* env = std::getenv("ARSIM_REQUIRE_DATA");
  if (env && *env) return std::string(env) != "0" && std::string(env) != "OFF" && std::string(env) != "off";
  return ARSIM_REQUIRE_DATA_DEFAULT;
}

std::string dataset(const std::string& name) {
  const std::string p = data_dir() + "/" + name;
  struct stat st {};
  return ::stat(p.c_str(), &st) == 0 && S_ISDIR(st.st_mode) ? p : "";
}

TempDir::TempDir() {
  char tmpl[] = "/tmp/arsim-test-XXXXXX";
  if (!::mkdtemp(tmpl)) throw std::runtime_error("mkdtemp failed");
  path_ = tmpl;
}

TempDir::~TempDir() {
  std::error_code ec;
  std::filesystem::remove_all(path_, ec);
}

void write_text(const std::string& path, const std::string& text) {
  std::ofstream f(path, std::ios::binary);
  f << text;
}

std::string read_text(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

int run_command(const std::string& command, std::string& output) {
  output.clear();
  FILE* p = ::popen((command + " 2>&1").c_str(), "r");
  if (!p) return -1;
  char buf[4096];
  std::size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) output.append(buf, n);
  const int status = ::pclose(p);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

}  // namespace arsim::test

#include "core/image.h"
#include "synthetic/room.h"

namespace arsim::test {

Intrinsics kinect_intrinsics() { return Intrinsics{525.0f, 525.0f, 319.5f, 239.5f, 640, 480}; }

std::vector<float> two_walls_depth(const Intrinsics& k, float left_m, float right_m) {
  std::vector<float> depth(std::size_t(k.width) * std::size_t(k.height));
  for (int v = 0; v < k.height; ++v)
    for (int u = 0; u < k.width; ++u) depth[std::size_t(v) * std::size_t(k.width) + std::size_t(u)] = u < k.width / 2 ? left_m : right_m;
  return depth;
}

RenderedFrame render(const Rigid3& T, bool noise, const synthetic::SceneDesc* scene, uint32_t frame,
                     const Intrinsics& k) {
  DeviceImage<float> clean(k.width, k.height), depth(k.width, k.height);
  DeviceImage<Vec3> normals(k.width, k.height);
  DeviceImage<Rgb8> color(k.width, k.height);
  synthetic::KinectNoise n;
  n.enabled = noise;
  synthetic::render_kinect_frame(scene ? *scene : synthetic::room_scene().scene, k, T, n, 1, frame,
                                 {clean.view(), normals.view(), depth.view(), color.view()});
  return {depth.buffer().download(), color.buffer().download()};
}

synthetic::SceneDesc sphere_scene(Vec3 center, float radius) {
  synthetic::SceneBuilder b;
  const int m = b.material({0.8f, 0.1f, 0.1f});
  b.begin_group();
  b.add(synthetic::Shape::Sphere, center, {radius, 0, 0}, m);
  b.end_group(true);
  return b.scene();
}

std::vector<Rigid3> views_around(Vec3 center, float distance) {
  std::vector<Vec3> eyes = {{0, 1, 0.01f}, {0, -1, 0.01f}};
  for (float el : {-0.785f, 0.0f, 0.785f})
    for (int i = 0; i < 8; ++i) {
      const float az = i * 0.785f;
      eyes.push_back(Vec3{std::cos(el) * std::cos(az), std::sin(el), std::cos(el) * std::sin(az)});
    }
  std::vector<Rigid3> poses;
  for (const Vec3& e : eyes) poses.push_back(synthetic::look_at(center + e * distance, center));
  return poses;
}

std::vector<Vec3> raycast_vertices(const fusion::TsdfVolume& volume, const Intrinsics& k, const Rigid3& T) {
  DeviceImage<Vec3> vertices(k.width, k.height), normals(k.width, k.height);
  volume.raycast(k, T, vertices.view(), normals.view(), ImageView<Rgb8>{});
  return vertices.buffer().download();
}

std::string open_mesh_edge(const Mesh& m) {
  std::map<std::pair<uint32_t, uint32_t>, int> directed;
  for (std::size_t t = 0; t < m.triangle_count(); ++t)
    for (int e = 0; e < 3; ++e) ++directed[{m.indices[3 * t + e], m.indices[3 * t + (e + 1) % 3]}];
  for (const auto& [edge, count] : directed) {
    const std::string name = std::to_string(edge.first) + "-" + std::to_string(edge.second);
    if (count != 1) return "edge " + name + " used twice in one direction";
    if (!directed.count({edge.second, edge.first})) return "boundary edge " + name;
  }
  return "";
}

Mat3 rotation(Vec3 a, float angle) {
  a = normalized(a);
  const float c = std::cos(angle), s = std::sin(angle), t = 1 - c;
  return Mat3{{t * a.x * a.x + c, t * a.x * a.y - s * a.z, t * a.x * a.z + s * a.y,
               t * a.x * a.y + s * a.z, t * a.y * a.y + c, t * a.y * a.z - s * a.x,
               t * a.x * a.z - s * a.y, t * a.y * a.z + s * a.x, t * a.z * a.z + c}};
}

}  // namespace arsim::test
