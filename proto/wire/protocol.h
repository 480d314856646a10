#pragma once
// What both ends of the stream agree on besides the schema (arsim.proto): the
// protocol version, the topics and the default endpoints.
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

namespace arsim::wire {

// A major change is one old clients cannot read; minor changes only add.
constexpr uint32_t kProtocolMajor = 1;
constexpr uint32_t kProtocolMinor = 1;  // 1: object surfaces in the registry, the fluid spacing in the header

constexpr int kDefaultStreamPort = 7700;
constexpr int kDefaultCommandPort = 7701;
constexpr const char* kDefaultBindAddress = "127.0.0.1";

// Each PUB message is two frames: the topic, then one serialised message of
// the topic's type. Subscribers filter on the topic frame.
enum class Topic { Header, State, Mesh, Video, Stats, Objects };
constexpr Topic kAllTopics[] = {Topic::Header, Topic::State, Topic::Mesh, Topic::Video, Topic::Stats, Topic::Objects};

std::string_view topic_name(Topic t);                    // "header", "state", ...
std::optional<Topic> topic_from_name(std::string_view);  // nullopt for an unknown name
// The protobuf message type (full name) that a topic carries.
std::string_view topic_message_type(Topic t);

// "tcp://HOST:PORT" from a host that may carry its own ":PORT".
std::string tcp_endpoint(const std::string& host, int default_port);

// The endpoint a server binds: "tcp://ADDRESS:PORT", port 0 meaning any free one.
std::string bind_endpoint(const std::string& address, int port);

// What a server (arsim-server, arsim-play, arsim-relay) prints once bound,
// from the endpoints as bound (any free port resolved), so a user knows where
// to point a viewer and a test reads the ports back:
//   stream: tcp://127.0.0.1:45123 (commands on 45124); connect a viewer with: arsim-view --connect 127.0.0.1:45123
// (with " --command-port N" when the command port is not the next one).
std::string listening_line(const std::string& stream_endpoint, const std::string& command_endpoint);

// Nanoseconds since the Unix epoch (the clock frames are stamped with).
uint64_t unix_time_ns();

}  // namespace arsim::wire
