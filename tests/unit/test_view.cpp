// The viewer's model of the scene: the mesh as the sum of its chunk updates,
// the particles of the latest frame.
#include <gtest/gtest.h>

#include <cstring>

#include "view/scene_state.h"
#include "wire/particle_codec.h"

using namespace arsim;

namespace {

v1::MeshChunk triangle_chunk(int x, float z) {
  v1::MeshChunk c;
  c.set_x(x);
  const float v[9] = {0, 0, z, 1, 0, z, 0, 1, z};
  const uint32_t i[3] = {0, 1, 2};
  c.set_vertices(std::string(reinterpret_cast<const char*>(v), sizeof v));
  c.set_colors(std::string(9, char(100)));
  c.set_indices(std::string(reinterpret_cast<const char*>(i), sizeof i));
  return c;
}

}  // namespace

TEST(SceneState, FoldsMeshUpdatesChunkByChunk) {
  view::SceneState s;
  v1::MeshUpdate a;
  *a.add_chunks() = triangle_chunk(0, 1.0f);
  *a.add_chunks() = triangle_chunk(1, 1.0f);
  s.apply(a);
  EXPECT_EQ(s.mesh().size(), 2u);
  EXPECT_EQ(s.mesh_triangles(), 2u);
  const uint64_t v0 = s.mesh().at({0, 0, 0}).version;
  v1::MeshUpdate b;
  *b.add_chunks() = triangle_chunk(0, 2.0f);  // changed
  b.add_chunks()->set_x(1);                   // lost its surface
  s.apply(b);
  ASSERT_EQ(s.mesh().size(), 1u);
  EXPECT_GT(s.mesh().at({0, 0, 0}).version, v0);
  EXPECT_FLOAT_EQ(s.mesh().at({0, 0, 0}).vertices[2], 2.0f);
  v1::MeshUpdate bad;
  auto c = triangle_chunk(3, 1.0f);
  const uint32_t i[3] = {0, 1, 7};
  c.set_indices(std::string(reinterpret_cast<const char*>(i), sizeof i));
  *bad.add_chunks() = c;
  EXPECT_THROW(s.apply(bad), std::invalid_argument);
  c.set_vertices(std::string(10, 'x'));
  *bad.mutable_chunks(0) = c;
  EXPECT_THROW(s.apply(bad), std::invalid_argument);
}

TEST(SceneState, KeepsTheLatestFramesLiveParticlesInTheirKindsColours) {
  view::SceneState s;
  v1::Frame f;
  f.set_sequence(7);
  const std::vector<float> xyz = {0, 0, 1, 0.1f, 0, 1, 0.2f, 0, 1, 5, 5, 5};
  wire::Box room;
  for (int a = 0; a < 3; ++a) room.min[a] = -2, room.max[a] = 2;
  auto* p = f.mutable_particles();
  wire::RunBuilder runs;
  runs.add(0, v1::OBJECT_KIND_FLUID, false);
  runs.add(0, v1::OBJECT_KIND_FLUID, false);
  runs.add(1, v1::OBJECT_KIND_RIGID, false);
  runs.add(1, v1::OBJECT_KIND_RIGID, true);
  runs.finish(*p);
  const uint8_t retired[4] = {0, 0, 0, 1};
  wire::encode_positions(xyz.data(), 4, retired, v1::PARTICLE_ENCODING_FLOAT32, room, *p);
  f.mutable_camera()->mutable_translation()->set_z(-1);
  s.apply(f);
  EXPECT_EQ(s.frame_sequence(), 7u);
  ASSERT_EQ(s.particle_positions().size(), 9u);  // the retired one is not drawn
  EXPECT_FLOAT_EQ(s.particle_positions()[6], 0.2f);
  const auto fluid = view::SceneState::kind_color(v1::OBJECT_KIND_FLUID);
  const auto rigid = view::SceneState::kind_color(v1::OBJECT_KIND_RIGID);
  EXPECT_EQ(s.particle_colors()[0], fluid[0]);
  EXPECT_EQ(s.particle_colors()[6], rigid[0]);
  EXPECT_FLOAT_EQ(s.camera().translation().z(), -1);
  p->set_count(5);  // disagrees with the positions: refused, state kept
  EXPECT_THROW(s.apply(f), std::invalid_argument);
}
