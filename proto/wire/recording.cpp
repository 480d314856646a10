#include "wire/recording.h"

#include <google/protobuf/descriptor.h>
#include <google/protobuf/descriptor.pb.h>
#include <spdlog/spdlog.h>

#include <map>
#include <stdexcept>

#include "arsim.pb.h"

namespace arsim::wire {
namespace {

int topic_index(Topic t) { return int(t); }

}  // namespace

std::string arsim_descriptor_set() {
  google::protobuf::FileDescriptorSet set;
  v1::Frame::descriptor()->file()->CopyTo(set.add_file());  // arsim.proto imports nothing
  return set.SerializeAsString();
}

StreamRecorder::StreamRecorder(const std::string& path, mcap::Compression compression, double flush_interval_s,
                               std::size_t max_queued_bytes)
    : path_(path),
      flush_interval_s_(flush_interval_s),
      max_queued_bytes_(max_queued_bytes),
      writer_(path, mcap::WriterOptions{compression, std::size_t(1) << 20, "", "arsim"}) {
  const std::string descriptors = arsim_descriptor_set();
  for (Topic t : kAllTopics) {
    const uint16_t schema = writer_.add_schema(std::string(topic_message_type(t)), "protobuf", descriptors);
    channel_[topic_index(t)] = writer_.add_channel(schema, std::string(topic_name(t)), "protobuf");
  }
  thread_ = std::thread([this] { run(); });
}

StreamRecorder::~StreamRecorder() {
  try {
    close();
  } catch (const std::exception& e) {
    spdlog::error("recording {}: {}", path_, e.what());
  }
}

void StreamRecorder::write(Topic topic, std::string payload, uint64_t log_time_ns) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (closing_) return;
    if (queued_bytes_ + payload.size() > max_queued_bytes_) {
      ++dropped_;
      return;
    }
    queued_bytes_ += payload.size();
    queue_.push_back({topic, std::move(payload), log_time_ns});
  }
  cv_.notify_one();
}

void StreamRecorder::run() {
  auto last_flush = std::chrono::steady_clock::now();
  const auto interval = std::chrono::duration<double>(flush_interval_s_);
  std::unique_lock<std::mutex> lock(mutex_);
  for (;;) {
    cv_.wait_for(lock, std::chrono::milliseconds(100), [&] { return closing_ || !queue_.empty(); });
    std::deque<Item> batch;
    batch.swap(queue_);
    queued_bytes_ = 0;
    const bool finish = closing_;
    lock.unlock();
    try {
      if (error_.empty()) {
        for (auto& m : batch) {
          const int k = topic_index(m.topic);
          writer_.write(mcap::Message{channel_[k], sequence_[k]++, m.log_time, m.log_time, std::move(m.payload)});
          ++written_;
        }
        if (std::chrono::steady_clock::now() - last_flush >= interval) {
          writer_.flush();
          last_flush = std::chrono::steady_clock::now();
        }
        if (finish) writer_.close();
      }
    } catch (const std::exception& e) {
      // A full disk ends the recording, not the server.
      error_ = e.what();
      spdlog::error("recording {} stopped: {}", path_, error_);
    }
    lock.lock();
    if (finish) {
      closed_ = true;
      return;
    }
  }
}

void StreamRecorder::close() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    closing_ = true;
  }
  cv_.notify_one();
  if (thread_.joinable()) thread_.join();
  if (!error_.empty()) throw std::runtime_error(path_ + ": " + error_);
}

void read_recording(const mcap::Reader& reader, const std::function<bool(const RecordedMessage&)>& visit,
                    uint64_t start_ns) {
  std::map<uint16_t, Topic> topics;
  for (const auto& [id, ch] : reader.channels())
    if (auto t = topic_from_name(ch.topic)) topics[id] = *t;
  reader.read_messages(
      [&](const mcap::Channel& ch, const mcap::Message& m) {
        auto it = topics.find(ch.id);
        if (it == topics.end()) {
          if (auto t = topic_from_name(ch.topic)) it = topics.emplace(ch.id, *t).first;  // defined in a later chunk
          else return true;
        }
        return visit(RecordedMessage{it->second, m.data, m.log_time});
      },
      start_ns);
}

}  // namespace arsim::wire
