#include "wire/stream_server.h"

#include <spdlog/spdlog.h>
#include <sys/eventfd.h>
#include <unistd.h>

#include <stdexcept>

namespace arsim::wire {
namespace {

bool droppable(Topic t) { return t == Topic::State || t == Topic::Video || t == Topic::Stats; }

// A message that owns its payload without copying it (the I/O thread frees it).
zmq::message_t owning_message(std::shared_ptr<const std::string> payload) {
  auto* holder = new std::shared_ptr<const std::string>(std::move(payload));
  return zmq::message_t(
      const_cast<char*>((*holder)->data()), (*holder)->size(),
      [](void*, void* hint) { delete static_cast<std::shared_ptr<const std::string>*>(hint); }, holder);
}

std::string bound_endpoint(zmq::socket_t& s, const std::string& asked, const char* what) {
  try {
    s.bind(asked);
  } catch (const zmq::error_t& e) {
    throw std::runtime_error(std::string(what) + " " + asked + ": cannot bind: " + e.what());
  }
  return s.get(zmq::sockopt::last_endpoint);
}

// Malformed input is logged, but a flood of it must not flood the log.
bool worth_logging(uint64_t n) { return n <= 10 || n % 1000 == 0; }

}  // namespace

StreamServer::StreamServer(StreamServerOptions options)
    : options_(std::move(options)),
      context_(1),
      pub_(context_, zmq::socket_type::pub),
      router_(context_, zmq::socket_type::router) {
  if (options_.curve_key_file.empty() != options_.allow_dir.empty())
    throw std::runtime_error("CURVE needs both the server's key file and the folder of admitted client keys");
  for (auto* s : {&pub_, &router_}) s->set(zmq::sockopt::linger, 0);
  pub_.set(zmq::sockopt::sndhwm, options_.send_high_water_mark);
  router_.set(zmq::sockopt::maxmsgsize, options_.max_command_bytes);
  if (!options_.curve_key_file.empty()) {
    const CurveKeys keys = read_curve_keys(options_.curve_key_file);
    zap_ = std::make_unique<ZapHandler>(context_, options_.allow_dir);
    make_curve_server(pub_, keys);
    make_curve_server(router_, keys);
  }
  stream_endpoint_ = bound_endpoint(pub_, options_.stream_endpoint, "stream");
  command_endpoint_ = bound_endpoint(router_, options_.command_endpoint, "command");
  wake_fd_ = ::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (wake_fd_ < 0) throw std::runtime_error("eventfd failed");
  thread_ = std::thread([this] { serve(); });
}

StreamServer::~StreamServer() {
  stop_.store(true);
  wake();
  thread_.join();
  ::close(wake_fd_);
}

void StreamServer::wake() {
  const uint64_t one = 1;
  [[maybe_unused]] auto n = ::write(wake_fd_, &one, sizeof one);
}

void StreamServer::publish(Topic topic, std::string payload) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (droppable(topic)) {
      std::size_t queued = 0;
      for (const auto& o : outgoing_) queued += o.topic == topic;
      if (queued >= options_.publish_queue) {
        for (auto it = outgoing_.begin(); it != outgoing_.end(); ++it)
          if (it->topic == topic) {
            outgoing_.erase(it);
            break;
          }
        ++counters_.dropped[std::string(topic_name(topic))];
      }
    }
    outgoing_.push_back({topic, std::move(payload)});
  }
  wake();
}

std::vector<PendingCommand> StreamServer::take_commands() {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<PendingCommand> out;
  out.swap(commands_);
  return out;
}

void StreamServer::reply(const PendingCommand& to, const v1::Reply& r) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    replies_.push_back({to.envelope, r.SerializeAsString()});
  }
  wake();
}

void StreamServer::refuse(const PendingCommand& to, const std::string& field, const std::string& message) {
  v1::Reply r;
  r.set_request_id(to.command.request_id());
  r.set_ok(false);
  r.mutable_error()->set_field(field);
  r.mutable_error()->set_message(message);
  reply(to, r);
}

StreamCounters StreamServer::counters() const {
  std::lock_guard<std::mutex> lock(mutex_);
  StreamCounters c = counters_;
  if (zap_) c.auth_refused = zap_->refused();
  return c;
}

void StreamServer::serve() {
  zmq::pollitem_t items[2] = {{router_.handle(), 0, ZMQ_POLLIN, 0}, {nullptr, wake_fd_, ZMQ_POLLIN, 0}};
  while (!stop_.load()) {
    try {
      zmq::poll(items, 2, std::chrono::milliseconds(200));
    } catch (const zmq::error_t& e) {
      if (e.num() == EINTR) continue;
      spdlog::error("stream: poll failed: {}", e.what());
      continue;
    }
    if (items[1].revents & ZMQ_POLLIN) {
      uint64_t n;
      [[maybe_unused]] auto r = ::read(wake_fd_, &n, sizeof n);
    }
    std::deque<Outgoing> batch;
    std::deque<OutgoingReply> replies;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      batch.swap(outgoing_);
      replies.swap(replies_);
    }
    for (auto& r : replies) send_reply(r.envelope, r.payload);
    send_published(batch);
    // Drain the command socket without waiting (a burst is served in one go).
    for (int i = 0; i < 256; ++i) {
      std::vector<zmq::message_t> frames;
      zmq::recv_result_t got;
      try {
        got = zmq::recv_multipart(router_, std::back_inserter(frames), zmq::recv_flags::dontwait);
      } catch (const zmq::error_t& e) {
        spdlog::warn("command socket: {}", e.what());
        break;
      }
      if (!got) break;
      on_command_message(frames);
    }
  }
}

void StreamServer::send_published(std::deque<Outgoing>& batch) {
  for (auto& o : batch) {
    remember(o.topic, o.payload);
    const std::string_view name = topic_name(o.topic);
    auto payload = std::make_shared<const std::string>(std::move(o.payload));
    if (o.topic == Topic::State) last_frame_ = payload;
    try {
      // PUB never blocks: at a subscriber's high-water mark ZeroMQ drops for that subscriber.
      pub_.send(zmq::buffer(name), zmq::send_flags::sndmore | zmq::send_flags::dontwait);
      pub_.send(owning_message(payload), zmq::send_flags::dontwait);
    } catch (const zmq::error_t& e) {
      spdlog::warn("stream: send of {} failed: {}", name, e.what());
      continue;
    }
    std::lock_guard<std::mutex> lock(mutex_);
    ++counters_.published[std::string(name)];
  }
}

void StreamServer::remember(Topic topic, const std::string& payload) {
  switch (topic) {
    case Topic::Header: header_ = payload; break;
    case Topic::Objects: objects_ = payload; break;
    case Topic::Mesh: {
      v1::MeshUpdate u;
      if (!u.ParseFromString(payload)) {
        spdlog::error("stream: a mesh update to publish does not parse; the snapshot's mesh may be stale");
        return;
      }
      mesh_chunk_size_ = u.chunk_size();
      mesh_sequence_ = u.sequence();
      for (auto& c : *u.mutable_chunks()) {
        const auto key = std::make_tuple(c.x(), c.y(), c.z());
        if (c.indices().empty()) mesh_.erase(key);
        else mesh_[key] = std::move(c);
      }
      break;
    }
    default: break;
  }
}

v1::Snapshot StreamServer::snapshot() const {
  v1::Snapshot s;
  s.mutable_header()->ParseFromString(header_);
  v1::ObjectRegistry reg;
  if (reg.ParseFromString(objects_)) *s.mutable_objects() = reg.objects();
  s.set_mesh_chunk_size(mesh_chunk_size_);
  s.set_mesh_sequence(mesh_sequence_);
  for (const auto& [key, chunk] : mesh_) *s.add_mesh() = chunk;
  if (last_frame_) s.mutable_last_frame()->ParseFromString(*last_frame_);
  return s;
}

void StreamServer::send_reply(const std::vector<std::string>& envelope, const std::string& payload) {
  try {
    for (const auto& frame : envelope) router_.send(zmq::buffer(frame), zmq::send_flags::sndmore | zmq::send_flags::dontwait);
    router_.send(zmq::buffer(payload), zmq::send_flags::dontwait);
  } catch (const zmq::error_t& e) {
    // A client that left (or stopped reading) costs nothing but this line.
    spdlog::debug("reply not sent: {}", e.what());
  }
}

void StreamServer::on_command_message(std::vector<zmq::message_t>& frames) {
  // [routing frames...][command]: the client's identity (ROUTER), those of
  // proxies in between, a REQ socket's empty delimiter; the reply retraces them.
  constexpr std::size_t kMaxEnvelope = 8;
  if (frames.size() < 2) return;  // nothing after the identity: nothing to answer
  PendingCommand pc;
  const std::size_t n_env = std::min(frames.size() - 1, kMaxEnvelope);
  for (std::size_t i = 0; i < n_env; ++i) pc.envelope.push_back(frames[i].to_string());
  v1::Reply r;
  r.set_ok(false);
  auto refuse_now = [&](const std::string& field, const std::string& why) {
    r.mutable_error()->set_field(field);
    r.mutable_error()->set_message(why);
    send_reply(pc.envelope, r.SerializeAsString());
  };
  auto count_malformed = [&] {
    std::lock_guard<std::mutex> lock(mutex_);
    return ++counters_.malformed;
  };
  if (frames.size() - 1 > kMaxEnvelope) {
    const uint64_t n = count_malformed();
    if (worth_logging(n)) spdlog::warn("command socket: a message of {} frames ({} so far)", frames.size(), n);
    refuse_now("", "a message of " + std::to_string(frames.size()) + " frames: expected one holding an arsim.v1.Command");
    return;
  }
  const zmq::message_t& body = frames.back();
  if (!pc.command.ParseFromArray(body.data(), int(body.size()))) {
    const uint64_t n = count_malformed();
    if (worth_logging(n)) spdlog::warn("command socket: {} bytes that are not an arsim.v1.Command ({} so far)", body.size(), n);
    refuse_now("", "not an arsim.v1.Command (" + std::to_string(body.size()) + " bytes that do not parse)");
    return;
  }
  r.set_request_id(pc.command.request_id());
  if (pc.command.action_case() == v1::Command::ACTION_NOT_SET) {
    count_malformed();
    refuse_now("action", "no action set, or one this server (protocol " + std::to_string(kProtocolMajor) + "." +
                             std::to_string(kProtocolMinor) + ") does not know");
    return;
  }
  if (pc.command.has_snapshot()) {
    r.set_ok(true);
    *r.mutable_snapshot() = snapshot();
    *r.mutable_objects() = r.snapshot().objects();
    {
      std::lock_guard<std::mutex> lock(mutex_);
      ++counters_.snapshots;
      ++counters_.commands;
    }
    send_reply(pc.envelope, r.SerializeAsString());
    return;
  }
  std::unique_lock<std::mutex> lock(mutex_);
  ++counters_.commands;
  if (commands_.size() >= options_.command_queue) {
    ++counters_.busy;
    lock.unlock();
    refuse_now("", "the server is busy (" + std::to_string(options_.command_queue) + " commands waiting); try again");
    return;
  }
  commands_.push_back(std::move(pc));
}

}  // namespace arsim::wire
