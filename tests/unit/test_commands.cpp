// Commands from clients carried out on a running simulation, as the server
// does between frames: a long session of spawns and removes keeps serving in
// a fixed capacity, with the registry and the particle state describing the
// objects present and nothing else.
#include <gtest/gtest.h>

#include <deque>
#include <fstream>
#include <set>
#include <unistd.h>

#include <google/protobuf/util/json_util.h>

#include "commands.h"
#include "config_error.h"
#include "scene_file.h"
#include "core/image.h"
#include "fusion/volume.h"
#include "test_util.h"

using namespace arsim;

namespace {

// A fused wall 1 m in front of a camera at the origin (z = 1); gravity
// points at it, so it is the floor the objects land on.
std::unique_ptr<fusion::TsdfVolume> fused_floor() {
  fusion::VolumeConfig c;
  c.dims = Int3{128, 128, 128};
  c.voxel_size_m = 0.01f;
  c.origin = Vec3{-0.64f, -0.64f, 0.0f};
  c.integration.truncation_m = 0.04f;
  auto vol = fusion::make_volume(c);
  const Intrinsics k = test::kinect_intrinsics();
  DeviceImage<float> depth(k.width, k.height);
  depth.buffer().upload(std::vector<float>(std::size_t(k.width) * k.height, 1.0f));
  for (int i = 0; i < 3; ++i) vol->integrate(depth.view(), ImageView<const Rgb8>{}, k, rigid_identity());
  return vol;
}

long resident_kib() {
  std::ifstream statm("/proc/self/statm");
  long pages_total = 0, pages_resident = 0;
  statm >> pages_total >> pages_resident;
  return pages_resident * (sysconf(_SC_PAGESIZE) / 1024);
}

template <class T>
void add3(T* repeated, float a, float b, float c) {
  repeated->Add(a), repeated->Add(b), repeated->Add(c);
}

// The i-th spawn of the session: boxes, cloths, fluid blocks and emitters in
// turn, each over the floor at a place of its own.
v1::Command spawn(int i) {
  v1::Command c;
  c.set_request_id(uint64_t(i));
  const float x = -0.4f + 0.1f * float(i % 9), y = -0.4f + 0.1f * float((i / 9) % 9);
  switch (i % 4) {
    case 0: {
      auto* r = c.mutable_spawn_rigid();
      r->set_shape("box");
      add3(r->mutable_half_extents(), 0.04f, 0.03f, 0.03f);
      add3(r->mutable_position(), x, y, 0.8f);
      break;
    }
    case 1: {
      auto* s = c.mutable_spawn_cloth();
      add3(s->mutable_origin(), x - 0.1f, y - 0.1f, 0.7f);
      add3(s->mutable_edge_u(), 0.2f, 0, 0);
      add3(s->mutable_edge_v(), 0, 0.2f, 0);
      s->add_resolution(16), s->add_resolution(16);
      s->add_pinned(0), s->add_pinned(0);
      break;
    }
    case 2: {
      auto* f = c.mutable_spawn_fluid_block();
      add3(f->mutable_min(), x - 0.04f, y - 0.04f, 0.75f);
      add3(f->mutable_max(), x + 0.04f, y + 0.04f, 0.83f);
      break;
    }
    default: {
      auto* e = c.mutable_spawn_emitter();
      add3(e->mutable_position(), x, y, 0.7f);
      e->set_max_particles(300);
      break;
    }
  }
  return c;
}

v1::Command remove(uint32_t id) {
  v1::Command c;
  c.mutable_remove()->set_object_id(id);
  return c;
}

}  // namespace

TEST(Commands, TenThousandSpawnRemoveCyclesKeepServingInAFixedCapacity) {
  SceneSpec spec;
  spec.capacity = 20000;
  spec.params.gravity = Vec3{0, 0, 9.81f};
  spec.params.substeps = 2;
  spec.params.iterations = 1;
  SimRunner sim(spec, "");
  const auto floor = fused_floor();
  CommandExecutor exec(sim, floor->bounds());
  // Twelve objects present at a time, about 4,000 particles: without the
  // slots of removed objects coming back, the capacity is gone within 60
  // cycles.
  constexpr int kCycles = 10000, kPresent = 12, kStepEvery = 16;
  std::deque<uint32_t> present;
  double t = 0.0;
  long rss_after_warmup = 0;
  int steps = 0;
  for (int i = 0; i < kCycles; ++i) {
    const v1::Reply spawned = exec.execute(spawn(i), rigid_identity());
    ASSERT_TRUE(spawned.ok()) << "cycle " << i << ": " << spawned.error().field() << ": " << spawned.error().message();
    present.push_back(spawned.object_id());
    if (int(present.size()) > kPresent) {
      const v1::Reply removed = exec.execute(remove(present.front()), rigid_identity());
      ASSERT_TRUE(removed.ok()) << "cycle " << i << ": " << removed.error().message();
      present.pop_front();
    }
    if (i % kStepEvery == 0) {
      sim.advance(t, *floor);
      t += 1.0 / 30.0;
      ++steps;
    }
    if (i == 1000) rss_after_warmup = resident_kib();
    if (i % 997 != 0 && i != kCycles - 1) continue;

    // What the stream reports: the registry lists exactly the objects present,
    // their particles are all the solver holds, and every particle belongs to one.
    const v1::ObjectRegistry reg = object_registry(sim, 0);
    ASSERT_EQ(reg.objects_size(), int(present.size())) << "cycle " << i;
    std::set<uint32_t> listed;
    long long particles = 0;
    for (const auto& o : reg.objects()) {
      listed.insert(o.id());
      particles += o.particles();
      EXPECT_FALSE(o.removed());
    }
    EXPECT_EQ(listed, std::set<uint32_t>(present.begin(), present.end())) << "cycle " << i;
    const solver::ParticleSolver& s = sim.solver();
    EXPECT_EQ(particles, s.particle_count()) << "cycle " << i;
    EXPECT_LE(s.particle_count(), spec.capacity);
    std::vector<Vec3> positions;
    std::vector<uint32_t> phases;
    s.positions_and_phases(positions, phases);
    std::map<uint32_t, int> per_object;
    for (uint32_t ph : phases) ++per_object[solver::phase_object(ph)];
    for (const auto& o : reg.objects()) EXPECT_EQ(per_object[o.id()], int(o.particles())) << "object " << o.id();
    for (const auto& [first, count] : s.objects()[present.back()].ranges)
      for (int k = first; k < first + count; ++k) EXPECT_EQ(solver::phase_object(phases[std::size_t(k)]), present.back());
  }
  EXPECT_EQ(steps, kCycles / kStepEvery);
  // Flat memory: what grows with the number of objects ever made is the
  // table of ids (a name and a few numbers, a few hundred bytes an object at
  // most with the vector's spare room): 9,000 more objects stay under 4 MiB.
  const long growth_kib = resident_kib() - rss_after_warmup;
  EXPECT_LT(growth_kib, 4 * 1024) << "resident memory grew by " << growth_kib << " KiB over 9,000 cycles";
}

// One set of rules, two front ends: each refusal a scene file's object gets,
// a spawn command of the same fields gets with the same field path (the
// command's action in place of objects[0]) and the same message. The wire
// message is written here as protobuf's JSON form of it; the server decodes
// the binary message straight into the rules (fields.h).
TEST(Commands, ASpawnIsRefusedAsTheSameObjectInAFileIs) {
  struct Case {
    const char* type;          // the file's "type", and which spawn
    nlohmann::json file;       // the object's fields as a scene file gives them
    const char* wire;          // the same on the wire (protobuf's JSON form)
    const char* field;         // the field both name, after the object
  };
  const std::vector<Case> cases = {
      {"rigid", {{"position", {0, 0, 0.8}}}, R"({"position": [0, 0, 0.8]})", ".shape"},
      {"rigid", {{"shape", "cone"}}, R"({"shape": "cone"})", ".shape"},
      {"rigid", {{"shape", "box"}}, R"({"shape": "box"})", ".half_extents"},
      {"rigid", {{"shape", "box"}, {"half_extents", {0.1, 0.1}}}, R"({"shape": "box", "half_extents": [0.1, 0.1]})",
       ".half_extents"},
      {"rigid", {{"shape", "sphere"}}, R"({"shape": "sphere"})", ".radius"},
      {"rigid", {{"shape", "mesh"}, {"scale", -1}}, R"({"shape": "mesh", "scale": -1})", ".scale"},
      {"rigid", {{"shape", "mesh"}}, R"({"shape": "mesh"})", ".file"},
      {"rigid", {{"shape", "mesh"}, {"vertices", {0, 0, 0, 1}}, {"triangles", {0, 1, 2}}},
       R"({"shape": "mesh", "vertices": [0, 0, 0, 1], "triangles": [0, 1, 2]})", ".vertices"},
      {"rigid", {{"shape", "mesh"}, {"vertices", {0, 0, 0, 0.1, 0, 0, 0, 0.1, 0}}, {"triangles", {0, 1, 9}}},
       R"({"shape": "mesh", "vertices": [0, 0, 0, 0.1, 0, 0, 0, 0.1, 0], "triangles": [0, 1, 9]})", ".triangles"},
      {"rigid", {{"shape", "box"}, {"half_extents", {0.1, 0.1, 0.1}}, {"position", {0, 0}}},
       R"({"shape": "box", "half_extents": [0.1, 0.1, 0.1], "position": [0, 0]})", ".position"},
      {"rigid", {{"shape", "box"}, {"half_extents", {0.1, 0.1, 0.1}}, {"material", {{"density", -1}}}},
       R"({"shape": "box", "half_extents": [0.1, 0.1, 0.1], "material": {"density": -1}})", ".material.density"},
      {"cloth", {{"resolution", {8}}}, R"({"resolution": [8]})", ".resolution"},
      {"cloth", {{"resolution", {8, 8}}, {"pinned", {{8, 0}}}}, R"({"resolution": [8, 8], "pinned": [8, 0]})",
       ".pinned"},
      {"cloth", {{"edge_u", {0.2, 0}}}, R"({"edge_u": [0.2, 0]})", ".edge_u"},
      {"fluid_block", {{"min", {0, 0, 0.7}}}, R"({"min": [0, 0, 0.7]})", ""},
      {"fluid_block", {{"min", {0, 0, 0.7}}, {"max", {0.1, 0.1, 0.6}}}, R"({"min": [0, 0, 0.7], "max": [0.1, 0.1, 0.6]})",
       ".max"},
      {"fluid_block", {{"min", {0, 0, 0.7}}, {"max", {0.001, 0.001, 0.701}}},
       R"({"min": [0, 0, 0.7], "max": [0.001, 0.001, 0.701]})", ""},
      {"emitter", {{"direction", {0, 1}}}, R"({"direction": [0, 1]})", ".direction"},
      // More particles than the solver holds (200,000): refused before they are made.
      {"rigid", {{"shape", "box"}, {"half_extents", {3, 3, 3}}}, R"({"shape": "box", "half_extents": [3, 3, 3]})", ""},
      {"rigid", {{"shape", "sphere"}, {"radius", 3}}, R"({"shape": "sphere", "radius": 3})", ""},
      {"fluid_block", {{"min", {-1, -1, 0}}, {"max", {1, 1, 2}}}, R"({"min": [-1, -1, 0], "max": [1, 1, 2]})", ""},
  };
  auto floor = fused_floor();
  SimRunner sim(SceneSpec{}, "");
  CommandExecutor exec(sim, floor->bounds());
  for (const Case& c : cases) {
    nlohmann::json object = c.file;
    object["type"] = c.type;
    std::string file_field, file_message;
    try {
      parse_scene(nlohmann::json{{"objects", {object}}}, ".");
      ADD_FAILURE() << object.dump() << ": the file's object was not refused";
      continue;
    } catch (const ConfigError& e) {
      file_field = e.field(), file_message = e.message();
    }
    EXPECT_EQ(file_field, std::string("objects[0]") + c.field) << object.dump() << ": " << file_message;

    v1::Command command;
    const std::string action = std::string("spawn_") + c.type;
    const auto* spawn = command.GetDescriptor()->FindFieldByName(action);
    ASSERT_NE(spawn, nullptr) << action;
    google::protobuf::Message* message = command.GetReflection()->MutableMessage(&command, spawn);
    ASSERT_TRUE(google::protobuf::util::JsonStringToMessage(c.wire, message).ok()) << c.wire;
    const v1::Reply reply = exec.execute(command, rigid_identity());
    EXPECT_FALSE(reply.ok()) << action << " " << c.wire;
    EXPECT_EQ(reply.error().field(), action + c.field) << c.wire;
    EXPECT_EQ(reply.error().message(), file_message) << c.wire;
  }
  EXPECT_EQ(sim.spawned(), 0);
}
