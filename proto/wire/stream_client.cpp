#include "wire/stream_client.h"

#include <google/protobuf/io/coded_stream.h>

#include <random>
#include <stdexcept>

namespace arsim::wire {
namespace {

void apply_curve(zmq::socket_t& s, const ClientOptions& o) {
  if (o.curve_key_file.empty() && o.server_key_file.empty()) return;
  if (o.curve_key_file.empty() || o.server_key_file.empty())
    throw std::runtime_error("CURVE needs both this client's key file and the server's public key file");
  make_curve_client(s, read_curve_keys(o.curve_key_file), read_curve_keys(o.server_key_file).public_key);
}

}  // namespace

ClientOptions client_options(const std::string& host, int stream_port, int command_port) {
  ClientOptions o;
  o.stream_endpoint = tcp_endpoint(host, stream_port);
  if (o.stream_endpoint.rfind("tcp://", 0) != 0)
    throw std::invalid_argument("'" + host + "': connect to HOST or HOST:PORT (the stream and its commands are two TCP ports)");
  // The command socket listens on the given port, or on the one after a port named in host.
  const auto colon = o.stream_endpoint.rfind(':');
  const std::string base = o.stream_endpoint.substr(0, colon + 1);
  const int port = std::stoi(o.stream_endpoint.substr(colon + 1));
  o.command_endpoint = base + std::to_string(port == stream_port ? command_port : port + 1);
  return o;
}

CommandClient::CommandClient(zmq::context_t& context, const ClientOptions& options)
    : socket_(context, zmq::socket_type::dealer), endpoint_(options.command_endpoint) {
  std::random_device rd;
  next_id_ = (uint64_t(rd()) << 32 | rd()) & 0x7fffffffffffull;  // ids of different clients rarely meet
  socket_.set(zmq::sockopt::linger, 0);
  apply_curve(socket_, options);
  try {
    socket_.connect(endpoint_);
  } catch (const zmq::error_t& e) {
    throw std::runtime_error("command endpoint " + endpoint_ + ": " + e.what());
  }
}

v1::Reply CommandClient::request(v1::Command command, int timeout_ms) {
  const uint64_t id = ++next_id_;
  command.set_request_id(id);
  const std::string bytes = command.SerializeAsString();
  if (!socket_.send(zmq::buffer(bytes), zmq::send_flags::dontwait))
    throw std::runtime_error("command endpoint " + endpoint_ + ": not connected (the command could not be queued)");
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
  for (;;) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0) break;
    zmq::pollitem_t item{socket_.handle(), 0, ZMQ_POLLIN, 0};
    if (zmq::poll(&item, 1, left) == 0) break;
    zmq::message_t msg;
    if (!socket_.recv(msg, zmq::recv_flags::dontwait)) continue;
    v1::Reply r;
    if (!r.ParseFromArray(msg.data(), int(msg.size())))
      throw std::runtime_error("command endpoint " + endpoint_ + ": the reply is not an arsim.v1.Reply");
    if (r.request_id() == id || r.request_id() == 0) return r;  // 0: the server could not read our id
    // A late reply to an earlier request that timed out: skip it.
  }
  throw std::runtime_error("no reply from " + endpoint_ + " within " + std::to_string(timeout_ms) +
                           " ms (is arsim-server running there, and are the CURVE keys right?)");
}

StreamClient::StreamClient(zmq::context_t& context, const ClientOptions& options, const std::vector<Topic>& topics)
    : socket_(context, zmq::socket_type::sub) {
  socket_.set(zmq::sockopt::linger, 0);
  socket_.set(zmq::sockopt::rcvhwm, options.receive_high_water_mark);
  apply_curve(socket_, options);
  for (Topic t : topics) {
    // The topic frame is matched as a prefix: subscribe to the exact name.
    socket_.set(zmq::sockopt::subscribe, std::string(topic_name(t)));
  }
  try {
    socket_.connect(options.stream_endpoint);
  } catch (const zmq::error_t& e) {
    throw std::runtime_error("stream endpoint " + options.stream_endpoint + ": " + e.what());
  }
}

std::optional<Received> StreamClient::receive_raw(int timeout_ms) {
  zmq::pollitem_t item{socket_.handle(), 0, ZMQ_POLLIN, 0};
  if (zmq::poll(&item, 1, std::chrono::milliseconds(timeout_ms)) == 0) return std::nullopt;
  for (;;) {
    std::vector<zmq::message_t> frames;
    if (!zmq::recv_multipart(socket_, std::back_inserter(frames), zmq::recv_flags::dontwait)) return std::nullopt;
    const uint64_t now = unix_time_ns();
    // Not two frames, or a topic newer than this client (subscriptions match
    // prefixes): skip it and take what else has arrived.
    if (frames.size() != 2) continue;
    const auto topic = topic_from_name(frames[0].to_string_view());
    if (!topic) continue;
    return Received{*topic, frames[1].to_string(), now};
  }
}

v1::Snapshot StreamClient::join(CommandClient& commands, int timeout_ms, int settle_ms) {
  // A subscription takes effect once the server has heard of it: wait for the
  // first message (frames come many a second) so that nothing published after
  // the snapshot is missed, but not for ever (a server with nothing to send).
  if (auto first = receive_raw(settle_ms)) early_.push_back(std::move(*first));
  v1::Command c;
  c.mutable_snapshot();
  const v1::Reply r = commands.request(c, timeout_ms);
  if (!r.ok()) throw std::runtime_error("snapshot refused: " + r.error().message());
  const v1::Snapshot& s = r.snapshot();
  if (s.header().protocol_major() != kProtocolMajor && s.header().protocol_major() != 0)
    throw std::runtime_error("the server speaks protocol " + std::to_string(s.header().protocol_major()) +
                             ", this client " + std::to_string(kProtocolMajor));
  snapshot_frame_ = s.has_last_frame() ? s.last_frame().sequence() : 0;
  snapshot_mesh_ = s.mesh_sequence();
  joined_ = true;
  return s;
}

namespace {
// Field 1 (the sequence of Frame and MeshUpdate) without parsing the rest.
uint64_t leading_sequence(const std::string& payload) {
  google::protobuf::io::CodedInputStream in(reinterpret_cast<const uint8_t*>(payload.data()), int(payload.size()));
  uint64_t v = 0;
  if (in.ReadTag() == ((1u << 3) | 0u) && in.ReadVarint64(&v)) return v;
  return 0;
}
}  // namespace

bool StreamClient::already_held(const Received& r) {
  if (!joined_) return false;
  if (r.topic == Topic::State && !frames_newer_) {
    if (leading_sequence(r.payload) <= snapshot_frame_) return true;
    frames_newer_ = true;
  }
  if (r.topic == Topic::Mesh && !mesh_newer_) {
    if (leading_sequence(r.payload) <= snapshot_mesh_) return true;
    mesh_newer_ = true;
  }
  return false;
}

std::optional<Received> StreamClient::receive(int timeout_ms) {
  while (!early_.empty()) {
    Received r = std::move(early_.front());
    early_.erase(early_.begin());
    if (!already_held(r)) return r;
  }
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
  for (;;) {
    int left = timeout_ms < 0 ? -1
                              : int(std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now()).count());
    if (timeout_ms >= 0 && left < 0) left = 0;
    auto r = receive_raw(left);
    if (!r) return std::nullopt;
    if (!already_held(*r)) return r;
  }
}

}  // namespace arsim::wire
