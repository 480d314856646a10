// arsim-play: serves a recording on the same endpoints as arsim-server, at
// the pace it was recorded (or --speed times it), so every client works on
// it unchanged; late joiners get their snapshot as from a live server.
// Messages go out byte for byte as recorded.
#include <spdlog/spdlog.h>

#include <atomic>
#include <chrono>
#include <iostream>
#include <thread>

#include "common.h"
#include "wire/recording.h"
#include "wire/serve_flags.h"
#include "wire/stream_server.h"

int main(int argc, char** argv) {
  CLI::App app{"arsim-play: serve an arsim recording (MCAP) as a live stream"};
  std::string file;
  double speed = 1.0, seek = 0.0, wait_s = 0.0;
  bool loop = false;
  arsim::wire::ServeFlags serve;
  app.add_option("file", file, "the recording")->required()->check(CLI::ExistingFile);
  app.add_option("--speed", speed, "playback speed (1 = as recorded; 0 = as fast as possible)")->check(CLI::NonNegativeNumber);
  app.add_option("--seek", seek, "start this many seconds into the recording")->check(CLI::NonNegativeNumber);
  app.add_flag("--loop", loop, "start over at the end");
  app.add_option("--wait", wait_s, "seconds to wait before playing (for subscribers to connect)")->check(CLI::NonNegativeNumber);
  serve.add_to(app);
  CLI11_PARSE(app, argc, argv);
  arsim::client::stop_on_signals();
  namespace wire = arsim::wire;
  try {
    const arsim::mcap::Reader reader(file);
    if (reader.truncated())
      spdlog::warn("{} is incomplete ({}); playing its {} complete messages", file, reader.truncation_reason(),
                   reader.message_count());
    wire::StreamServerOptions o = serve.options();
    o.publish_queue = 64;  // a recording is not dropped on the way out (subscribers still lose frames at their HWM)
    wire::StreamServer server(o);
    spdlog::info("playing {} ({:.1f} s, {} messages)", file, double(reader.end_time() - reader.start_time()) * 1e-9,
                 reader.message_count());
    spdlog::info("{}", wire::listening_line(server.stream_endpoint(), server.command_endpoint()));
    const auto refuse_commands = [&] {
      for (const auto& pc : server.take_commands())
        server.refuse(pc, "", "this is a playback of " + file + ": it takes no commands but snapshots");
    };
    for (double t = 0; t < wait_s && !arsim::client::g_stop.load(); t += 0.05) {
      refuse_commands();
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    const uint64_t start_ns = reader.start_time() + uint64_t(seek * 1e9);
    uint64_t sent = 0;
    do {
      // What precedes the seek point and later messages build on (header,
      // registry, mesh) goes out first, at once.
      if (start_ns > reader.start_time())
        wire::read_recording(reader, [&](const wire::RecordedMessage& m) {
          if (m.log_time_ns >= start_ns) return false;
          if (m.topic == wire::Topic::Header || m.topic == wire::Topic::Objects || m.topic == wire::Topic::Mesh)
            server.publish(m.topic, m.payload);
          return !arsim::client::g_stop.load();
        });
      const auto wall0 = std::chrono::steady_clock::now();
      wire::read_recording(
          reader,
          [&](const wire::RecordedMessage& m) {
            if (speed > 0) {
              const auto due = wall0 + std::chrono::nanoseconds(uint64_t(double(m.log_time_ns - start_ns) / speed));
              while (std::chrono::steady_clock::now() < due && !arsim::client::g_stop.load()) {
                refuse_commands();
                std::this_thread::sleep_until(std::min(due, std::chrono::steady_clock::now() + std::chrono::milliseconds(20)));
              }
            }
            refuse_commands();
            server.publish(m.topic, m.payload);
            ++sent;
            return !arsim::client::g_stop.load();
          },
          start_ns);
    } while (loop && !arsim::client::g_stop.load());
    // Let the last messages leave before the sockets close.
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    std::cout << "played " << sent << " messages from " << file << "\n";
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "arsim-play: " << e.what() << "\n";
    return 1;
  }
}
