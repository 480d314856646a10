#pragma once
// The server end of the stream, shared by arsim-server and arsim-play: a PUB
// socket for the topics and a ROUTER socket for commands, both served by one
// network thread, so whatever produces messages never waits on the network.
//
// Late joiners follow the Clone pattern of the ZeroMQ guide: they subscribe,
// then ask for a snapshot on the command socket; the network thread answers
// it at once from what it has published (header, registry, the fused mesh as
// the sum of its updates, the last frame), and the client drops updates the
// snapshot already holds by their sequence numbers.
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <tuple>
#include <vector>

#include <zmq.hpp>
#include <zmq_addon.hpp>

#include "arsim.pb.h"
#include "wire/curve.h"
#include "wire/protocol.h"

namespace arsim::wire {

struct StreamServerOptions {
  // A port of "*" binds an ephemeral one (see stream_endpoint()).
  std::string stream_endpoint = "tcp://127.0.0.1:7700";
  std::string command_endpoint = "tcp://127.0.0.1:7701";
  // Per subscriber, in messages: a stalled client loses frames, the server
  // does not wait for it.
  int send_high_water_mark = 4;
  // Larger command messages are refused by ZeroMQ (the sender is disconnected).
  int64_t max_command_bytes = 4 << 20;
  // Commands waiting for the pipeline; beyond, a client is told the server is busy.
  std::size_t command_queue = 64;
  // Messages of a droppable topic (state, video, stats) waiting for the
  // network thread; beyond, the oldest is dropped and counted.
  std::size_t publish_queue = 2;
  // CURVE: the server's key file (NAME.key) and the folder of admitted
  // clients' public keys; both or neither.
  std::string curve_key_file;
  std::string allow_dir;
};

struct StreamCounters {
  std::map<std::string, uint64_t> published, dropped;  // per topic
  uint64_t commands = 0;         // well-formed commands received
  uint64_t malformed = 0;        // messages on the command socket that were not commands
  uint64_t busy = 0;             // refused because the pipeline's queue was full
  uint64_t snapshots = 0;
  uint64_t auth_refused = 0;     // connections with an unlisted key
};

// A command the pipeline must carry out; answer it with StreamServer::reply.
struct PendingCommand {
  // The routing frames the reply goes back with: the client's identity, and
  // more where proxies (arsim-relay) or a REQ socket's delimiter came between.
  std::vector<std::string> envelope;
  v1::Command command;
};

class StreamServer {
 public:
  explicit StreamServer(StreamServerOptions options);  // binds both sockets; throws naming the endpoint
  ~StreamServer();
  StreamServer(const StreamServer&) = delete;
  StreamServer& operator=(const StreamServer&) = delete;

  // Thread-safe, never blocks. payload is one serialised message of the
  // topic's type (protocol.h); the header, mesh and objects topics, which the
  // snapshot is built from, are never dropped.
  void publish(Topic topic, std::string payload);
  // Commands received since the last call, in arrival order (snapshot
  // requests and malformed messages are answered by the network thread).
  std::vector<PendingCommand> take_commands();
  void reply(const PendingCommand& to, const v1::Reply& reply);
  // Convenience: an error reply naming the field.
  void refuse(const PendingCommand& to, const std::string& field, const std::string& message);

  StreamCounters counters() const;
  const std::string& stream_endpoint() const { return stream_endpoint_; }   // as bound (ephemeral port resolved)
  const std::string& command_endpoint() const { return command_endpoint_; }

 private:
  struct Outgoing {
    Topic topic;
    std::string payload;
  };
  struct OutgoingReply {
    std::vector<std::string> envelope;
    std::string payload;
  };
  void serve();
  void wake();
  void send_published(std::deque<Outgoing>& batch);
  void on_command_message(std::vector<zmq::message_t>& frames);
  void send_reply(const std::vector<std::string>& envelope, const std::string& payload);
  void remember(Topic topic, const std::string& payload);  // the snapshot's state
  v1::Snapshot snapshot() const;

  StreamServerOptions options_;
  zmq::context_t context_;
  std::unique_ptr<ZapHandler> zap_;
  zmq::socket_t pub_, router_;
  std::string stream_endpoint_, command_endpoint_;
  int wake_fd_ = -1;

  mutable std::mutex mutex_;  // guards the queues and counters below
  std::deque<Outgoing> outgoing_;
  std::deque<OutgoingReply> replies_;
  std::vector<PendingCommand> commands_;
  StreamCounters counters_;

  // Network thread only: what the snapshot is built from.
  std::string header_, objects_;
  std::shared_ptr<const std::string> last_frame_;
  std::map<std::tuple<int, int, int>, v1::MeshChunk> mesh_;
  float mesh_chunk_size_ = 0;
  uint64_t mesh_sequence_ = 0;

  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace arsim::wire
