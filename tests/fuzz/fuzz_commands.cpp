// libFuzzer target for the command path: any bytes a client may send are
// decoded as an arsim.v1.Command and carried out on a small simulation, as
// the server does between frames. Nothing may crash, hang or run out of
// memory; a refusal is a reply, not an exception.
//
// Build (clang; the whole project instrumented):
//   cmake -S . -B build-fuzz -G Ninja -DARSIM_CUDA=OFF -DARSIM_FUZZ=ON \
//     -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_BUILD_TYPE=RelWithDebInfo
//   cmake --build build-fuzz --target fuzz_commands
// Run: build-fuzz/bin/fuzz_commands -max_len=4096 -max_total_time=60 CORPUS_DIR
// ARSIM_FUZZ_WRITE_SEEDS=DIR writes one valid command of each kind as seeds and exits.
#include <cstdlib>
#include <fstream>

#include "commands.h"
#include "fuzz_seeds.h"

namespace {

arsim::SimRunner& runner() {
  static arsim::SimRunner* sim = [] {
    arsim::SceneSpec spec;
    spec.capacity = 20000;
    return new arsim::SimRunner(spec, "");
  }();
  return *sim;
}

void write_seeds(const std::string& dir) {
  std::vector<arsim::v1::Command> seeds(7);
  auto* r = seeds[0].mutable_spawn_rigid();
  r->set_shape("box");
  for (float v : {0.05f, 0.05f, 0.05f}) r->add_half_extents(v);
  for (float v : {0.0f, 0.0f, 0.5f}) r->add_position(v);
  auto* c = seeds[1].mutable_spawn_cloth();
  for (int v : {10, 10}) c->add_resolution(v);
  for (int v : {0, 0, 9, 0}) c->add_pinned(v);
  auto* f = seeds[2].mutable_spawn_fluid_block();
  for (float v : {-0.1f, -0.1f, 0.3f}) f->add_min(v);
  for (float v : {0.1f, 0.1f, 0.5f}) f->add_max(v);
  seeds[3].mutable_spawn_emitter()->set_max_particles(100);
  seeds[4].mutable_remove()->set_object_id(0);
  seeds[5].mutable_set_solver_params()->set_substeps(3);
  seeds[6].mutable_reset();
  for (std::size_t i = 0; i < seeds.size(); ++i)
    std::ofstream(dir + "/seed" + std::to_string(i), std::ios::binary) << seeds[i].SerializeAsString();
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  arsim::fuzz::write_seeds_if_asked(write_seeds);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  arsim::v1::Command command;
  if (!command.ParseFromArray(data, int(size))) return 0;
  arsim::SimRunner& sim = runner();
  const arsim::fusion::Box room{{-1, -1, 0}, {1, 1, 2}};
  arsim::CommandExecutor executor(sim, room);
  (void)executor.execute(command, arsim::rigid_identity());
  // Spawns pile up across inputs: start over before the solver fills.
  if (sim.solver().particle_count() > 15000) sim.reset();
  return 0;
}
