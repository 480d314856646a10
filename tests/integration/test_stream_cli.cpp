// The stream as users run it: arsim-server streaming and recording,
// arsim-spawn against it, arsim-play serving a recording (and one cut by
// kill -9) to a client that compares what it gets with the file.
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <map>
#include <memory>
#include <thread>
#include <tuple>

#include "media/image_io.h"
#include "mcap/mcap.h"
#include "cli_util.h"
#include "test_util.h"
#include "wire/particle_codec.h"
#include "wire/recording.h"
#include "wire/stream_client.h"
#include "wire/stream_server.h"

using namespace arsim;
using namespace std::chrono_literals;
using test::Background;
using test::kSmallRoom;
using test::Listening;
using test::wait_for_server;
using test::wait_until;
using test::write_scene;

namespace {

const std::string kClients = ARSIM_CLIENT_DIR;

// Servers started here bind any free ports and say which.
const std::string kAnyPorts = " --stream-port 0 --command-port 0";

// A loopback port held bound but not listening, for as long as this lives:
// connections to it are refused, and nothing else can take it meanwhile.
class RefusingPort {
 public:
  RefusingPort() : fd_(::socket(AF_INET, SOCK_STREAM, 0)) {
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    socklen_t len = sizeof a;
    if (fd_ >= 0 && ::bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0 &&
        ::getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &len) == 0)
      port_ = ntohs(a.sin_port);
  }
  ~RefusingPort() {
    if (fd_ >= 0) ::close(fd_);
  }
  RefusingPort(const RefusingPort&) = delete;
  RefusingPort& operator=(const RefusingPort&) = delete;
  int port() const { return port_; }  // 0 if no port could be had

 private:
  int fd_;
  int port_ = 0;
};

// arsim-server --no-stream --record tmp/rec.mcap of the scene above for `frames` frames.
int record_scene(const test::TempDir& tmp, int frames, const std::string& extra, std::string& out,
                 bool weightless = false) {
  return test::run_command(std::string(ARSIM_SERVER_BINARY) + " " + kSmallRoom + " --no-stream --frames " +
                               std::to_string(frames) + " --scene " + write_scene(tmp, weightless) + " " + extra + " --record " +
                               tmp.file("rec.mcap"),
                           out);
}

wire::ClientOptions at(const Listening& l) {
  wire::ClientOptions o = l.options();
  o.receive_high_water_mark = 10000;
  return o;
}

std::vector<std::string> recorded_states(const std::string& file) {
  std::vector<std::string> out;
  mcap::Reader r(file);
  wire::read_recording(r, [&](const wire::RecordedMessage& m) {
    if (m.topic == wire::Topic::State) out.push_back(m.payload);
    return true;
  });
  return out;
}

int spawn_cli(const std::string& args, std::string& out) {
  return test::run_command(kClients + "/arsim-spawn " + args, out);
}

bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

uint64_t published(const wire::StreamServer& server, const std::string& topic) {
  const auto c = server.counters();
  return c.published.count(topic) ? c.published.at(topic) : 0;
}

#ifdef ARSIM_HAVE_VIEWER
// The recording with its mesh updates made one, right after the header: the
// fused mesh as of the end. Played in a loop, the whole room is there from the
// start of every pass (the updates themselves, replayed, would take it back to
// the first frame's surface each time round).
void whole_mesh_first(const std::string& in, const std::string& out) {
  const mcap::Reader reader(in);
  std::map<std::tuple<int, int, int>, v1::MeshChunk> chunks;
  v1::MeshUpdate whole;
  struct Message {
    wire::Topic topic;
    std::string payload;
    uint64_t log_time_ns;
  };
  std::vector<Message> others;
  wire::read_recording(reader, [&](const wire::RecordedMessage& m) {
    v1::MeshUpdate u;
    if (m.topic != wire::Topic::Mesh) others.push_back({m.topic, m.payload, m.log_time_ns});
    else if (u.ParseFromString(m.payload)) {
      whole.set_sequence(u.sequence());
      whole.set_chunk_size(u.chunk_size());
      for (const auto& c : u.chunks()) {
        if (c.indices().empty()) chunks.erase({c.x(), c.y(), c.z()});
        else chunks[{c.x(), c.y(), c.z()}] = c;
      }
    }
    return true;
  });
  for (const auto& [key, c] : chunks) *whole.add_chunks() = c;
  wire::StreamRecorder rec(out);
  bool mesh_written = false;
  for (const auto& m : others) {
    rec.write(m.topic, m.payload, m.log_time_ns);
    if (m.topic == wire::Topic::Header && !mesh_written && !chunks.empty()) {
      rec.write(wire::Topic::Mesh, whole.SerializeAsString(), m.log_time_ns);
      mesh_written = true;
    }
  }
  rec.close();
}

// 20 recorded frames of the weightless scene (the fluid block and the box stay
// put, for pictures of them) served by arsim-play in a loop, its mesh already
// published; play is null when any step failed (reported).
struct Playback {
  Listening at;
  std::unique_ptr<Background> play;
};
Playback serve_weightless_recording(const test::TempDir& tmp) {
  Playback p;
  std::string out;
  if (record_scene(tmp, 20, "--mesh-interval 0.01", out, true) != 0) {
    ADD_FAILURE() << out;
    return p;
  }
  whole_mesh_first(tmp.file("rec.mcap"), tmp.file("whole.mcap"));
  p.play = std::make_unique<Background>(kClients + "/arsim-play " + tmp.file("whole.mcap") + " --loop --speed 1" + kAnyPorts,
                                        tmp.file("play.log"));
  zmq::context_t ctx(1);
  const auto l = wait_for_server(ctx, *p.play, 30s);
  if (!l) {
    p.play.reset();
    return p;
  }
  p.at = *l;
  // A viewer joins by a snapshot: once one holds the mesh, every viewer that
  // joins gets it (and the same again each time round).
  wire::CommandClient commands(ctx, at(p.at));
  v1::Command snap;
  snap.mutable_snapshot();
  const bool held = wait_until(
      [&] {
        try {
          const v1::Reply r = commands.request(snap, 1000);
          return r.ok() && r.snapshot().mesh_size() > 0;
        } catch (const std::runtime_error&) {
          return false;
        }
      },
      30s, 50ms);
  if (!held) {
    ADD_FAILURE() << "the playback's snapshot never held the mesh\n" << p.play->output();
    p.play.reset();
  }
  return p;
}
#endif

}  // namespace

TEST(StreamCli, ServerStreamsFramesAndServesSpawnCommands) {
  test::TempDir tmp;
  Background server(std::string(ARSIM_SERVER_BINARY) + " " + kSmallRoom + " --loop --frames 0 --mesh-interval 0.5" +
                        kAnyPorts + " --record " + tmp.file("rec.mcap"),
                    tmp.file("server.log"));
  zmq::context_t ctx(1);
  const auto listening = wait_for_server(ctx, server, 60s);
  ASSERT_TRUE(listening);
  // The clients below connect with the flags the server tells a user to give.
  const std::string log = server.output(), told = "connect a viewer with: arsim-view ";
  const auto hint = log.find(told);
  ASSERT_NE(hint, std::string::npos) << log;
  const std::string connect = log.substr(hint + told.size(), log.find('\n', hint) - hint - told.size()) + " ";
  EXPECT_EQ(connect, listening->connect() + " ");
  std::string out;
  ASSERT_EQ(spawn_cli(connect + "fluid --max-particles 300", out), 0) << out;
  EXPECT_TRUE(contains(out, "ok: object 0")) << out;
  ASSERT_EQ(spawn_cli(connect + "rigid --shape sphere --radius 0.04", out), 0) << out;
  EXPECT_TRUE(contains(out, "ok: object 1")) << out;
  // Refusals name the field, and the client exits non-zero with the server's message.
  EXPECT_EQ(spawn_cli(connect + "--world rigid --position 0,0,40", out), 1);
  EXPECT_TRUE(contains(out, "refused (spawn_rigid.position): (0, 0, 40) is outside the scene bounds")) << out;
  EXPECT_EQ(spawn_cli(connect + "remove 9", out), 1);
  EXPECT_TRUE(contains(out, "refused (remove.object_id): no object 9 (the server has 2)")) << out;
  EXPECT_EQ(spawn_cli(connect + "params --substeps 0", out), 1);
  EXPECT_TRUE(contains(out, "set_solver_params.substeps")) << out;
  EXPECT_NE(spawn_cli(connect + "rigid --half-extents 0.1,0.1", out), 0);  // refused before sending
  EXPECT_TRUE(contains(out, "--half-extents")) << out;
  {
    const RefusingPort nobody;
    ASSERT_GT(nobody.port(), 0);
    const std::string there = "tcp://127.0.0.1:" + std::to_string(nobody.port());
    EXPECT_EQ(spawn_cli("--connect 127.0.0.1 --command-port " + std::to_string(nobody.port()) + " --timeout 300 reset", out), 1);
    EXPECT_TRUE(contains(out, "no reply from " + there)) << out;
  }

  // A client killed mid-stream (-9: no goodbye) costs the server nothing.
  {
    Background doomed(kClients + "/arsim-record " + connect + tmp.file("doomed.mcap"), tmp.file("doomed.log"));
    // It says so once it has joined; from then on frames are on their way to it.
    EXPECT_TRUE(wait_until([&] { return contains(doomed.output(), "recording tcp://") || doomed.exited(); }, 30s))
        << doomed.output();
    EXPECT_FALSE(doomed.exited()) << doomed.output();
    EXPECT_EQ(doomed.stop(SIGKILL), -1);
  }
  // A viewer joining now gets the registry and then frames with the fluid pouring.
  wire::CommandClient commands(ctx, at(*listening));
  wire::StreamClient viewer(ctx, at(*listening));
  const v1::Snapshot snap = viewer.join(commands);
  EXPECT_EQ(snap.header().protocol_major(), wire::kProtocolMajor);
  EXPECT_GT(snap.header().scene_bounds().max().z(), snap.header().scene_bounds().min().z());
  ASSERT_GE(snap.objects_size(), 2);
  EXPECT_EQ(snap.objects(0).kind(), v1::OBJECT_KIND_FLUID);
  EXPECT_EQ(snap.objects(1).kind(), v1::OBJECT_KIND_RIGID);
  std::size_t fluid = 0, frames = 0, mesh_updates = 0;
  const auto end = std::chrono::steady_clock::now() + 60s;
  while ((fluid < 50 || mesh_updates == 0) && std::chrono::steady_clock::now() < end) {
    auto m = viewer.receive(200);
    if (!m) continue;
    if (m->topic == wire::Topic::Mesh) ++mesh_updates;
    if (m->topic != wire::Topic::State) continue;
    ++frames;
    v1::Frame f;
    ASSERT_TRUE(f.ParseFromString(m->payload));
    EXPECT_GE(m->receive_time_ns, f.capture_time_ns());
    const auto xyz = wire::decode_positions(f.particles());
    fluid = 0;
    for (const auto& r : f.particles().runs()) fluid += r.kind() == v1::OBJECT_KIND_FLUID ? r.count() : 0;
    for (float v : xyz) ASSERT_TRUE(std::isfinite(v));
    EXPECT_EQ(f.rigids_size(), 1);
  }
  EXPECT_GE(fluid, 50u) << "fluid particles in the last frame";
  EXPECT_GT(mesh_updates + std::size_t(snap.mesh_size()), 0u);
  EXPECT_EQ(server.stop(SIGINT), 0) << server.output();
  // The recording holds every frame the server published, readable to the end.
  mcap::Reader rec(tmp.file("rec.mcap"));
  EXPECT_TRUE(rec.indexed());
  EXPECT_GE(recorded_states(tmp.file("rec.mcap")).size(), frames);
}

TEST(StreamCli, PlaybackServesTheRecordedStateMessagesByteForByte) {
  test::TempDir tmp;
  std::string out;
  ASSERT_EQ(record_scene(tmp, 12, "", out), 0) << out;
  const auto expected = recorded_states(tmp.file("rec.mcap"));
  ASSERT_EQ(expected.size(), 12u);
  v1::Frame first;
  ASSERT_TRUE(first.ParseFromString(expected[0]));
  EXPECT_GT(first.particles().count(), 100u);

  // --wait is part of what is tested: it holds the first message back for
  // subscribers to connect, and this one subscribes as soon as the ports are
  // printed (binding comes first, so the wait starts after the line).
  Background play(kClients + "/arsim-play " + tmp.file("rec.mcap") + " --wait 1.5 --speed 2" + kAnyPorts,
                  tmp.file("play.log"));
  zmq::context_t ctx(1);
  const auto listening = test::wait_for_listening(play, 30s);
  ASSERT_TRUE(listening) << play.output();
  wire::StreamClient viewer(ctx, at(*listening));
  ASSERT_TRUE(test::answers_snapshots(ctx, at(*listening), 10s)) << play.output();
  // A recording takes no spawns.
  EXPECT_EQ(spawn_cli(listening->connect() + " fluid", out), 1);
  EXPECT_TRUE(contains(out, "playback")) << out;
  std::vector<std::string> got;
  const auto end = std::chrono::steady_clock::now() + 30s;
  while (got.size() < expected.size() && std::chrono::steady_clock::now() < end)
    if (auto m = viewer.receive(200); m && m->topic == wire::Topic::State) got.push_back(m->payload);
  ASSERT_EQ(got.size(), expected.size()) << play.output();
  for (std::size_t i = 0; i < got.size(); ++i) EXPECT_EQ(got[i], expected[i]) << "state message " << i;
  EXPECT_EQ(play.stop(0, 30s), 0) << play.output();
}

TEST(StreamCli, ARecordingCutByKillMinusNineStillPlays) {
  test::TempDir tmp;
  Background server(std::string(ARSIM_SERVER_BINARY) + " " + kSmallRoom + " --no-stream --loop --frames 0 --scene " +
                        write_scene(tmp) + " --record " + tmp.file("cut.mcap"),
                    tmp.file("server.log"));
  // Past the first chunk flushes (one a second), with complete state messages
  // on disk: a file being written reads as one cut where it ends.
  const std::string file = tmp.file("cut.mcap");
  EXPECT_TRUE(wait_until(
      [&] {
        if (!std::filesystem::exists(file) || std::filesystem::file_size(file) < 200000) return false;
        try {
          return recorded_states(file).size() >= 2;
        } catch (const std::exception&) {
          return false;
        }
      },
      60s, 100ms))
      << server.output();
  EXPECT_EQ(server.stop(SIGKILL), -1);
  mcap::Reader cut(tmp.file("cut.mcap"));
  EXPECT_TRUE(cut.truncated());
  EXPECT_FALSE(cut.indexed());
  const auto states = recorded_states(tmp.file("cut.mcap"));
  EXPECT_GE(states.size(), 2u);
  for (const auto& s : states) {
    v1::Frame f;
    EXPECT_TRUE(f.ParseFromString(s));
  }
  std::string out;
  ASSERT_EQ(test::run_command(kClients + "/arsim-play " + tmp.file("cut.mcap") + " --speed 0" + kAnyPorts, out), 0) << out;
  EXPECT_TRUE(contains(out, "incomplete")) << out;
  EXPECT_TRUE(contains(out, "played " + std::to_string(cut.message_count()) + " messages")) << out;
}

#ifdef ARSIM_HAVE_VIEWER
// arsim-view --headless draws what a viewer would show: the fused room and,
// in front of the camera, the fluid block in the fluid's colour.
TEST(StreamCli, HeadlessViewerDrawsTheMeshAndTheParticles) {
  test::TempDir tmp;
  std::string out;
  const auto playback = serve_weightless_recording(tmp);
  ASSERT_TRUE(playback.play) << "no playback to view";
  Background& play = *playback.play;
  const std::string connect = playback.at.connect();
  ASSERT_EQ(test::run_command(kClients + "/arsim-view " + connect +
                                  " --headless --spheres --frames 3 --size 320x240 --save " + tmp.file("view"),
                              out),
            0)
      << out;
  const io::Image img = io::read_png(tmp.file("view/frame_000002.png"));
  ASSERT_EQ(img.width, 320);
  ASSERT_EQ(img.height, 240);
  int background = 0, fluid = 0, box = 0;
  for (std::size_t i = 0; i + 2 < img.data8.size(); i += 3) {
    const int r = img.data8[i], g = img.data8[i + 1], b = img.data8[i + 2];
    if (r < 30 && g < 30 && b < 35) ++background;
    if (b > 80 && b > r + 60 && b > g + 30) ++fluid;  // shades of the fluid's blue
    if (r > 100 && r > g + 30 && g > b + 30) ++box;   // the rigid box's orange
  }
  const int pixels = img.width * img.height;
  EXPECT_LT(background, pixels * 85 / 100) << "the room's walls are drawn";
  EXPECT_GT(fluid, 1000) << "the fluid block (20 cm, 1.3 m ahead) is in view";
  EXPECT_GT(box, 50) << "and the 10 cm box beside it";
  EXPECT_TRUE(contains(out, "drew 3 frames")) << out;

  // The objects as objects: the box as its mesh (its surface from the registry), the fluid as a blue-tinted
  // surface the room shows through.
  ASSERT_EQ(test::run_command(kClients + "/arsim-view " + connect + " --headless --frames 3 --size 320x240 --save " +
                                  tmp.file("objects"),
                              out),
            0)
      << out;
  const io::Image obj = io::read_png(tmp.file("objects/frame_000002.png"));
  int tinted = 0, box_mesh = 0;
  for (std::size_t i = 0; i + 2 < obj.data8.size(); i += 3) {
    const int r = obj.data8[i], g = obj.data8[i + 1], b = obj.data8[i + 2];
    if (b > r + 20 && b >= g) ++tinted;
    if (r > 100 && r > g + 30 && g > b + 30) ++box_mesh;
  }
  EXPECT_GT(tinted, 1000) << "the fluid block";
  EXPECT_GT(box_mesh, 50) << "the box";
  EXPECT_EQ(play.stop(SIGINT), 0) << play.output();
}

// The viewer's own window (GLFW on an X server: Xvfb here, with Mesa's GLX)
// draws what the headless one does.
TEST(StreamCli, TheViewerWindowDrawsTheSceneOnAnXServer) {
  std::string out;
  if (test::run_command("command -v xvfb-run", out) != 0)
    GTEST_SKIP() << "xvfb-run is not installed (deploy/setup.sh installs xvfb)";
  test::TempDir tmp;
  const auto playback = serve_weightless_recording(tmp);
  ASSERT_TRUE(playback.play) << "no playback to view";
  Background& play = *playback.play;
  ASSERT_EQ(test::run_command("xvfb-run -a -s '-screen 0 800x600x24' " + kClients + "/arsim-view " + playback.at.connect() +
                                  " --spheres --frames 3 --size 320x240 --save " + tmp.file("win"),
                              out),
            0)
      << out;
  const io::Image img = io::read_png(tmp.file("win/frame_000002.png"));
  ASSERT_EQ(img.width, 320);
  ASSERT_EQ(img.height, 240);
  int fluid = 0, lit = 0;
  for (std::size_t i = 0; i + 2 < img.data8.size(); i += 3) {
    const int r = img.data8[i], g = img.data8[i + 1], b = img.data8[i + 2];
    if (b > 80 && b > r + 60 && b > g + 30) ++fluid;
    if (r + g + b > 200) ++lit;
  }
  EXPECT_GT(fluid, 1000) << "the fluid block";
  EXPECT_GT(lit, 5000) << "the room";
  EXPECT_EQ(play.stop(SIGINT), 0) << play.output();
}
#endif

// A relay forwards the stream and the commands: viewers behind it join (the
// snapshot request goes through to the server) and get every frame.
TEST(StreamCli, ViewersBehindARelayJoinAndReceiveFrames) {
  test::TempDir tmp;
  wire::StreamServerOptions so;
  so.stream_endpoint = so.command_endpoint = "tcp://127.0.0.1:*";
  wire::StreamServer server(so);
  v1::StreamHeader h;
  h.set_source("synthetic:relayed");
  server.publish(wire::Topic::Header, h.SerializeAsString());
  const std::string up_command_port = server.command_endpoint().substr(server.command_endpoint().rfind(':') + 1);
  Background relay(kClients + "/arsim-relay --connect " + server.stream_endpoint().substr(6) + " --command-port " +
                       up_command_port + " --listen-stream-port 0 --listen-command-port 0",
                   tmp.file("relay.log"));
  zmq::context_t ctx(1);
  const auto down = wait_for_server(ctx, relay, 30s);
  ASSERT_TRUE(down);
  std::atomic<bool> stop{false};
  std::thread frames([&] {
    for (uint64_t s = 1; !stop.load(); ++s) {
      v1::Frame f;
      f.set_sequence(s);
      server.publish(wire::Topic::State, f.SerializeAsString());
      // The next once the server's network thread has sent this one: its
      // queue of frames drops the oldest when full, and every frame is to
      // arrive here. The 10 ms between them is the stream's frame rate.
      wait_until([&] { return published(server, "state") >= s || stop.load(); }, 10s, 1ms);
      std::this_thread::sleep_for(10ms);
    }
  });
  std::vector<std::unique_ptr<wire::StreamClient>> viewers;
  std::vector<v1::Snapshot> snaps;
  wire::CommandClient commands(ctx, at(*down));
  for (int i = 0; i < 3; ++i) {
    viewers.push_back(std::make_unique<wire::StreamClient>(ctx, at(*down)));
    snaps.push_back(viewers.back()->join(commands));
    EXPECT_EQ(snaps.back().header().source(), "synthetic:relayed");
  }
  for (std::size_t i = 0; i < viewers.size(); ++i) {
    std::vector<uint64_t> seqs;
    const auto end = std::chrono::steady_clock::now() + 5s;
    while (seqs.size() < 20 && std::chrono::steady_clock::now() < end)
      if (auto m = viewers[i]->receive(100); m && m->topic == wire::Topic::State) {
        v1::Frame f;
        f.ParseFromString(m->payload);
        seqs.push_back(f.sequence());
      }
    ASSERT_EQ(seqs.size(), 20u) << "viewer " << i;
    EXPECT_GT(seqs.front(), snaps[i].last_frame().sequence());
    for (std::size_t k = 1; k < seqs.size(); ++k) EXPECT_EQ(seqs[k], seqs[k - 1] + 1);
  }
  stop.store(true);
  frames.join();
  EXPECT_EQ(relay.stop(SIGINT, 10s), 0) << relay.output();
}
