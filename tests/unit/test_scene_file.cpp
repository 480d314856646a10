// Scene files: what they describe reaches the solver, and every mistake is
// reported with the field that holds it.
#include <gtest/gtest.h>

#include "config.h"
#include "scene_file.h"
#include "test_util.h"

using namespace arsim;
using nlohmann::json;

namespace {
std::string error_of(const json& j, const std::string& base = ".") {
  try {
    parse_scene(j, base);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "(accepted)";
}
}  // namespace

TEST(SceneFile, TheShippedDeskSceneParses) {
  const SceneSpec s = load_scene_file(std::string(ARSIM_CONFIG_DIR) + "/../scenes/desk_drop.json");
  ASSERT_EQ(s.objects.size(), 4u);
  EXPECT_EQ(s.capacity, 20000);
  for (std::size_t i = 1; i < s.objects.size(); ++i) EXPECT_LE(s.objects[i - 1].appear_s, s.objects[i].appear_s);
  const auto& crate = std::get<solver::RigidDesc>(s.objects[0].desc);
  EXPECT_EQ(crate.name, "crate");
  EXPECT_FLOAT_EQ(crate.material.density, 600.0f);
  EXPECT_EQ(crate.local_points.size(), 125u);  // 10 cm box of 2 cm particles
  const auto& napkin = std::get<solver::ClothDesc>(s.objects[1].desc);
  EXPECT_EQ(napkin.nu, 21);
  EXPECT_FLOAT_EQ(napkin.material.density, 0.2f);
}

TEST(SceneFile, MistakesNameTheirField) {
  EXPECT_EQ(error_of(json::parse(R"({"objects": [{"type": "rigid", "shape": "box", "half_extents": [1, 2]}]})")),
            "objects[0].half_extents: expected [x, y, z]");
  EXPECT_EQ(error_of(json::parse(R"({"objects": [{"type": "rigid", "shape": "box", "half_extents": [0.1, 0.1, 0.1], "colour": 1}]})")),
            "objects[0].colour: unknown key");
  EXPECT_EQ(error_of(json::parse(R"({"objects": [{"type": "rigid", "shape": "cone"}]})")),
            "objects[0].shape: expected box, sphere or mesh, got 'cone'");
  EXPECT_EQ(error_of(json::parse(R"({"materials": {"wood": {"density": -5}}})")),
            "materials.wood.density: must be > 0 (a positive mass)");
  EXPECT_EQ(error_of(json::parse(R"({"objects": [{"type": "rigid", "shape": "sphere", "radius": 0.1, "material": "steel"}]})")),
            "objects[0].material: no material named 'steel'");
  EXPECT_EQ(error_of(json::parse(R"({"objects": [{"type": "cloth", "resolution": [4, 4], "pinned": [[4, 0]]}]})")),
            "objects[0].pinned: [4, 0] is outside the 4 x 4 grid");
  EXPECT_EQ(error_of(json::parse(R"({"solver": {"radius": 0}})")), "solver.radius: must be > 0");
  EXPECT_EQ(error_of(json::parse(R"({"objects": [{"type": "fluid_block", "min": [0, 0, 0], "max": [0, 1, 1]}]})")),
            "objects[0].max: must exceed min on every axis");
  EXPECT_EQ(error_of(json::parse(R"({"objects": [{"type": "smoke"}]})")),
            "objects[0].type: expected rigid, cloth, fluid_block or emitter, got 'smoke'");
  const std::string missing = error_of(json::parse(R"({"objects": [{"type": "rigid", "shape": "mesh", "file": "nope.obj"}]})"));
  EXPECT_NE(missing.find("objects[0].file: ./nope.obj: cannot open"), std::string::npos) << missing;
}

// Sizes a file (or a client's spawn) may state but its solver could not hold
// are refused before anything is allocated (the command fuzzer found the
// block, and a box of millions of particles in a solver of 20,000).
TEST(SceneFile, ObjectsTooLargeForTheSolverAreRefusedUpFront) {
  const std::string block = error_of(json::parse(R"({"objects": [{"type": "fluid_block", "min": [-300, -300, -300], "max": [300, 300, 300]}]})"));
  EXPECT_NE(block.find("objects[0]: fluid block: "), std::string::npos) << block;
  EXPECT_NE(block.find("more than the 200000 the solver holds"), std::string::npos) << block;
  const std::string far = error_of(json::parse(R"({"objects": [{"type": "fluid_block", "min": [1e8, 0, 0], "max": [100001000, 1, 1]}]})"));
  EXPECT_NE(far.find("within 1 km"), std::string::npos) << far;
  const std::string box = error_of(json::parse(R"({"objects": [{"type": "rigid", "shape": "box", "half_extents": [100, 100, 100]}]})"));
  EXPECT_NE(box.find("objects[0]: box.half_extents: "), std::string::npos) << box;
  const std::string ball = error_of(json::parse(R"({"objects": [{"type": "rigid", "shape": "sphere", "radius": 1e6}]})"));
  EXPECT_NE(ball.find("more than the 200000 the solver holds"), std::string::npos) << ball;
  // The file's own capacity is the bound: 5 x 5 x 5 boxes fit 125 and not 124.
  const json small_box = json::parse(R"({"type": "rigid", "shape": "box", "half_extents": [0.05, 0.05, 0.05]})");
  EXPECT_NO_THROW(parse_scene(json{{"solver", {{"capacity", 125}}}, {"objects", {small_box}}}, "."));
  const std::string tight = error_of(json{{"solver", {{"capacity", 124}}}, {"objects", {small_box}}});
  EXPECT_EQ(tight, "objects[0]: box.half_extents: 125 particles at this particle size, more than the 124 the solver holds");
}

TEST(SceneFile, InlineMeshesNeedNoFile) {
  // A closed tetrahedron, 20 cm on a side, sent inline as a spawn command sends it.
  const json tet = json::parse(R"({"type": "rigid", "shape": "mesh",
      "vertices": [0, 0, 0, 0.2, 0, 0, 0, 0.2, 0, 0, 0, 0.2],
      "triangles": [0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3]})");
  const TimedObject t = parse_scene_object(tet, "spawn_rigid", solver::SolverParams{}, "");
  EXPECT_GT(std::get<solver::RigidDesc>(t.desc).local_points.size(), 50u);
  json bad = tet;
  bad["triangles"] = json::array({0, 1, 9});
  try {
    parse_scene_object(bad, "spawn_rigid", solver::SolverParams{}, "");
    FAIL() << "accepted";
  } catch (const ConfigError& e) {
    EXPECT_STREQ(e.what(), "spawn_rigid.triangles: index 9 is not one of the 4 vertices");
  }
  json file = tet;
  file.erase("vertices");
  file.erase("triangles");
  file["file"] = "/etc/passwd";
  try {
    parse_scene_object(file, "spawn_rigid", solver::SolverParams{}, "");
    FAIL() << "accepted";
  } catch (const ConfigError& e) {
    EXPECT_STREQ(e.what(), "spawn_rigid.file: mesh files are not read here; send vertices and triangles");
  }
}

TEST(SceneFile, MeshShapesAreVoxelisedFromObj) {
  test::TempDir tmp;
  // A 10 cm cube (8 vertices, 6 quads fanned into triangles).
  test::write_text(tmp.file("cube.obj"),
                   "v 0 0 0\nv 0.1 0 0\nv 0.1 0.1 0\nv 0 0.1 0\nv 0 0 0.1\nv 0.1 0 0.1\nv 0.1 0.1 0.1\nv 0 0.1 0.1\n"
                   "f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 4 8 7 3\nf 1 5 8 4\nf 2 3 7 6\n");
  const SceneSpec s = parse_scene(
      json::parse(R"({"objects": [{"type": "rigid", "shape": "mesh", "file": "cube.obj", "scale": 2.0}]})"), tmp.path());
  EXPECT_EQ(std::get<solver::RigidDesc>(s.objects[0].desc).local_points.size(), 1000u);  // 20 cm cube: 10^3
  test::write_text(tmp.file("bad.obj"), "v 0 0 0\nf 1 2 3\n");
  EXPECT_NE(error_of(json::parse(R"({"objects": [{"type": "rigid", "shape": "mesh", "file": "bad.obj"}]})"), tmp.path())
                .find("bad.obj:2: face index 2 outside the 1 vertices"),
            std::string::npos);
}
