// The stream's endpoints with real ZeroMQ sockets on loopback: any free ports
// bound and read back, fan-out to several viewers, late joiners, a stalled
// subscriber, garbage on the command port, CURVE with an allowlist.
#include <gtest/gtest.h>

#include <chrono>
#include <cstring>
#include <filesystem>
#include <functional>
#include <random>
#include <thread>

#include "wait_until.h"
#include "wire/stream_client.h"
#include "wire/stream_server.h"

using namespace arsim;
using namespace std::chrono_literals;
using test::wait_until;
using wire::Topic;

namespace {

wire::StreamServerOptions loopback() {
  wire::StreamServerOptions o;
  o.stream_endpoint = "tcp://127.0.0.1:*";
  o.command_endpoint = "tcp://127.0.0.1:*";
  return o;
}

wire::ClientOptions client_of(const wire::StreamServer& s) {
  wire::ClientOptions o;
  o.stream_endpoint = s.stream_endpoint();
  o.command_endpoint = s.command_endpoint();
  o.receive_high_water_mark = 1000;
  return o;
}

std::string frame(uint64_t seq, std::size_t particle_bytes = 0) {
  v1::Frame f;
  f.set_sequence(seq);
  f.set_source_time(double(seq) / 30.0);
  f.mutable_particles()->set_positions(std::string(particle_bytes, char(seq)));
  return f.SerializeAsString();
}

v1::MeshChunk chunk(int x, const std::string& tris) {
  v1::MeshChunk c;
  c.set_x(x);
  c.set_vertices(std::string(36, 'v'));
  c.set_indices(tris);
  return c;
}

// Receives until `pred` holds or the time runs out.
template <class Pred>
void receive_until(wire::StreamClient& c, std::chrono::milliseconds limit, Pred pred) {
  const auto end = std::chrono::steady_clock::now() + limit;
  while (std::chrono::steady_clock::now() < end) {
    auto m = c.receive(50);
    if (m && pred(*m)) return;
  }
}

uint64_t sequence_of(const wire::Received& r) {
  v1::Frame f;
  f.ParseFromString(r.payload);
  return f.sequence();
}

uint64_t published(const wire::StreamServer& server, const std::string& topic) {
  const auto c = server.counters();
  return c.published.count(topic) ? c.published.at(topic) : 0;
}

// Messages of the topic the server has sent or dropped: all those published
// once it equals their number (none is waiting in its queue).
uint64_t handled(const wire::StreamServer& server, const std::string& topic) {
  const auto c = server.counters();
  return (c.published.count(topic) ? c.published.at(topic) : 0) + (c.dropped.count(topic) ? c.dropped.at(topic) : 0);
}

// A subscription takes effect once the server has heard of it, and until then
// the server sends that subscriber nothing: publishes stats (which no
// snapshot holds) until each of `ready` says it has received something. They
// go out before what is published after them, so a subscriber skips stats
// until its first frame.
bool subscribed(wire::StreamServer& server, const std::vector<std::function<bool()>>& ready) {
  std::vector<bool> got(ready.size(), false);
  return wait_until(
      [&] {
        server.publish(Topic::Stats, v1::Stats().SerializeAsString());
        bool all = true;
        for (std::size_t i = 0; i < ready.size(); ++i) {
          if (!got[i]) got[i] = ready[i]();
          all = all && got[i];
        }
        return all;
      },
      10s, 2ms);  // paced as frames are in SeveralViewersEachReceiveEveryFrame, and for the same reason
}

}  // namespace

// Port "*" binds any free one; both endpoints read back as bound, and the line
// servers print once bound says how a viewer connects to them.
TEST(Stream, EphemeralPortsAreReadBackAndToldAsAViewerConnects) {
  wire::StreamServer server(loopback());
  for (const std::string& ep : {server.stream_endpoint(), server.command_endpoint()}) {
    ASSERT_EQ(ep.rfind("tcp://127.0.0.1:", 0), 0u) << ep;
    EXPECT_GT(std::stoi(ep.substr(16)), 0) << ep;
  }
  const std::string port = server.stream_endpoint().substr(16), command = server.command_endpoint().substr(16);
  const std::string hint = "arsim-view --connect 127.0.0.1:" + port;
  EXPECT_EQ(wire::listening_line(server.stream_endpoint(), server.command_endpoint()),
            "stream: " + server.stream_endpoint() + " (commands on " + command + "); connect a viewer with: " + hint +
                (std::stoi(command) == std::stoi(port) + 1 ? "" : " --command-port " + command));
  EXPECT_EQ(wire::listening_line("tcp://127.0.0.1:7700", "tcp://127.0.0.1:7701"),
            "stream: tcp://127.0.0.1:7700 (commands on 7701); connect a viewer with: arsim-view --connect 127.0.0.1:7700");
}

TEST(Stream, SeveralViewersEachReceiveEveryFrame) {
  wire::StreamServer server(loopback());
  zmq::context_t ctx(1);
  std::vector<std::unique_ptr<wire::StreamClient>> viewers;
  std::vector<std::function<bool()>> ready;
  for (int i = 0; i < 4; ++i) {
    viewers.push_back(std::make_unique<wire::StreamClient>(ctx, client_of(server)));
    ready.push_back([v = viewers.back().get()] { return v->receive(10).has_value(); });
  }
  ASSERT_TRUE(subscribed(server, ready));
  for (uint64_t s = 1; s <= 100; ++s) {
    // The pace, not an ordering: a PUB socket learns how far each subscriber
    // has read only every millisecond or so, and sent faster than that the
    // four messages of its high-water mark fill even for one that keeps up.
    std::this_thread::sleep_for(2ms);
    server.publish(Topic::State, frame(s, 10000));
    // Sent before the next is queued: the server's queue drops the oldest
    // frame when full, which a busy machine would otherwise make happen.
    ASSERT_TRUE(wait_until([&] { return handled(server, "state") >= s; }, 10s, 1ms));
  }
  for (auto& v : viewers) {
    std::vector<uint64_t> got;
    receive_until(*v, 3s, [&](const wire::Received& r) {
      if (got.empty() && r.topic == Topic::Stats) return false;  // what subscribed() sent
      EXPECT_EQ(r.topic, Topic::State);
      got.push_back(sequence_of(r));
      return got.size() == 100;
    });
    ASSERT_EQ(got.size(), 100u);
    for (std::size_t i = 0; i < got.size(); ++i) EXPECT_EQ(got[i], i + 1);
  }
  EXPECT_EQ(server.counters().published.at("state"), 100u);
}

TEST(Stream, ALateJoinerGetsTheSnapshotThenOnlyNewerUpdates) {
  wire::StreamServer server(loopback());
  v1::StreamHeader h;
  h.set_protocol_major(wire::kProtocolMajor);
  h.set_source("synthetic:room");
  server.publish(Topic::Header, h.SerializeAsString());
  v1::ObjectRegistry reg;
  reg.add_objects()->set_name("box");
  server.publish(Topic::Objects, reg.SerializeAsString());
  v1::MeshUpdate m1;
  m1.set_sequence(1);
  m1.set_chunk_size(0.5f);
  *m1.add_chunks() = chunk(0, "aaaa");
  *m1.add_chunks() = chunk(1, "bbbb");
  *m1.add_chunks() = chunk(2, "cccc");
  server.publish(Topic::Mesh, m1.SerializeAsString());
  v1::MeshUpdate m2;  // chunk 1 changes, chunk 2 loses its surface
  m2.set_sequence(2);
  m2.set_chunk_size(0.5f);
  *m2.add_chunks() = chunk(1, "BBBB");
  m2.add_chunks()->set_x(2);
  server.publish(Topic::Mesh, m2.SerializeAsString());
  for (uint64_t s = 1; s <= 20; ++s) server.publish(Topic::State, frame(s));

  // Frames keep coming while the client joins, as from a live server (5 ms
  // apart: its frame rate). Each waits for the network thread to have sent
  // those before: its queue drops the oldest frame when full, and "nothing
  // missed" below is about the client, not that queue.
  std::atomic<bool> stop{false};
  std::thread producer([&] {
    for (uint64_t s = 21; !stop.load(); ++s) {
      server.publish(Topic::State, frame(s));
      if (s == 40) {
        v1::MeshUpdate m3;
        m3.set_sequence(3);
        *m3.add_chunks() = chunk(5, "ffff");
        server.publish(Topic::Mesh, m3.SerializeAsString());
      }
      wait_until([&] { return handled(server, "state") >= s || stop.load(); }, 10s, 1ms);
      std::this_thread::sleep_for(5ms);
    }
  });
  zmq::context_t ctx(1);
  wire::CommandClient commands(ctx, client_of(server));
  // The client joins a stream under way: once the server has sent frames past the first 20.
  v1::Command ask;
  ask.mutable_snapshot();
  EXPECT_TRUE(wait_until([&] { return commands.request(ask).snapshot().last_frame().sequence() > 20; }, 10s));
  wire::StreamClient late(ctx, client_of(server));
  // Joining waits for the subscription to carry a frame (they come every few
  // ms), so that the update of mesh 3 cannot fall between snapshot and subscription.
  const v1::Snapshot snap = late.join(commands, 5000, 10000);
  EXPECT_EQ(snap.header().source(), "synthetic:room");
  ASSERT_EQ(snap.objects_size(), 1);
  EXPECT_EQ(snap.objects(0).name(), "box");
  ASSERT_TRUE(snap.has_last_frame());
  const uint64_t snap_seq = snap.last_frame().sequence();
  EXPECT_GE(snap_seq, 20u);
  // The mesh is the sum of its updates: chunk 0 as first sent, 1 as changed, 2 gone.
  std::map<int, std::string> mesh;
  for (const auto& c : snap.mesh()) mesh[c.x()] = c.indices();
  EXPECT_EQ(mesh[0], "aaaa");
  EXPECT_EQ(mesh[1], "BBBB");
  EXPECT_EQ(mesh.count(2), 0u);
  std::vector<uint64_t> seqs;
  bool mesh3 = snap.mesh_sequence() >= 3;
  receive_until(late, 3s, [&](const wire::Received& r) {
    if (r.topic == Topic::State) seqs.push_back(sequence_of(r));
    if (r.topic == Topic::Mesh) {
      v1::MeshUpdate u;
      u.ParseFromString(r.payload);
      EXPECT_GT(u.sequence(), snap.mesh_sequence());
      mesh3 = true;
    }
    return seqs.size() >= 30 && mesh3;
  });
  stop.store(true);
  producer.join();
  ASSERT_GE(seqs.size(), 30u);
  EXPECT_GT(seqs.front(), snap_seq);  // nothing the snapshot already held
  for (std::size_t i = 1; i < seqs.size(); ++i) EXPECT_EQ(seqs[i], seqs[i - 1] + 1);  // and nothing missed
  EXPECT_TRUE(mesh3);
}

// Frames of a 100k-particle fluid (600 kB) at 60 Hz for 2 s: a subscriber
// that never reads must not slow the server down.
TEST(Stream, AStalledSubscriberDoesNotChangeThePublishRate) {
  auto run = [](bool with_stalled) {
    wire::StreamServer server(loopback());
    zmq::context_t ctx(1);
    wire::StreamClient healthy(ctx, client_of(server));
    zmq::socket_t stalled(ctx, zmq::socket_type::sub);
    std::vector<std::function<bool()>> ready = {[&] { return healthy.receive(10).has_value(); }};
    if (with_stalled) {
      stalled.set(zmq::sockopt::rcvhwm, 1);
      stalled.set(zmq::sockopt::rcvbuf, 4096);
      stalled.set(zmq::sockopt::subscribe, "");
      stalled.connect(server.stream_endpoint());
      // One small message read, to know it is subscribed; then it never reads again.
      ready.push_back([&] {
        zmq::pollitem_t item{stalled.handle(), 0, ZMQ_POLLIN, 0};
        if (zmq::poll(&item, 1, 10ms) == 0) return false;
        std::vector<zmq::message_t> frames;
        return bool(zmq::recv_multipart(stalled, std::back_inserter(frames), zmq::recv_flags::dontwait));
      });
    }
    EXPECT_TRUE(subscribed(server, ready));
    std::atomic<int> received{0};
    std::atomic<bool> done{false};
    std::thread reader([&] {
      while (!done.load())
        if (auto m = healthy.receive(20); m && m->topic == Topic::State) ++received;
    });
    // 60 Hz is the scenario: a server producing frames at its own pace.
    const auto t0 = std::chrono::steady_clock::now();
    for (int i = 1; i <= 120; ++i) {
      server.publish(Topic::State, frame(uint64_t(i), 600000));
      std::this_thread::sleep_until(t0 + i * std::chrono::microseconds(16667));
    }
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    // Then the frames on their way reach the healthy viewer (or the time runs out).
    wait_until([&] { return handled(server, "state") == 120 && received.load() >= int(published(server, "state")); }, 5s);
    done.store(true);
    reader.join();
    const auto c = server.counters();
    return std::make_tuple(double(c.published.at("state")) / seconds, received.load(),
                           c.dropped.count("state") ? c.dropped.at("state") : 0);
  };
  const auto [rate_alone, got_alone, dropped_alone] = run(false);
  const auto [rate_stalled, got_stalled, dropped_stalled] = run(true);
  EXPECT_NEAR(rate_stalled / rate_alone, 1.0, 0.05) << rate_alone << " vs " << rate_stalled << " frames/s";
  EXPECT_EQ(dropped_alone, 0u);
  EXPECT_EQ(dropped_stalled, 0u);  // the server queued nothing behind the stalled client
  EXPECT_GE(got_alone, 114);       // the healthy viewer keeps up in both
  EXPECT_GE(got_stalled, 114);
}

TEST(Stream, GarbageAndOversizedCommandsLeaveTheServerServing) {
  auto opts = loopback();
  opts.max_command_bytes = 1 << 20;
  wire::StreamServer server(opts);
  zmq::context_t ctx(1);
  wire::StreamClient viewer(ctx, client_of(server));

  zmq::socket_t raw(ctx, zmq::socket_type::dealer);
  raw.set(zmq::sockopt::linger, 0);
  raw.connect(server.command_endpoint());
  auto reply_to_raw = [&]() -> std::optional<v1::Reply> {
    zmq::pollitem_t item{raw.handle(), 0, ZMQ_POLLIN, 0};
    if (zmq::poll(&item, 1, 2000ms) == 0) return std::nullopt;
    zmq::message_t m;
    (void)raw.recv(m);
    v1::Reply r;
    EXPECT_TRUE(r.ParseFromArray(m.data(), int(m.size())));
    return r;
  };
  std::mt19937 rng(7);
  std::string junk(300, '\0');
  for (char& ch : junk) ch = char(rng());
  raw.send(zmq::buffer(junk));
  auto r = reply_to_raw();
  ASSERT_TRUE(r);
  EXPECT_FALSE(r->ok());
  EXPECT_NE(r->error().message().find("not an arsim.v1.Command"), std::string::npos) << r->error().message();
  // Frames before the last are taken for routing (proxies, REQ), and come back with the reply.
  raw.send(zmq::str_buffer("route"), zmq::send_flags::sndmore);
  raw.send(zmq::str_buffer("b"));
  {
    zmq::pollitem_t item{raw.handle(), 0, ZMQ_POLLIN, 0};
    ASSERT_EQ(zmq::poll(&item, 1, 2000ms), 1);
    std::vector<zmq::message_t> back;
    ASSERT_TRUE(zmq::recv_multipart(raw, std::back_inserter(back)));
    ASSERT_EQ(back.size(), 2u);
    EXPECT_EQ(back[0].to_string(), "route");
    v1::Reply rr;
    ASSERT_TRUE(rr.ParseFromArray(back[1].data(), int(back[1].size())));
    EXPECT_NE(rr.error().message().find("not an arsim.v1.Command"), std::string::npos);
  }
  // More frames than any route needs.
  for (int i = 0; i < 12; ++i) raw.send(zmq::str_buffer("x"), zmq::send_flags::sndmore);
  raw.send(zmq::str_buffer("y"));
  {
    zmq::pollitem_t item{raw.handle(), 0, ZMQ_POLLIN, 0};
    ASSERT_EQ(zmq::poll(&item, 1, 2000ms), 1);
    std::vector<zmq::message_t> back;
    ASSERT_TRUE(zmq::recv_multipart(raw, std::back_inserter(back)));
    v1::Reply rr;
    ASSERT_TRUE(rr.ParseFromArray(back.back().data(), int(back.back().size())));
    EXPECT_NE(rr.error().message().find("frames: expected one"), std::string::npos) << rr.error().message();
  }
  // A command of no known action (as from a newer client).
  v1::Command empty;
  empty.set_request_id(42);
  raw.send(zmq::buffer(empty.SerializeAsString()));
  r = reply_to_raw();
  ASSERT_TRUE(r);
  EXPECT_EQ(r->request_id(), 42u);
  EXPECT_EQ(r->error().field(), "action");

  // Over ZMQ_MAXMSGSIZE: ZeroMQ drops the sender's connection; nobody else notices.
  zmq::socket_t big(ctx, zmq::socket_type::dealer);
  big.set(zmq::sockopt::linger, 0);
  zmq::socket_t big_events(ctx, zmq::socket_type::pair);
  ASSERT_EQ(zmq_socket_monitor(big.handle(), "inproc://big-events", ZMQ_EVENT_DISCONNECTED), 0);
  big_events.connect("inproc://big-events");
  big.connect(server.command_endpoint());
  big.send(zmq::buffer(std::string(8 << 20, 'x')));
  const bool dropped = wait_until(
      [&] {
        std::vector<zmq::message_t> event;  // [event id and value][endpoint]
        if (!zmq::recv_multipart(big_events, std::back_inserter(event), zmq::recv_flags::dontwait)) return false;
        uint16_t id = 0;
        if (!event.empty() && event[0].size() >= sizeof id) std::memcpy(&id, event[0].data(), sizeof id);
        return id == ZMQ_EVENT_DISCONNECTED;
      },
      10s);
  EXPECT_TRUE(dropped) << "the server kept the connection of an oversized message's sender";
  zmq_socket_monitor(big.handle(), nullptr, 0);

  wire::CommandClient good(ctx, client_of(server));
  v1::Command snap;
  snap.mutable_snapshot();
  EXPECT_TRUE(good.request(snap).ok());
  // The viewer still gets frames (published until one arrives: nothing says
  // when its subscription reached the server).
  bool got = false;
  uint64_t seq = 0;
  wait_until(
      [&] {
        server.publish(Topic::State, frame(++seq));
        auto m = viewer.receive(50);
        return got = m && m->topic == Topic::State;
      },
      2s, 0ms);
  EXPECT_TRUE(got);
  EXPECT_EQ(server.counters().malformed, 4u);
  // Commands the pipeline must carry out wait for it, in order.
  v1::Command spawn;
  spawn.mutable_reset();
  std::thread asker([&] {
    wire::CommandClient c(ctx, client_of(server));
    const auto reply = c.request(spawn, 3000);
    EXPECT_FALSE(reply.ok());
    EXPECT_EQ(reply.error().message(), "not now");
  });
  std::vector<wire::PendingCommand> pending;
  wait_until([&] { return !(pending = server.take_commands()).empty(); }, 3s);
  ASSERT_EQ(pending.size(), 1u);
  EXPECT_TRUE(pending[0].command.has_reset());
  server.refuse(pending[0], "", "not now");
  asker.join();
}

TEST(Stream, CurveAdmitsListedKeysOnlyAndEncrypts) {
  const std::string dir = std::filesystem::temp_directory_path() / ("arsim-curve-" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir + "/allowed");
  wire::write_curve_keys(dir, "server", wire::generate_curve_keys());
  wire::write_curve_keys(dir, "alice", wire::generate_curve_keys());
  wire::write_curve_keys(dir, "mallory", wire::generate_curve_keys());
  std::filesystem::copy_file(dir + "/alice.pub", dir + "/allowed/alice.pub");
  auto opts = loopback();
  opts.curve_key_file = dir + "/server.key";
  opts.allow_dir = dir + "/allowed";
  wire::StreamServer server(opts);
  zmq::context_t ctx(1);
  auto as = [&](const std::string& who) {
    auto o = client_of(server);
    o.curve_key_file = dir + "/" + who + ".key";
    o.server_key_file = dir + "/server.pub";
    return o;
  };
  v1::Command snap;
  snap.mutable_snapshot();
  wire::CommandClient alice(ctx, as("alice"));
  EXPECT_TRUE(alice.request(snap, 3000).ok());
  wire::StreamClient alice_view(ctx, as("alice"));
  wire::StreamClient mallory_view(ctx, as("mallory"));
  wire::CommandClient mallory(ctx, as("mallory"));
  EXPECT_THROW(mallory.request(snap, 1000), std::runtime_error);
  // Frames keep coming; the CURVE handshake (and ZAP) takes a moment.
  int alice_got = 0, mallory_got = 0;
  uint64_t s = 0;
  wait_until(
      [&] {
        server.publish(Topic::State, frame(++s));
        if (alice_view.receive(20)) ++alice_got;
        if (mallory_view.receive(0)) ++mallory_got;
        return alice_got >= 20;
      },
      10s, 0ms);
  EXPECT_EQ(alice_got, 20);
  EXPECT_EQ(mallory_got, 0);
  // Mallory's command and stream connections, each refused once its handshake reached ZAP.
  EXPECT_TRUE(wait_until([&] { return server.counters().auth_refused >= 2; }, 10s)) << server.counters().auth_refused;
  // A client without CURVE is not let in either.
  wire::CommandClient plain(ctx, client_of(server));
  EXPECT_THROW(plain.request(snap, 500), std::runtime_error);
  std::filesystem::remove_all(dir);
}
