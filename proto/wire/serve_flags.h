#pragma once
// The command-line flags of every program that serves the stream
// (arsim-server, arsim-play, arsim-relay): where its two sockets bind, and
// CURVE with an allowlist. Header-only, for programs that use CLI11.
#include <CLI/CLI.hpp>
#include <stdexcept>
#include <string>

#include "wire/protocol.h"
#include "wire/stream_server.h"

namespace arsim::wire {

struct ServeFlags {
  std::string bind = "127.0.0.1";
  int stream_port = kDefaultStreamPort, command_port = kDefaultCommandPort;
  std::string curve_key_file, allow_dir;

  // `prefix` names the ports "--PREFIXstream-port" and "--PREFIXcommand-port"
  // (a relay also connects, with --stream-port of its own); `curve` adds
  // --curve-key and --allow.
  void add_to(CLI::App& app, const std::string& prefix = "", bool curve = true) {
    app.add_option("--bind", bind, "address the stream and command sockets bind (default 127.0.0.1; 0.0.0.0 = every interface)");
    app.add_option("--" + prefix + "stream-port", stream_port, "the stream's port (default 7700; 0 = any free one)")
        ->check(CLI::Range(0, 65535));
    app.add_option("--" + prefix + "command-port", command_port, "the command port (default 7701; 0 = any free one)")
        ->check(CLI::Range(0, 65535));
    if (!curve) return;
    app.add_option("--curve-key", curve_key_file, "CURVE: this server's key file (arsim-keys), with --allow");
    app.add_option("--allow", allow_dir, "CURVE: folder of the public keys (.pub) of the clients admitted");
  }

  // Throws std::invalid_argument naming the flags where they do not go together.
  void check() const {
    if (curve_key_file.empty() != allow_dir.empty())
      throw std::invalid_argument("--curve-key and --allow go together (CURVE without an allowlist admits anyone)");
  }

  StreamServerOptions options() const {
    check();
    StreamServerOptions o;
    o.stream_endpoint = bind_endpoint(bind, stream_port);
    o.command_endpoint = bind_endpoint(bind, command_port);
    o.curve_key_file = curve_key_file;
    o.allow_dir = allow_dir;
    return o;
  }
};

}  // namespace arsim::wire
