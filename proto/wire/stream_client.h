#pragma once
// The client end of the stream, for every program in client/: a SUB socket
// that joins by the Clone pattern (subscribe, then ask for a snapshot, then
// take only what is newer), and a DEALER socket for commands.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <zmq.hpp>
#include <zmq_addon.hpp>

#include "arsim.pb.h"
#include "wire/curve.h"
#include "wire/protocol.h"

namespace arsim::wire {

struct ClientOptions {
  std::string stream_endpoint = "tcp://127.0.0.1:7700";
  std::string command_endpoint = "tcp://127.0.0.1:7701";
  // CURVE: this client's key file (NAME.key) and the server's public key
  // file (.pub); both or neither.
  std::string curve_key_file;
  std::string server_key_file;
  int receive_high_water_mark = 8;
};

// --connect HOST[:PORT] with the stream port; the command port is the next one
// unless given.
ClientOptions client_options(const std::string& host, int stream_port = kDefaultStreamPort,
                             int command_port = kDefaultCommandPort);

class CommandClient {
 public:
  CommandClient(zmq::context_t& context, const ClientOptions& options);
  // Sends the command (its request_id set here) and waits for its reply;
  // throws std::runtime_error naming the endpoint when none comes in time.
  v1::Reply request(v1::Command command, int timeout_ms = 5000);

 private:
  zmq::socket_t socket_;
  std::string endpoint_;
  uint64_t next_id_;
};

struct Received {
  Topic topic;
  std::string payload;       // one message of the topic's type
  uint64_t receive_time_ns;  // unix_time_ns() when it arrived
};

class StreamClient {
 public:
  StreamClient(zmq::context_t& context, const ClientOptions& options,
               const std::vector<Topic>& topics = {std::begin(kAllTopics), std::end(kAllTopics)});
  // The Clone pattern: waits until the subscription carries messages (or
  // settle_ms passes), asks for a snapshot and returns it; later receive()
  // calls skip frames and mesh updates it already holds.
  v1::Snapshot join(CommandClient& commands, int timeout_ms = 5000, int settle_ms = 300);
  // The next message, or nullopt after timeout_ms (-1: wait for ever).
  std::optional<Received> receive(int timeout_ms);

 private:
  std::optional<Received> receive_raw(int timeout_ms);
  bool already_held(const Received& r);
  zmq::socket_t socket_;
  std::vector<Received> early_;  // what arrived while joining
  uint64_t snapshot_frame_ = 0, snapshot_mesh_ = 0;
  bool joined_ = false;
  bool frames_newer_ = false, mesh_newer_ = false;  // once one newer arrived, all later are
};

}  // namespace arsim::wire
