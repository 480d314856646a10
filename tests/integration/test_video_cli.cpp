// arsim-server's video as users get it: --video writes an H.264 MP4 that
// ffprobe reads with one frame per processed frame (also on the 7-Scenes
// kitchen), a server killed mid-run leaves a playable file, and
// --stream-video puts packets on the stream that decode, with a keyframe on
// a client's request.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <map>
#include <set>
#include <thread>

#include "cli_util.h"
#include "media/image_io.h"
#include "test_util.h"
#include "media/h264_encoder.h"
#include "wire/stream_client.h"

using namespace arsim;
using namespace std::chrono_literals;
using test::Background;
using test::kSmallRoom;
using test::write_scene;

namespace {

// ffprobe's count of decoded frames, and the stream's codec and size: "h264,640,480,20".
std::string ffprobe(const std::string& file) {
  std::string out;
  test::run_command("ffprobe -v error -count_frames -select_streams v:0 -show_entries "
                    "stream=codec_name,width,height,nb_read_frames -of csv=p=0 " + file,
                    out);
  while (!out.empty() && (out.back() == '\n' || out.back() == '\r')) out.pop_back();
  return out;
}

bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

}  // namespace

TEST(VideoCli, TheServerWritesAnH264Mp4WithOneFramePerProcessedFrame) {
  test::TempDir tmp;
  std::string out;
  ASSERT_EQ(test::run_command(std::string(ARSIM_SERVER_BINARY) + " " + kSmallRoom + " --no-stream --frames 12 --scene " +
                                  write_scene(tmp) + " --video " + tmp.file("out.mp4"),
                              out),
            0)
      << out;
  EXPECT_TRUE(contains(out, "video: 12 frames")) << out;
  EXPECT_EQ(ffprobe(tmp.file("out.mp4")), "h264,640,480,12");
  // Its timing table has the render and encode stages, and the fluid's passes ran.
  EXPECT_TRUE(contains(out, "render.fluid_composite")) << out;
  EXPECT_TRUE(contains(out, "encode")) << out;
}

// Encoding each picture while the next is drawn (the default for a file)
// gives the video that encoding it at once does: every frame, in order, the
// last one included.
TEST(VideoCli, ReadingBehindGivesTheSameFramesAsReadingAtOnce) {
  test::TempDir tmp;
  std::map<std::string, std::string> md5;
  for (const std::string mode : {"on", "off"}) {
    std::string out;
    const std::string file = tmp.file("read_behind_" + mode + ".mp4");
    ASSERT_EQ(test::run_command(std::string(ARSIM_SERVER_BINARY) + " " + kSmallRoom +
                                    " --no-stream --frames 8 --video-read-behind " + mode + " --video " + file,
                                out),
              0)
        << out;
    EXPECT_EQ(contains(out, "encoded a frame behind"), mode == "on") << out;
    // One line of checksum per decoded picture (comments start with #).
    ASSERT_EQ(test::run_command("ffmpeg -v error -i " + file + " -f framemd5 - | grep -v '^#'", md5[mode]), 0) << md5[mode];
  }
  EXPECT_EQ(std::count(md5["on"].begin(), md5["on"].end(), '\n'), 8) << md5["on"];
  EXPECT_EQ(md5["on"], md5["off"]);
}

TEST(VideoCli, TheSevenScenesKitchenBecomesA640x480Video) {
  ARSIM_REQUIRE_DATASET(data, "7scenes_redkitchen_0000_0299");
  test::TempDir tmp;
  std::string out;
  ASSERT_EQ(test::run_command(std::string(ARSIM_SERVER_BINARY) + " --source 7scenes:" + data + " --quiet --frames 15" +
                                  " --scene " + ARSIM_CONFIG_DIR + "/../scenes/kitchen_pour.json --no-stream --video " +
                                  tmp.file("kitchen.mp4"),
                              out),
            0)
      << out;
  EXPECT_EQ(ffprobe(tmp.file("kitchen.mp4")), "h264,640,480,15") << out;
}

TEST(VideoCli, AVideoFileThatCannotBeWrittenIsRefusedAtStart) {
  std::string out;
  EXPECT_EQ(test::run_command(std::string(ARSIM_SERVER_BINARY) + " " + kSmallRoom +
                                  " --no-stream --frames 2 --video /nonexistent-dir/out.mp4",
                              out),
            2);
  EXPECT_TRUE(contains(out, "/nonexistent-dir/out.mp4: cannot write")) << out;
  EXPECT_EQ(test::run_command(std::string(ARSIM_SERVER_BINARY) + " " + kSmallRoom + " --no-stream --stream-video", out), 2);
  EXPECT_TRUE(contains(out, "--stream-video needs the stream")) << out;
}

TEST(VideoCli, AServerKilledMidRunLeavesAPlayableVideo) {
  test::TempDir tmp;
  const std::string file = tmp.file("killed.mp4");
  Background server(std::string(ARSIM_SERVER_BINARY) + " " + kSmallRoom + " --no-stream --loop --frames 0 --scene " +
                        write_scene(tmp) + " --video-gop 4 --video " + file,
                    tmp.file("server.log"));
  // Several fragments (one per GOP of 4 pictures) on disk, then kill -9.
  const auto end = std::chrono::steady_clock::now() + 90s;
  while (std::chrono::steady_clock::now() < end &&
         (!std::filesystem::exists(file) || std::filesystem::file_size(file) < 150000))
    std::this_thread::sleep_for(100ms);
  ASSERT_TRUE(std::filesystem::exists(file)) << server.output();
  EXPECT_EQ(server.stop(SIGKILL), -1);
  const std::string probe = ffprobe(file);
  ASSERT_EQ(probe.rfind("h264,640,480,", 0), 0u) << probe;
  const int frames = std::stoi(probe.substr(13));
  EXPECT_GE(frames, 8) << probe;
  EXPECT_EQ(frames % 4, 0) << "frames of a fragment still open were played: " << probe;
}

TEST(VideoCli, VideoOnTheStreamDecodesAndAKeyframeComesOnRequest) {
  test::TempDir tmp;
  // Any free ports, as the server says once it has bound them.
  Background server(std::string(ARSIM_SERVER_BINARY) + " " + kSmallRoom + " --loop --frames 0 --scene " +
                        write_scene(tmp) + " --stream-video --video-gop 600 --stream-port 0 --command-port 0",
                    tmp.file("server.log"));
  zmq::context_t ctx(1);
  const auto listening = test::wait_for_server(ctx, server, 60s);
  ASSERT_TRUE(listening);
  const wire::ClientOptions o = listening->options();
  wire::CommandClient commands(ctx, o);
  wire::StreamClient viewer(ctx, o);
  viewer.join(commands);
  // With a GOP of 600 pictures the next keyframe is one asked for.
  auto next_video = [&] {
    const auto end = std::chrono::steady_clock::now() + 60s;
    while (std::chrono::steady_clock::now() < end) {
      auto m = viewer.receive(200);
      if (!m || m->topic != wire::Topic::Video) continue;
      v1::VideoPacket v;
      EXPECT_TRUE(v.ParseFromString(m->payload));
      return v;
    }
    ADD_FAILURE() << "no video packet";
    return v1::VideoPacket{};
  };
  const v1::VideoPacket first = next_video();
  EXPECT_EQ(first.codec(), "h264");
  EXPECT_EQ(first.width(), 640);
  EXPECT_EQ(first.height(), 480);
  // Each packet says when its camera frame was captured and when it was sent.
  EXPECT_GT(first.capture_time_ns(), 0u);
  EXPECT_GE(first.publish_time_ns(), first.capture_time_ns());
  v1::Command key;
  key.mutable_request_keyframe();
  const v1::Reply r = commands.request(key, 5000);
  EXPECT_TRUE(r.ok()) << r.error().message();
  v1::VideoPacket k;
  for (int i = 0; i < 20 && !k.keyframe(); ++i) k = next_video();
  ASSERT_TRUE(k.keyframe()) << "no keyframe within 20 packets of the request";
  const std::vector<uint8_t> data(k.data().begin(), k.data().end());
  EXPECT_TRUE(video::has_nal_unit(data, 7) && video::has_nal_unit(data, 5)) << "the keyframe is not an IDR with its SPS";
  EXPECT_GT(k.sequence(), first.sequence());
  // The stats (once a second) carry the render passes and the encoder.
  std::set<std::string> stages;
  const auto stats_end = std::chrono::steady_clock::now() + 10s;
  while (!stages.count("encode") && std::chrono::steady_clock::now() < stats_end) {
    auto m = viewer.receive(200);
    if (!m || m->topic != wire::Topic::Stats) continue;
    v1::Stats st;
    ASSERT_TRUE(st.ParseFromString(m->payload));
    for (const auto& x : st.stages()) stages.insert(x.name());
  }
  EXPECT_TRUE(stages.count("render") && stages.count("encode") && stages.count("render.fluid_composite"))
      << "stats without the video's stages";
#ifdef ARSIM_CLIENT_DIR
  // arsim-view --video asks for a keyframe itself and shows the decoded pictures: the room's camera image.
  std::string out;
  ASSERT_EQ(test::run_command(std::string(ARSIM_CLIENT_DIR) + "/arsim-view " + listening->connect() +
                                  " --headless --video --frames 3 --save " + tmp.file("pictures"),
                              out),
            0)
      << out;
  EXPECT_TRUE(contains(out, "drew 3 decoded video pictures")) << out;
  const io::Image img = io::read_png(tmp.file("pictures/frame_000002.png"));
  ASSERT_EQ(img.width, 640);
  ASSERT_EQ(img.height, 480);
  // Not a blank window: the picture varies as the room's image does.
  int lo = 255, hi = 0;
  for (std::size_t i = 0; i < img.data8.size(); i += 97) lo = std::min(lo, int(img.data8[i])), hi = std::max(hi, int(img.data8[i]));
  EXPECT_GT(hi - lo, 100) << "a flat picture";
#endif
  EXPECT_EQ(server.stop(SIGINT), 0) << server.output();
}

TEST(VideoCli, AServerWithoutVideoRefusesAKeyframeRequestSayingSo) {
  test::TempDir tmp;
  Background server(std::string(ARSIM_SERVER_BINARY) + " " + kSmallRoom + " --loop --frames 0 --stream-port 0 --command-port 0",
                    tmp.file("server.log"));
  zmq::context_t ctx(1);
  const auto listening = test::wait_for_listening(server, 60s);
  ASSERT_TRUE(listening) << server.output();
  wire::CommandClient commands(ctx, listening->options());
  v1::Command key;
  key.mutable_request_keyframe();
  // The pipeline answers between frames: the first reply may take its start-up.
  v1::Reply r;
  ASSERT_TRUE(test::wait_until(
      [&] {
        try {
          r = commands.request(key, 500);
          return true;
        } catch (const std::runtime_error&) {
          return false;
        }
      },
      60s, 0ms))
      << server.output();
  EXPECT_FALSE(r.ok());
  EXPECT_TRUE(contains(r.error().message(), "--stream-video")) << r.error().message();
  EXPECT_EQ(r.error().field(), "request_keyframe");
}
