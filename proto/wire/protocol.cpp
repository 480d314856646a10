#include "wire/protocol.h"

#include <unistd.h>

#include <chrono>
#include <stdexcept>

namespace arsim::wire {

std::string_view topic_name(Topic t) {
  switch (t) {
    case Topic::Header: return "header";
    case Topic::State: return "state";
    case Topic::Mesh: return "mesh";
    case Topic::Video: return "video";
    case Topic::Stats: return "stats";
    case Topic::Objects: return "objects";
  }
  return "?";
}

std::optional<Topic> topic_from_name(std::string_view name) {
  for (Topic t : kAllTopics)
    if (topic_name(t) == name) return t;
  return std::nullopt;
}

std::string_view topic_message_type(Topic t) {
  switch (t) {
    case Topic::Header: return "arsim.v1.StreamHeader";
    case Topic::State: return "arsim.v1.Frame";
    case Topic::Mesh: return "arsim.v1.MeshUpdate";
    case Topic::Video: return "arsim.v1.VideoPacket";
    case Topic::Stats: return "arsim.v1.Stats";
    case Topic::Objects: return "arsim.v1.ObjectRegistry";
  }
  return "?";
}

std::string tcp_endpoint(const std::string& host, int default_port) {
  if (host.empty()) throw std::invalid_argument("empty host name");
  if (host.find("://") != std::string::npos) return host;  // already an endpoint (tcp://, ipc://, inproc://)
  // HOST, HOST:PORT, [IPV6] or [IPV6]:PORT.
  std::size_t colon = std::string::npos;
  if (host[0] == '[') {
    const auto close = host.find(']');
    if (close == std::string::npos) throw std::invalid_argument("'" + host + "': missing ']' after the IPv6 address");
    if (close + 1 < host.size()) {
      if (host[close + 1] != ':') throw std::invalid_argument("'" + host + "': expected ':PORT' after ']'");
      colon = close + 1;
    }
  } else {
    colon = host.find(':');
    if (colon != std::string::npos && host.find(':', colon + 1) != std::string::npos)
      throw std::invalid_argument("'" + host + "': write an IPv6 address in brackets, e.g. [::1]:7700");
  }
  if (colon == std::string::npos) return "tcp://" + host + ":" + std::to_string(default_port);
  const std::string port = host.substr(colon + 1);
  if (port.empty() || port.size() > 5 || port.find_first_not_of("0123456789") != std::string::npos ||
      std::stoul(port) == 0 || std::stoul(port) > 65535)
    throw std::invalid_argument("'" + host + "': the port after ':' is not a number in 1-65535");
  return "tcp://" + host;
}

std::string bind_endpoint(const std::string& address, int port) {
  return "tcp://" + address + ":" + (port == 0 ? std::string("*") : std::to_string(port));
}

std::string listening_line(const std::string& stream_endpoint, const std::string& command_endpoint) {
  // "tcp://HOST:PORT" -> HOST, PORT; nothing for other transports.
  auto split = [](const std::string& ep, std::string& host, std::string& port) {
    const auto colon = ep.rfind(':');
    if (ep.rfind("tcp://", 0) != 0 || colon == std::string::npos || colon < 6) return false;
    host = ep.substr(6, colon - 6);
    port = ep.substr(colon + 1);
    return !port.empty() && port.find_first_not_of("0123456789") == std::string::npos;
  };
  std::string host, port, command_host, command_port;
  if (!split(stream_endpoint, host, port) || !split(command_endpoint, command_host, command_port) ||
      host != command_host)
    return "stream: " + stream_endpoint + " (commands on " + command_endpoint + ")";
  std::string connect = host;
  if (host == "0.0.0.0" || host == "[::]" || host == "*") {
    // Every interface: a viewer elsewhere names this machine.
    char name[256] = {};
    connect = ::gethostname(name, sizeof name - 1) == 0 && name[0] ? name : "THIS-HOST";
  }
  std::string line = "stream: " + stream_endpoint + " (commands on " + command_port +
                     "); connect a viewer with: arsim-view --connect " + connect + ":" + port;
  if (std::stoul(command_port) != std::stoul(port) + 1) line += " --command-port " + command_port;
  return line;
}

uint64_t unix_time_ns() {
  return uint64_t(
      std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch()).count());
}

}  // namespace arsim::wire
