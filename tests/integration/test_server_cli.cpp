// arsim-server as a user runs it: exit codes, messages and output files.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "cli_util.h"
#include "io/ply.h"
#include "io/trajectory.h"
#include "test_util.h"

using namespace arsim;

namespace {
int server(const std::string& args, std::string& out) {
  return test::run_command(std::string(ARSIM_SERVER_BINARY) + " " + args, out);
}
bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }
}  // namespace

TEST(ServerCli, RunsTheSyntheticRoomAndWritesEveryOutput) {
  test::TempDir tmp;
  std::string out;
  const int rc = server("--no-stream --quiet --source synthetic:room --frames 8 --volume-dims 128 --voxel-size 0.02"
                        " --trajectory " + tmp.file("t.txt") + " --groundtruth " + tmp.file("gt.txt") +
                        " --mesh " + tmp.file("m.ply") + " --stats " + tmp.file("s.json"),
                        out);
  ASSERT_EQ(rc, 0) << out;
  EXPECT_TRUE(contains(out, "effective configuration")) << out;
  EXPECT_TRUE(contains(out, "median ms")) << out;  // the timing table
  EXPECT_EQ(io::read_tum_trajectory(tmp.file("t.txt")).size(), 8u);
  EXPECT_EQ(io::read_tum_trajectory(tmp.file("gt.txt")).size(), 300u);
  EXPECT_GT(io::read_ply(tmp.file("m.ply")).triangle_count(), 1000u);
  const auto stats = nlohmann::json::parse(test::read_text(tmp.file("s.json")));
  EXPECT_EQ(stats["frames"]["processed"], 8);
  EXPECT_EQ(stats["frames"]["tracked"], 8);
  EXPECT_EQ(stats["frames"]["skipped"], 0);
  for (const char* stage : {"source", "preprocess", "track", "integrate", "raycast"}) {
    ASSERT_TRUE(stats["stages"].contains(stage)) << stage;
    EXPECT_GT(stats["stages"][stage]["median_ms"].get<double>(), 0.0) << stage;
    EXPECT_GE(stats["stages"][stage]["p95_ms"].get<double>(), stats["stages"][stage]["median_ms"].get<double>());
  }
  EXPECT_LT(stats["ate"]["rmse_m"].get<double>(), 0.01);
  EXPECT_TRUE(stats.contains("surface_error"));
  // Every frame's latency from its capture to its last stage, at least the
  // time its fusion stages took, and the percentiles in order.
  const auto& latency = stats["latency"]["frame"];
  EXPECT_EQ(latency["count"], 8);
  double fusion_ms = 0;
  for (const char* stage : {"preprocess", "track", "integrate", "raycast"})
    fusion_ms += stats["stages"][stage]["median_ms"].get<double>();
  EXPECT_GE(latency["median_ms"].get<double>(), 0.8 * fusion_ms);
  EXPECT_GE(latency["p99_ms"].get<double>(), latency["p95_ms"].get<double>());
  EXPECT_GE(latency["p95_ms"].get<double>(), latency["median_ms"].get<double>());
  EXPECT_GT(stats["processed_fps"].get<double>(), 0.0);
}

// A recording read as fast as the pipeline goes drops nothing; replayed at
// its recorded pace (--realtime) it takes its length in time, and each of its
// frames is processed or counted as dropped by the capture.
TEST(ServerCli, ARecordingDropsNothingAndARealtimeReplayCountsWhatItDrops) {
  test::TempDir tmp;
  test::write_text(tmp.file("c.json"), R"({"synthetic": {"frames": 20}})");
  const std::string common = "--no-stream --quiet --source synthetic:room --volume-dims 128 --voxel-size 0.02 --config " +
                             tmp.file("c.json") + " --stats ";
  std::string out;
  ASSERT_EQ(server(common + tmp.file("read.json"), out), 0) << out;
  const auto read = nlohmann::json::parse(test::read_text(tmp.file("read.json")));
  EXPECT_EQ(read["frames"]["read"], 20);
  EXPECT_EQ(read["frames"]["processed"], 20);
  EXPECT_EQ(read["frames"]["dropped_by_capture"], 0);
  ASSERT_EQ(server(common + tmp.file("paced.json") + " --realtime", out), 0) << out;
  EXPECT_TRUE(contains(out, "at its recorded pace")) << out;
  const auto paced = nlohmann::json::parse(test::read_text(tmp.file("paced.json")));
  EXPECT_EQ(paced["frames"]["read"].get<int>() + paced["frames"]["dropped_by_capture"].get<int>(), 20);
  EXPECT_GE(paced["wall_seconds"].get<double>(), 19 / 30.0);
}

// A run with no end (a looping recording with no frame limit, as a live
// camera's) keeps no pose a frame unless it is to write them: its report
// still gives the tracking's medians, and with --trajectory every tracked
// pose is written.
TEST(ServerCli, AnEndlessRunKeepsTheCameraPathOnlyToWriteIt) {
  test::TempDir tmp;
  test::write_text(tmp.file("c.json"), R"({"synthetic": {"frames": 4}})");
  const std::string common = std::string(ARSIM_SERVER_BINARY) + " " + test::kSmallRoom + " --config " +
                             tmp.file("c.json") + " --no-stream --loop --frames 0";
  auto run_for_a_while = [&](const std::string& extra, const std::string& stats) {
    test::Background server(common + " --stats " + stats + extra, tmp.file("server.log"));
    std::this_thread::sleep_for(std::chrono::seconds(6));
    EXPECT_EQ(server.stop(SIGINT), 0) << server.output();
    return nlohmann::json::parse(test::read_text(stats));
  };
  const auto kept_none = run_for_a_while("", tmp.file("none.json"));
  EXPECT_GT(kept_none["frames"]["tracked"].get<int>(), 4) << "the loop did not come round";
  EXPECT_GT(kept_none["tracking"]["median_inlier_ratio"].get<double>(), 0.5);
  EXPECT_FALSE(kept_none.contains("ate")) << "an endless run evaluated a path it should not have kept";
  const auto written = run_for_a_while(" --trajectory " + tmp.file("t.txt"), tmp.file("written.json"));
  EXPECT_EQ(io::read_tum_trajectory(tmp.file("t.txt")).size(), written["frames"]["tracked"].get<std::size_t>());
}

TEST(ServerCli, RefusesBadInputWithAClearMessage) {
  std::string out;
  EXPECT_EQ(server("--source synthetic:room --frames 1 --curve-key /nowhere.key", out), 2);
  EXPECT_TRUE(contains(out, "--curve-key and --allow go together")) << out;
  EXPECT_EQ(server("--no-stream --source tum:/nowhere", out), 1);
  EXPECT_TRUE(contains(out, "cannot open source: tum:/nowhere: not a directory")) << out;
  EXPECT_EQ(server("--no-stream --voxel-size -0.1", out), 2);
  EXPECT_TRUE(contains(out, "volume.voxel_size_m: must be > 0")) << out;
  EXPECT_EQ(server("--no-stream --icp-iterations 1,2", out), 2);
  EXPECT_TRUE(contains(out, "--icp-iterations: expected 3")) << out;
  EXPECT_EQ(server("--no-stream --config /nowhere.json", out), 2);
  EXPECT_TRUE(contains(out, "/nowhere.json: cannot open")) << out;
}

TEST(ServerCli, PrintsItsEffectiveConfiguration) {
  test::TempDir tmp;
  test::write_text(tmp.file("c.json"), R"({"volume": {"dims": [64, 96, 128]}, "tracking": {"iterations": [4, 3, 2]}})");
  std::string out;
  ASSERT_EQ(server("--config " + tmp.file("c.json") + " --voxel-size 0.03 --print-config", out), 0) << out;
  const auto j = nlohmann::json::parse(out);
  EXPECT_EQ(j["volume"]["dims"][1], 96);
  EXPECT_EQ(j["volume"]["voxel_size_m"], 0.03);  // the flag overrides the file
  EXPECT_EQ(j["tracking"]["iterations"][2], 2);
}

TEST(ServerCli, SimulatesASceneAndDumpsEveryFramesParticles) {
  test::TempDir tmp;
  std::string out;
  const int rc = server("--no-stream --quiet --source synthetic:room --initial-pose groundtruth --frames 12"
                        " --config " + std::string(ARSIM_CONFIG_DIR) + "/synthetic_room.json --scene " +
                        std::string(ARSIM_CONFIG_DIR) + "/../scenes/desk_drop.json --dump-particles " + tmp.file("p") +
                        " --solver-stage-times",
                        out);
  ASSERT_EQ(rc, 0) << out;
  EXPECT_TRUE(contains(out, "solver: 12 frames")) << out;
  EXPECT_TRUE(contains(out, "solver.scene_contacts")) << out;  // stage timers asked for
  const std::string ply = test::read_text(tmp.file("p/particles_000011.ply"));
  EXPECT_EQ(ply.rfind("ply\nformat binary_little_endian 1.0\n", 0), 0u);
  // Frame 11 is 0.37 s in: the crate (125 particles), the napkin (441) and the
  // brick (96, at 0.3 s) are there; the ball comes at 0.6 s.
  EXPECT_TRUE(contains(ply, "element vertex 662\n")) << ply.substr(0, 200);
  EXPECT_TRUE(contains(ply, "property uchar phase\nproperty int object\n"));
}

TEST(ServerCli, RefusesABadSceneNamingTheField) {
  test::TempDir tmp;
  test::write_text(tmp.file("s.json"), R"({"objects": [{"type": "rigid", "shape": "box", "half_extents": [0.1, 0.1]}]})");
  std::string out;
  EXPECT_EQ(server("--no-stream --source synthetic:room --frames 1 --scene " + tmp.file("s.json"), out), 2);
  EXPECT_TRUE(contains(out, "objects[0].half_extents: expected [x, y, z]")) << out;
  EXPECT_EQ(server("--no-stream --source synthetic:room --frames 1 --dump-particles " + tmp.file("p"), out), 2);
  EXPECT_TRUE(contains(out, "--dump-particles needs --scene")) << out;
}
