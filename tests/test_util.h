#pragma once
// Shared helpers of the tests: data location, temporary folders, small images.
#include <string>
#include <vector>

#include "core/math.h"

namespace arsim::test {

// ARSIM_DATA_DIR from the environment, else the build's (its CMake cache entry).
std::string data_dir();
// data_dir()/name if it exists, else "" (ARSIM_REQUIRE_DATASET then skips or fails).
std::string dataset(const std::string& name);
// Whether a missing dataset fails the test instead of skipping it: ARSIM_REQUIRE_DATA
// from the environment (1/0), else the build's setting (on in CI).
bool data_required();

// A fresh empty folder under /tmp, removed with its contents on destruction.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::string& path() const { return path_; }
  std::string file(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

void write_text(const std::string& path, const std::string& text);
std::string read_text(const std::string& path);

// Runs a shell command, returns its exit status and fills output with stdout+stderr.
int run_command(const std::string& command, std::string& output);

}  // namespace arsim::test

// Declares `var` as the dataset's folder; where it is missing, the test skips
// saying so, or fails under ARSIM_REQUIRE_DATA.
#define ARSIM_REQUIRE_DATASET(var, name)                                                                  \
  const std::string var = ::arsim::test::dataset(name);                                                   \
  if (var.empty()) {                                                                                      \
    if (::arsim::test::data_required())                                                                   \
      GTEST_FAIL() << "dataset " << (name) << " not found under " << ::arsim::test::data_dir()            \
                   << " and ARSIM_REQUIRE_DATA is on (set ARSIM_DATA_DIR to the folder of the recordings)"; \
    GTEST_SKIP() << "dataset " << (name) << " not found under " << ::arsim::test::data_dir()              \
                 << " (set ARSIM_DATA_DIR to the folder holding the recordings)";                          \
  }

#include "core/intrinsics.h"
#include "fusion/mesh.h"
#include "fusion/volume.h"
#include "synthetic/render.h"
#include "synthetic/scene.h"

namespace arsim::test {

Intrinsics kinect_intrinsics();

struct RenderedFrame {
  std::vector<float> depth;
  std::vector<Rgb8> color;
};

// Renders a synthetic scene (the room unless given) at a pose; noise off by default.
RenderedFrame render(const Rigid3& cam_to_world, bool noise = false, const synthetic::SceneDesc* scene = nullptr,
                     uint32_t frame = 0, const Intrinsics& k = kinect_intrinsics());

// A depth image of two fronto-parallel walls: left_m on the image's left
// half, right_m on its right.
std::vector<float> two_walls_depth(const Intrinsics& k, float left_m, float right_m);

// A red sphere alone, the volume tests' subject, and the 26 views of it from
// `distance` away: rings of 8 at -45, 0 and 45 degrees elevation, and the poles.
synthetic::SceneDesc sphere_scene(Vec3 center, float radius);
std::vector<Rigid3> views_around(Vec3 center, float distance);

// The world-frame vertices a volume's raycast finds from cam_to_world (NaN
// where it finds none).
std::vector<Vec3> raycast_vertices(const fusion::TsdfVolume& volume, const Intrinsics& k, const Rigid3& cam_to_world);

// What keeps a mesh from being closed and consistently oriented (every edge
// in exactly two triangles, once in each direction): the first such edge, or
// empty for a closed mesh.
std::string open_mesh_edge(const Mesh& mesh);

// Rotation by angle (radians) about a unit axis.
Mat3 rotation(Vec3 axis, float angle);

}  // namespace arsim::test
