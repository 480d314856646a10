// The README's first command, deploy/demo.sh, run on this build's programs
// (--bin: nothing installed or built) for a shorter run and a coarser volume:
// it serves the stream while it runs, and writes what the README says it
// writes. The mesh and the trajectory read back, the MP4 holds one picture per
// frame with the virtual objects drawn into the camera's picture, and the
// MCAP recording plays back with every object in it.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <map>
#include <set>

#include "cli_util.h"
#include "eval/ate.h"
#include "io/ply.h"
#include "io/trajectory.h"
#include "source/source.h"
#include "test_util.h"
#include "wire/stream_client.h"

using namespace arsim;
using namespace std::chrono_literals;
using test::Background;

namespace {

constexpr int kFrames = 36;  // 1.2 s of the room: every object of the scene has appeared

bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

std::string bin_dir() { return std::filesystem::path(ARSIM_SERVER_BINARY).parent_path().string(); }

// The MP4's pictures as RGB bytes, decoded by FFmpeg's own command-line tool.
std::vector<std::vector<uint8_t>> decode_rgb(const std::string& mp4, int width, int height) {
  test::TempDir tmp;
  std::string out;
  if (test::run_command("ffmpeg -v error -i " + mp4 + " -f rawvideo -pix_fmt rgb24 " + tmp.file("frames.rgb"), out) != 0) {
    ADD_FAILURE() << out;
    return {};
  }
  const std::string bytes = test::read_text(tmp.file("frames.rgb"));
  const std::size_t size = std::size_t(width) * std::size_t(height) * 3;
  std::vector<std::vector<uint8_t>> frames;
  for (std::size_t at = 0; at + size <= bytes.size(); at += size)
    frames.emplace_back(bytes.begin() + std::ptrdiff_t(at), bytes.begin() + std::ptrdiff_t(at + size));
  return frames;
}

}  // namespace

TEST(Demo, ServesTheStreamAndWritesTheMeshTrajectoryVideoAndARecordingThatPlays) {
  test::TempDir tmp;
  const std::string out_dir = tmp.file("demo-output");
  Background demo(std::string(ARSIM_SOURCE_DIR) + "/deploy/demo.sh --bin " + bin_dir() + " --out " + out_dir +
                      " --frames " + std::to_string(kFrames) +
                      " --volume-dims 160 --voxel-size 0.02 --quiet --stream-port 0 --command-port 0",
                  tmp.file("demo.log"));

  // While it runs, a viewer joins: the line it printed says where.
  const auto listening = test::wait_for_listening(demo, 120s);
  ASSERT_TRUE(listening) << demo.output();
  EXPECT_TRUE(contains(demo.output(), "connect a viewer with: arsim-view --connect 127.0.0.1:")) << demo.output();
  {
    zmq::context_t ctx(1);
    wire::CommandClient commands(ctx, listening->options());
    wire::StreamClient viewer(ctx, listening->options());
    const v1::Snapshot joined = viewer.join(commands, 30000);
    bool framed = joined.has_last_frame();
    test::wait_until(
        [&] {
          if (auto m = viewer.receive(200); m && m->topic == wire::Topic::State) framed = true;
          return framed || demo.exited();
        },
        120s, 0ms);
    EXPECT_TRUE(framed) << "no frame reached a viewer while the demo ran\n" << demo.output();
  }
  ASSERT_EQ(demo.stop(0, 600s), 0) << demo.output();
  const std::string log = demo.output();
  for (const char* file : {"room.ply", "trajectory.txt", "groundtruth.txt", "room.mp4", "session.mcap", "stats.json"})
    EXPECT_TRUE(contains(log, std::string("  ") + file)) << "the summary does not list " << file << "\n" << log;
  EXPECT_TRUE(contains(log, "arsim-play " + out_dir + "/session.mcap")) << log;

  // The fused room: at least the desk top (1.4 x 0.8 m, two triangles a
  // 2 cm voxel face), with the floor and walls around it.
  EXPECT_GT(io::read_ply(out_dir + "/room.ply").triangle_count(), 2u * 70u * 40u);
  // The camera's path, one pose a frame, within the synthetic room's target
  // of the true one (the source's whole path).
  const auto trajectory = io::read_tum_trajectory(out_dir + "/trajectory.txt");
  EXPECT_EQ(trajectory.size(), std::size_t(kFrames));
  const auto ate = eval::absolute_trajectory_error(trajectory, io::read_tum_trajectory(out_dir + "/groundtruth.txt"));
  EXPECT_EQ(ate.pairs, std::size_t(kFrames));
  EXPECT_LE(ate.rmse_m, 0.005);

  // The video: one picture a frame, the camera's own picture where nothing
  // virtual is, and the objects drawn into it. The synthetic source gives the
  // camera's pictures again, frame for frame.
  auto source = source::open_source("synthetic:room");
  const Intrinsics k = source->intrinsics();
  const auto pictures = decode_rgb(out_dir + "/room.mp4", k.width, k.height);
  ASSERT_EQ(pictures.size(), std::size_t(kFrames));
  source::RgbdFrame last;
  for (int i = 0; i < kFrames; ++i) {
    source::SourceStep step = source->next();
    ASSERT_EQ(step.kind, source::SourceStep::Kind::Frame);
    last = std::move(step.frame);
  }
  const std::vector<uint8_t>& picture = pictures.back();
  std::vector<int> difference(last.color.size());
  for (std::size_t p = 0; p < last.color.size(); ++p) {
    const Rgb8 c = last.color[p];
    difference[p] = std::max({std::abs(int(picture[3 * p]) - c.r), std::abs(int(picture[3 * p + 1]) - c.g),
                              std::abs(int(picture[3 * p + 2]) - c.b)});
  }
  std::vector<int> sorted = difference;
  std::nth_element(sorted.begin(), sorted.begin() + std::ptrdiff_t(sorted.size() / 2), sorted.end());
  // H.264 leaves the camera's picture a few levels off (the 8 levels the renderer's own checks allow).
  EXPECT_LE(sorted[sorted.size() / 2], 8) << "the video is not the camera's picture";
  // Two boxes, a ball, a napkin and the water cover well over a thousand
  // pixels of the desk from the camera's distance, drawn in colours of their own.
  const auto changed = std::count_if(difference.begin(), difference.end(), [](int d) { return d > 48; });
  EXPECT_GT(changed, 1000) << "the objects are not in the video";

  // The recording, served as the server served it: its snapshot holds every object of the scene.
  Background play(bin_dir() + "/arsim-play " + out_dir + "/session.mcap --speed 0 --loop --stream-port 0 --command-port 0",
                  tmp.file("play.log"));
  const auto played = test::wait_for_listening(play, 60s);
  ASSERT_TRUE(played) << play.output();
  zmq::context_t ctx(1);
  wire::CommandClient commands(ctx, played->options());
  std::set<std::string> names;
  std::map<v1::ObjectKind, int> kinds;
  test::wait_until(
      [&] {
        try {
          v1::Command snap;
          snap.mutable_snapshot();
          const v1::Reply r = commands.request(snap, 1000);
          names.clear();
          kinds.clear();
          for (const auto& o : r.snapshot().objects())
            if (o.particles() > 0) names.insert(o.name()), ++kinds[o.kind()];
        } catch (const std::runtime_error&) {
        }
        return names.size() == 5;
      },
      60s, 100ms);
  EXPECT_EQ(names, (std::set<std::string>{"crate", "brick", "ball", "napkin", "jug"})) << play.output();
  EXPECT_EQ(kinds.size(), 3u) << "rigid bodies, cloth and fluid";
}
