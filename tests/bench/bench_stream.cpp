// arsim-bench-stream: what the stream costs per frame, measured over real
// ZeroMQ sockets on loopback: bytes a frame (and a particle) and the
// serialisation + transport latency from a frame's particles being ready on
// the server to a client holding them decoded, for float32, fixed16 and
// fixed16-zstd positions. Writes a Markdown table and JSON.
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <fstream>
#include <iostream>
#include <random>
#include <thread>

#include "wire/particle_codec.h"
#include "wire/stream_client.h"
#include "wire/stream_server.h"

namespace {

using namespace arsim;

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, std::size_t(q * double(v.size() - 1) + 0.5))];
}

struct Result {
  int particles;
  std::string encoding;
  double bytes_per_frame, bytes_per_particle;
  double encode_ms, decode_ms, latency_median_ms, latency_p95_ms;
  int frames_sent, frames_received;
};

Result run(int n, v1::ParticleEncoding encoding, int frames, double hz) {
  // A 4 m room with the particles in objects of 1000 (a fluid is one object;
  // many objects is the harder case for the runs). Each object is a block of
  // 10 x 10 x 10 particles 1 cm apart, shaken by up to 2 mm, placed anywhere
  // in the room: particles of an object lie together, as a solver keeps them,
  // which is what fixed16-zstd's differences use.
  wire::Box room;
  for (int a = 0; a < 3; ++a) room.min[a] = -2.0f, room.max[a] = 2.0f;
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> anywhere(-1.9f, 1.9f), shake(-0.002f, 0.002f);
  std::vector<float> xyz(3 * std::size_t(n));
  float origin[3] = {0, 0, 0};
  for (int k = 0; k < n; ++k) {
    if (k % 1000 == 0)
      for (float& o : origin) o = anywhere(rng);
    const int j = k % 1000, cell[3] = {j % 10, (j / 10) % 10, j / 100};
    for (int a = 0; a < 3; ++a) xyz[3 * std::size_t(k) + std::size_t(a)] = origin[a] + 0.01f * float(cell[a]) + shake(rng);
  }

  wire::StreamServerOptions so;
  so.stream_endpoint = so.command_endpoint = "tcp://127.0.0.1:*";
  wire::StreamServer server(so);
  zmq::context_t ctx(1);
  wire::ClientOptions co;
  co.stream_endpoint = server.stream_endpoint();
  co.command_endpoint = server.command_endpoint();
  wire::StreamClient client(ctx, co, {wire::Topic::Stats, wire::Topic::State});
  // Frames sent before the subscription reaches the server are not sent at
  // all: stats (which the receiver skips) go out until one has arrived.
  const auto warm_end = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (std::chrono::steady_clock::now() < warm_end) {
    server.publish(wire::Topic::Stats, v1::Stats().SerializeAsString());
    if (client.receive(10)) break;
  }

  std::vector<double> latency, decode;
  std::atomic<bool> done{false};
  std::atomic<int> received{0};
  std::thread receiver([&] {
    while (!done.load()) {
      auto m = client.receive(50);
      if (!m || m->topic != wire::Topic::State) continue;
      const auto t0 = std::chrono::steady_clock::now();
      v1::Frame f;
      f.ParseFromString(m->payload);
      const std::vector<float> back = wire::decode_positions(f.particles());
      const uint64_t now = wire::unix_time_ns();
      decode.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
      latency.push_back(double(now - f.capture_time_ns()) * 1e-6);
      ++received;
      if (back.size() != xyz.size()) std::cerr << "bench-stream: decoded the wrong size\n";
    }
  });
  std::vector<double> encode;
  std::size_t bytes = 0;
  const auto start = std::chrono::steady_clock::now();
  for (int i = 0; i < frames; ++i) {
    std::this_thread::sleep_until(start + std::chrono::microseconds(int64_t(1e6 * i / hz)));
    const uint64_t ready = wire::unix_time_ns();
    const auto t0 = std::chrono::steady_clock::now();
    v1::Frame f;
    f.set_sequence(uint64_t(i + 1));
    f.set_capture_time_ns(ready);
    auto* p = f.mutable_particles();
    wire::RunBuilder runs;
    for (int k = 0; k < n; ++k) runs.add(uint32_t(k / 1000), v1::OBJECT_KIND_FLUID, false);
    runs.finish(*p);
    wire::encode_positions(xyz.data(), std::size_t(n), nullptr, encoding, room, *p);
    std::string bytes_out = f.SerializeAsString();
    encode.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    bytes = bytes_out.size();
    server.publish(wire::Topic::State, std::move(bytes_out));
  }
  // Until every frame has arrived or is known lost (dropped by the server's
  // queue); a frame lost at a high-water mark ends the wait by the deadline.
  const auto drain_end = std::chrono::steady_clock::now() + std::chrono::seconds(2);
  while (std::chrono::steady_clock::now() < drain_end) {
    const auto c = server.counters();
    const uint64_t dropped = c.dropped.count("state") ? c.dropped.at("state") : 0;
    if (uint64_t(received.load()) + dropped >= uint64_t(frames)) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  done.store(true);
  receiver.join();
  Result r;
  r.particles = n;
  r.encoding = encoding == v1::PARTICLE_ENCODING_FIXED16        ? "fixed16"
               : encoding == v1::PARTICLE_ENCODING_FIXED16_ZSTD ? "fixed16-zstd"
                                                                : "float32";
  r.bytes_per_frame = double(bytes);
  r.bytes_per_particle = double(bytes) / n;
  r.encode_ms = percentile(encode, 0.5);
  r.decode_ms = percentile(decode, 0.5);
  r.latency_median_ms = percentile(latency, 0.5);
  r.latency_p95_ms = percentile(latency, 0.95);
  r.frames_sent = frames;
  r.frames_received = int(latency.size());
  return r;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"arsim-bench-stream: bytes and latency of the particle stream on loopback"};
  std::vector<int> sizes = {10000, 100000, 1000000};
  int frames = 60;
  double hz = 30;
  std::string json_file, md_file;
  app.add_option("--particles", sizes, "particle counts")->delimiter(',');
  app.add_option("--frames", frames, "frames per case");
  app.add_option("--rate", hz, "frames per second sent");
  app.add_option("--json", json_file, "write the results as JSON");
  app.add_option("--markdown", md_file, "write the results as a Markdown table");
  CLI11_PARSE(app, argc, argv);
  std::vector<Result> results;
  for (int n : sizes)
    for (auto e : {v1::PARTICLE_ENCODING_FLOAT32, v1::PARTICLE_ENCODING_FIXED16, v1::PARTICLE_ENCODING_FIXED16_ZSTD})
      results.push_back(run(n, e, frames, hz));
  std::ostringstream md;
  md << "| particles | encoding | bytes/frame | bytes/particle | encode ms | decode ms | latency median ms | p95 ms | received |\n"
        "|---|---|---|---|---|---|---|---|---|\n";
  nlohmann::json j = nlohmann::json::array();
  for (const auto& r : results) {
    char line[300];
    std::snprintf(line, sizeof line, "| %d | %s | %.0f | %.2f | %.2f | %.2f | %.2f | %.2f | %d/%d |\n", r.particles,
                  r.encoding.c_str(), r.bytes_per_frame, r.bytes_per_particle, r.encode_ms, r.decode_ms,
                  r.latency_median_ms, r.latency_p95_ms, r.frames_received, r.frames_sent);
    md << line;
    j.push_back({{"particles", r.particles}, {"encoding", r.encoding}, {"bytes_per_frame", r.bytes_per_frame},
                 {"bytes_per_particle", r.bytes_per_particle}, {"encode_ms", r.encode_ms}, {"decode_ms", r.decode_ms},
                 {"latency_median_ms", r.latency_median_ms}, {"latency_p95_ms", r.latency_p95_ms},
                 {"frames_received", r.frames_received}, {"frames_sent", r.frames_sent}});
  }
  std::cout << md.str();
  if (!json_file.empty()) std::ofstream(json_file) << j.dump(2) << "\n";
  if (!md_file.empty()) std::ofstream(md_file) << md.str();
  return 0;
}
