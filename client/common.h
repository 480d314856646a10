#pragma once
// What the client programs share: the --connect/CURVE options and parsing
// of "x,y,z" values.
#include <CLI/CLI.hpp>
#include <atomic>
#include <csignal>
#include <string>
#include <vector>

#include "wire/stream_client.h"

namespace arsim::client {

// Set by SIGINT/SIGTERM once stop_on_signals() ran: the programs finish
// cleanly (a recording gets its summary) instead of dying mid-write.
inline std::atomic<bool> g_stop{false};
inline void stop_on_signals() {
  auto handler = [](int) { g_stop.store(true); };
  std::signal(SIGINT, handler);
  std::signal(SIGTERM, handler);
}

struct ConnectFlags {
  std::string host = "127.0.0.1";
  int stream_port = wire::kDefaultStreamPort;
  int command_port = wire::kDefaultCommandPort;
  std::string key_file, server_key_file;
  int timeout_ms = 5000;
  CLI::Option* command_port_flag = nullptr;

  void add_to(CLI::App& app) {
    app.add_option("--connect", host, "server (or relay) host, HOST or HOST:STREAM_PORT (default 127.0.0.1)");
    app.add_option("--stream-port", stream_port, "the server's stream port (default 7700)");
    command_port_flag = app.add_option("--command-port", command_port,
                                       "the server's command port (default 7701, or the one after a port in --connect)")
                            ->check(CLI::Range(1, 65535));
    app.add_option("--key", key_file, "CURVE: this client's key file (arsim-keys generate), with --server-key");
    app.add_option("--server-key", server_key_file, "CURVE: the server's public key file (.pub)");
    app.add_option("--timeout", timeout_ms, "milliseconds to wait for the server (default 5000)");
  }
  wire::ClientOptions options() const {
    wire::ClientOptions o = wire::client_options(host, stream_port, command_port);
    // Named, the command port wins over the one after a port in --connect: a
    // server bound to any free ports (port 0) gets two unrelated ones.
    if (command_port_flag && command_port_flag->count() > 0)
      o.command_endpoint = o.stream_endpoint.substr(0, o.stream_endpoint.rfind(':') + 1) + std::to_string(command_port);
    o.curve_key_file = key_file;
    o.server_key_file = server_key_file;
    return o;
  }
};

// "1,2,3" -> {1, 2, 3}; throws CLI::ValidationError naming the flag.
inline std::vector<float> parse_floats(const std::string& flag, const std::string& text, std::size_t n) {
  std::vector<float> out;
  std::size_t pos = 0;
  while (pos <= text.size()) {
    const auto comma = text.find(',', pos);
    const std::string item = text.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos);
    try {
      std::size_t used = 0;
      out.push_back(std::stof(item, &used));
      if (used != item.size()) throw std::invalid_argument(item);
    } catch (const std::exception&) {
      throw CLI::ValidationError(flag, "'" + item + "' is not a number");
    }
    if (comma == std::string::npos) break;
    pos = comma + 1;
  }
  if (out.size() != n) throw CLI::ValidationError(flag, "expected " + std::to_string(n) + " comma-separated numbers");
  return out;
}

}  // namespace arsim::client
