// arsim-record: records a live stream from the client side into an MCAP
// file that arsim-play serves again. It joins like any viewer (the Clone
// pattern), so the file starts with the header, the registry and the whole
// fused mesh as of joining, then every message received, bytes unchanged.
#include <spdlog/spdlog.h>

#include <atomic>
#include <iostream>

#include "common.h"
#include "wire/recording.h"

int main(int argc, char** argv) {
  CLI::App app{"arsim-record: record an arsim stream (server or relay) to an MCAP file"};
  arsim::client::ConnectFlags connect;
  connect.add_to(app);
  std::string file, compression = "zstd";
  int frames = 0;
  double duration = 0;
  app.add_option("file", file, "the MCAP file to write")->required();
  app.add_option("--frames", frames, "stop after this many state frames (0 = until Ctrl-C)");
  app.add_option("--duration", duration, "stop after this many seconds (0 = until Ctrl-C)");
  app.add_option("--compression", compression, "chunk compression: zstd, lz4 or none")
      ->check(CLI::IsMember({"zstd", "lz4", "none"}));
  CLI11_PARSE(app, argc, argv);
  arsim::client::stop_on_signals();
  namespace wire = arsim::wire;
  try {
    zmq::context_t ctx(1);
    const auto options = connect.options();
    wire::CommandClient commands(ctx, options);
    wire::StreamClient stream(ctx, options);
    const arsim::v1::Snapshot snap = stream.join(commands, connect.timeout_ms);
    const auto c = compression == "zstd" ? arsim::mcap::Compression::Zstd
                   : compression == "lz4" ? arsim::mcap::Compression::Lz4
                                          : arsim::mcap::Compression::None;
    wire::StreamRecorder rec(file, c);
    const uint64_t t0 = wire::unix_time_ns();
    rec.write(wire::Topic::Header, snap.header().SerializeAsString(), t0);
    arsim::v1::ObjectRegistry reg;
    *reg.mutable_objects() = snap.objects();
    rec.write(wire::Topic::Objects, reg.SerializeAsString(), t0);
    if (!snap.mesh().empty()) {
      arsim::v1::MeshUpdate mesh;
      mesh.set_sequence(snap.mesh_sequence());
      mesh.set_chunk_size(snap.mesh_chunk_size());
      *mesh.mutable_chunks() = snap.mesh();
      rec.write(wire::Topic::Mesh, mesh.SerializeAsString(), t0);
    }
    spdlog::info("recording {} ({} mesh chunks, {} objects at joining) to {}", options.stream_endpoint,
                 snap.mesh_size(), snap.objects_size(), file);
    int got_frames = 0;
    while (!arsim::client::g_stop.load()) {
      if (duration > 0 && double(wire::unix_time_ns() - t0) * 1e-9 >= duration) break;
      auto m = stream.receive(200);
      if (!m) continue;
      const bool frame = m->topic == wire::Topic::State;
      rec.write(m->topic, std::move(m->payload), m->receive_time_ns);
      if (frame && frames > 0 && ++got_frames >= frames) break;
    }
    rec.close();
    std::cout << "recorded " << rec.written() << " messages to " << file << "\n";
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "arsim-record: " << e.what() << "\n";
    return 1;
  }
}
