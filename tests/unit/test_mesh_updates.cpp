// The stream's mesh updates (server/mesh_updates.h): chunks by triangle
// centroid with their own vertices, and of a new mesh only what changed.
#include <gtest/gtest.h>

#include <cstring>
#include <set>

#include "mesh_updates.h"

namespace arsim {
namespace {

// A unit square of two triangles in the z = 0 plane with its corner at (x0, y0).
void add_square(Mesh& m, float x0, float y0) {
  const uint32_t base = uint32_t(m.positions.size());
  for (Vec3 p : {Vec3{x0, y0, 0}, Vec3{x0 + 0.1f, y0, 0}, Vec3{x0 + 0.1f, y0 + 0.1f, 0}, Vec3{x0, y0 + 0.1f, 0}}) {
    m.positions.push_back(p);
    m.colors.push_back(Rgb8{10, 20, 30});
  }
  for (uint32_t i : {0u, 1u, 2u, 0u, 2u, 3u}) m.indices.push_back(base + i);
}

std::set<std::tuple<int, int, int>> keys_of(const v1::MeshUpdate& u, bool empty) {
  std::set<std::tuple<int, int, int>> keys;
  for (const auto& c : u.chunks())
    if (c.indices().empty() == empty) keys.insert({c.x(), c.y(), c.z()});
  return keys;
}

TEST(MeshChunks, EachTriangleGoesToTheChunkOfItsCentroidWithItsOwnVertices) {
  Mesh m;
  add_square(m, 0.1f, 0.1f);   // chunk (0, 0, 0) at 0.5 m
  add_square(m, 1.2f, -0.3f);  // chunk (2, -1, 0)
  const auto chunks = mesh_chunks(m, 0.5f);
  ASSERT_EQ(chunks.size(), 2u);
  for (const auto& [key, c] : chunks) {
    EXPECT_EQ(c.vertices().size(), 4 * 3 * sizeof(float));  // the square's corners once each
    EXPECT_EQ(c.colors().size(), 4 * 3u);
    EXPECT_EQ(c.indices().size(), 6 * sizeof(uint32_t));
    uint32_t first[3];
    std::memcpy(first, c.indices().data(), sizeof first);
    EXPECT_EQ(first[0], 0u);  // indices into the chunk's own vertices
    EXPECT_EQ(first[2], 2u);
  }
  EXPECT_EQ(chunks.count({0, 0, 0}), 1u);
  EXPECT_EQ(chunks.count({2, -1, 0}), 1u);
}

TEST(MeshUpdater, SendsWhatChangedAndAnEmptyChunkForWhatLostItsSurface) {
  MeshUpdater updater(0.5f);
  Mesh first;
  add_square(first, 0.1f, 0.1f);
  add_square(first, 1.2f, 0.1f);
  add_square(first, 2.2f, 0.1f);
  updater.submit(first, 1.0);
  const auto u1 = updater.wait();
  ASSERT_TRUE(u1);
  EXPECT_EQ(keys_of(*u1, false), (std::set<std::tuple<int, int, int>>{{0, 0, 0}, {2, 0, 0}, {4, 0, 0}}));
  EXPECT_DOUBLE_EQ(u1->source_time(), 1.0);
  EXPECT_FLOAT_EQ(u1->chunk_size(), 0.5f);
  EXPECT_FALSE(updater.busy());
  EXPECT_FALSE(updater.take()) << "an update is taken once";

  updater.submit(first, 2.0);
  EXPECT_FALSE(updater.wait()) << "the same mesh again changes nothing";

  Mesh second;
  add_square(second, 0.1f, 0.1f);   // as before
  add_square(second, 1.25f, 0.1f);  // moved within its chunk
  updater.submit(second, 3.0);      // and the third square is gone
  const auto u3 = updater.wait();
  ASSERT_TRUE(u3);
  EXPECT_EQ(keys_of(*u3, false), (std::set<std::tuple<int, int, int>>{{2, 0, 0}}));
  EXPECT_EQ(keys_of(*u3, true), (std::set<std::tuple<int, int, int>>{{4, 0, 0}}));
  EXPECT_EQ(updater.times().summary("stream.mesh_update").count, 3u);
}

}  // namespace
}  // namespace arsim
