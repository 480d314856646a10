// A long session as a server sees one: a client that spawns an object and
// removes the one before every second, a viewer that joins and leaves, and a
// subscriber that never reads. The server keeps its frame rate, its memory
// stays flat, and its recording holds every frame it published.
// ARSIM_SOAK_SECONDS sets the length (120 s in CI; docs/performance.md has a
// 30-minute run); ARSIM_SOAK_CSV, where set, gets the samples (seconds,
// frames a second, resident MiB, device buffers MiB) for the plot.
#include <gtest/gtest.h>
#include <signal.h>

#include <chrono>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>
#include <thread>

#include "cli_util.h"
#include "core/stage_timer.h"
#include "mcap/mcap.h"
#include "test_util.h"
#include "wire/recording.h"
#include "wire/stream_client.h"

using namespace arsim;
using namespace std::chrono_literals;

namespace {

double resident_mib(pid_t pid) {
  std::ifstream status("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(status, line))
    if (line.rfind("VmRSS:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;  // kB
  return 0;
}

v1::Command spawn_box(int i) {
  v1::Command c;
  auto* r = c.mutable_spawn_rigid();
  r->set_shape("box");
  for (float h : {0.04f, 0.04f, 0.04f}) r->add_half_extents(h);
  // In the camera's frame (y down), over the room's floor, a place for each.
  for (float p : {-0.3f + 0.1f * float(i % 7), -0.2f, 1.3f + 0.05f * float(i % 3)}) r->add_position(p);
  r->set_coordinates(v1::COORDINATES_CAMERA);
  return c;
}

}  // namespace

TEST(Soak, SpawnsRemovesAndViewersForMinutesKeepTheFrameRateMemoryAndRecording) {
  const char* env = std::getenv("ARSIM_SOAK_SECONDS");
  const int seconds = env ? std::atoi(env) : 120;
  ASSERT_GE(seconds, 60) << "ARSIM_SOAK_SECONDS: at least 60";
  test::TempDir tmp;
  // The small room, its first 60 frames in a loop: what is
  // tested is the session's length, not the cost of a frame, and after the
  // first pass the fused room (and so the work a frame does) stops growing.
  // At the Kinect's 640 x 480, the resolution tracking's defaults are for: at
  // a quarter of it the synthetic room's frames are mostly lost, and a frame
  // that is lost is not fused.
  test::write_text(tmp.file("loop.json"), R"({"synthetic": {"frames": 60}})");
  test::Background server(
      std::string(ARSIM_SERVER_BINARY) + " " + test::kSmallRoom + " --config " + tmp.file("loop.json") +
          " --loop --frames 0 --scene " + test::write_scene(tmp) +
          " --stream-port 0 --command-port 0 --record " + tmp.file("rec.mcap") + " --stats " + tmp.file("stats.json"),
      tmp.file("server.log"));
  zmq::context_t ctx(1);
  const auto listening = test::wait_for_server(ctx, server, 60s);
  ASSERT_TRUE(listening);
  const wire::ClientOptions at = listening->options();
  wire::CommandClient commands(ctx, at);
  // Subscribed, never read: its queue fills and the server must not wait on it.
  wire::StreamClient stalled(ctx, at);

  struct MemorySample {
    double seconds, resident_mib, device_buffer_mib;
    double reported_resident_mib;  // the server's own figure, in its stats
  };
  std::vector<MemorySample> memory;
  const auto start = std::chrono::steady_clock::now();
  auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(); };
  int spawned = 0, viewers = 0, viewers_served = 0;
  std::optional<uint32_t> previous;
  for (int tick = 0; elapsed() < seconds; ++tick) {
    // Once a second (or as soon as the server answered, when a frame takes longer).
    const v1::Reply r = commands.request(spawn_box(tick), 10000);
    ASSERT_TRUE(r.ok()) << "spawn " << tick << " refused: " << r.error().field() << ": " << r.error().message();
    ++spawned;
    if (previous) {
      v1::Command rm;
      rm.mutable_remove()->set_object_id(*previous);
      const v1::Reply removed = commands.request(rm, 10000);
      ASSERT_TRUE(removed.ok()) << "remove " << *previous << ": " << removed.error().message();
    }
    previous = r.object_id();
    if (tick % 10 == 5) {
      // A viewer joins, takes a state frame and the stats the server publishes
      // once a second (its device buffers), and leaves.
      wire::StreamClient viewer(ctx, at);
      viewer.join(commands);
      ++viewers;
      bool served = false;
      std::optional<v1::Stats> stats;
      const auto until = std::chrono::steady_clock::now() + 10s;
      while (std::chrono::steady_clock::now() < until && !(served && stats)) {
        const auto m = viewer.receive(100);
        if (m && m->topic == wire::Topic::State) served = true;
        if (m && m->topic == wire::Topic::Stats) {
          v1::Stats st;
          ASSERT_TRUE(st.ParseFromString(m->payload));
          stats = st;
        }
      }
      viewers_served += served;
      ASSERT_TRUE(stats) << "no stats within 10 s at " << elapsed() << " s";
      memory.push_back({elapsed(), resident_mib(server.pid()), double(stats->device_buffer_bytes()) / (1 << 20),
                        double(stats->resident_bytes()) / (1 << 20)});
    }
    std::this_thread::sleep_until(start + std::chrono::seconds(tick + 1));
    ASSERT_FALSE(server.exited()) << "the server ended at " << elapsed() << " s:\n" << server.output();
  }
  ASSERT_EQ(server.stop(SIGINT), 0) << server.output();

  EXPECT_GE(spawned, seconds / 2) << "the server answered too slowly to spawn once a second";
  EXPECT_EQ(viewers_served, viewers) << "a viewer that joined got no state frame";
  // The recording holds every state frame the server published, in order,
  // none missing; their publish times give the frame rate over the run.
  const auto stats = nlohmann::json::parse(test::read_text(tmp.file("stats.json")));
  const int processed = stats["frames"]["processed"].get<int>();
  // The room fused throughout: the loop's jump back to its first frame is
  // found again within a few frames, so nearly every frame tracks.
  EXPECT_GE(stats["frames"]["tracked"].get<int>(), 0.8 * processed) << "the soak's frames were mostly lost";
  uint64_t states = 0, expected_seq = 1;
  bool in_order = true;
  std::vector<double> published_s;
  uint64_t first_ns = 0;
  mcap::Reader rec(tmp.file("rec.mcap"));
  wire::read_recording(rec, [&](const wire::RecordedMessage& m) {
    if (m.topic != wire::Topic::State) return true;
    v1::Frame f;
    if (!f.ParseFromString(m.payload) || f.sequence() != expected_seq) in_order = false;
    if (!first_ns) first_ns = f.publish_time_ns();
    published_s.push_back(double(f.publish_time_ns() - first_ns) * 1e-9);
    ++states, ++expected_seq;
    return true;
  });
  EXPECT_EQ(states, uint64_t(processed));
  EXPECT_TRUE(in_order);
  // Frames a second in windows of 10 s: the last quarter's median against the first's
  // (the first window left out: the room is still being fused for the first time).
  std::vector<double> fps;
  for (double t : published_s) {
    const std::size_t w = std::size_t(t / 10.0);
    if (fps.size() <= w) fps.resize(w + 1, 0.0);
    fps[w] += 0.1;
  }
  if (!fps.empty()) fps.pop_back();  // the last window is cut short by the stop
  ASSERT_GE(fps.size(), 5u);
  // Medians, so that one window the machine spent elsewhere does not decide.
  const std::size_t quarter = std::max<std::size_t>(2, (fps.size() - 1) / 4);
  auto median_of = [&](std::size_t from, std::size_t to) {
    return median(std::vector<double>(fps.begin() + std::ptrdiff_t(from), fps.begin() + std::ptrdiff_t(to)));
  };
  const double early = median_of(1, 1 + quarter), late = median_of(fps.size() - quarter, fps.size());
  // Memory: no growth beyond 10% (and 32 MiB) from the second sample to the last.
  ASSERT_GE(memory.size(), 3u);
  const double rss_early = memory[1].resident_mib, rss_late = memory.back().resident_mib;
  const double device_early = memory[1].device_buffer_mib, device_late = memory.back().device_buffer_mib;
  std::printf(
      "%d spawns and removes, %d viewers; %.2f frames a second early, %.2f late; resident %.1f -> %.1f MiB; "
      "device buffers %.2f -> %.2f MiB\n",
      spawned, viewers, early, late, rss_early, rss_late, device_early, device_late);
  if (const char* csv = std::getenv("ARSIM_SOAK_CSV")) {
    std::ofstream out(csv);
    out << "seconds,frames_per_second,resident_mib,device_buffer_mib\n";
    std::size_t k = 0;
    for (std::size_t w = 0; w < fps.size(); ++w) {
      while (k + 1 < memory.size() && memory[k + 1].seconds <= 10.0 * double(w) + 5) ++k;
      out << 10 * w + 5 << "," << fps[w] << "," << memory[k].resident_mib << "," << memory[k].device_buffer_mib
          << "\n";
    }
  }
  EXPECT_GT(early, 0.0);
  EXPECT_GE(late, 0.8 * early) << "frames a second fell from " << early << " to " << late;
  EXPECT_LE(rss_late - rss_early, std::max(32.0, 0.1 * rss_early))
      << "resident memory grew from " << rss_early << " to " << rss_late << " MiB";
  // Device buffers are sized by the scene, which holds one box at a time; the
  // solver's table of objects keeps an entry of a few bytes for each removed
  // one. A mebibyte is under a kilobyte a spawn over the 30-minute run.
  EXPECT_GT(device_early, 0.0) << "the stats give no device buffers (the volume is one)";
  EXPECT_NEAR(memory.back().reported_resident_mib, rss_late, 0.1 * rss_late)
      << "the stats' resident set against /proc's";
  EXPECT_LE(device_late - device_early, 1.0)
      << "device buffers grew from " << device_early << " to " << device_late << " MiB";
}
