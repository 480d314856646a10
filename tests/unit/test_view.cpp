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

namespace {

// The registry of a box with a surface (object 0), a fluid (1) and a cloth (2).
v1::ObjectRegistry registry(bool box_surface) {
  v1::ObjectRegistry r;
  auto* box = r.add_objects();
  box->set_id(0);
  box->set_kind(v1::OBJECT_KIND_RIGID);
  if (box_surface) {
    const float v[9] = {0, 0, 0, 0.1f, 0, 0, 0, 0.1f, 0};
    const uint32_t t[3] = {0, 1, 2};
    box->mutable_surface()->set_vertices(v, sizeof v);
    box->mutable_surface()->set_triangles(t, sizeof t);
  }
  r.add_objects()->set_id(1);
  r.mutable_objects(1)->set_kind(v1::OBJECT_KIND_FLUID);
  r.add_objects()->set_id(2);
  r.mutable_objects(2)->set_kind(v1::OBJECT_KIND_CLOTH);
  return r;
}

// 2 rigid particles, 3 fluid, a 2 x 2 cloth; the box moved to x = 0.5.
v1::Frame objects_frame(uint64_t seq) {
  v1::Frame f;
  f.set_sequence(seq);
  std::vector<float> xyz;
  for (int i = 0; i < 9; ++i) xyz.insert(xyz.end(), {0.01f * float(i), 0, 1});
  wire::Box room;
  for (int a = 0; a < 3; ++a) room.min[a] = -2, room.max[a] = 2;
  auto* p = f.mutable_particles();
  wire::RunBuilder runs;
  for (int i = 0; i < 2; ++i) runs.add(0, v1::OBJECT_KIND_RIGID, false);
  for (int i = 0; i < 3; ++i) runs.add(1, v1::OBJECT_KIND_FLUID, false);
  for (int i = 0; i < 4; ++i) runs.add(2, v1::OBJECT_KIND_CLOTH, false);
  runs.finish(*p);
  const std::vector<uint8_t> retired(9, 0);
  wire::encode_positions(xyz.data(), 9, retired.data(), v1::PARTICLE_ENCODING_FLOAT32, room, *p);
  auto* t = f.add_rigids();
  t->set_object_id(0);
  t->mutable_pose()->mutable_rotation()->set_w(1);
  t->mutable_pose()->mutable_translation()->set_x(0.5f);
  auto* c = f.add_cloths();
  c->set_object_id(2);
  c->set_first_particle(5);
  c->set_nu(2);
  c->set_nv(2);
  return f;
}

}  // namespace

TEST(SceneState, RigidBodiesWithSurfacesBecomeMeshesClothSheetsAndFluidFluid) {
  view::SceneState s;
  s.apply(registry(true));
  ASSERT_EQ(s.surfaces().size(), 1u);
  const uint64_t version = s.surfaces().at(0).version;
  s.apply(objects_frame(1));
  ASSERT_EQ(s.rigids().size(), 1u);
  EXPECT_FLOAT_EQ(s.rigids()[0].model[12], 0.5f);  // placed by its transform
  EXPECT_EQ(s.fluid_positions().size(), 9u);
  ASSERT_EQ(s.cloths().size(), 1u);
  EXPECT_EQ(s.cloths()[0].first, 5u);
  EXPECT_FLOAT_EQ(s.frame_positions()[3 * 5], 0.05f);
  EXPECT_TRUE(s.loose_positions().empty()) << "meshed particles drawn loose too";
  EXPECT_EQ(s.particle_positions().size(), 27u);  // the debug view still has every particle
  s.apply(registry(true));
  EXPECT_EQ(s.surfaces().at(0).version, version) << "an unchanged surface was replaced";

  // Without a surface the box's particles are drawn as they are.
  s.apply(registry(false));
  s.apply(objects_frame(2));
  EXPECT_TRUE(s.rigids().empty());
  EXPECT_EQ(s.loose_positions().size(), 6u);
}

TEST(SceneState, RefusesSurfacesAndClothGridsThatDoNotFit) {
  view::SceneState s;
  auto bad = registry(true);
  const uint32_t t[3] = {0, 1, 9};
  bad.mutable_objects(0)->mutable_surface()->set_triangles(t, sizeof t);
  EXPECT_THROW(s.apply(bad), std::invalid_argument);
  s.apply(objects_frame(3));
  auto f = objects_frame(4);
  f.mutable_cloths(0)->set_first_particle(7);  // 7 + 4 > 9 particles
  EXPECT_THROW(s.apply(f), std::invalid_argument);
  EXPECT_EQ(s.frame_sequence(), 3u);  // the last good frame stays
  EXPECT_EQ(s.cloths().size(), 1u);
}
