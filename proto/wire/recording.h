#pragma once
// Recordings of the stream: MCAP files (mcap.dev) holding exactly the
// published messages, one channel per topic, each with the protobuf schema
// of arsim.proto embedded, so generic MCAP tools decode them too.
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <mutex>
#include <string>
#include <thread>

#include "mcap/mcap.h"
#include "wire/protocol.h"

namespace arsim::wire {

// The serialised google.protobuf.FileDescriptorSet of arsim.proto (the
// "protobuf" schema encoding of MCAP).
std::string arsim_descriptor_set();

// Writes on its own thread, so the pipeline never waits on the disk; a
// chunk goes out at least every flush_interval_s, so a recorder killed with
// -9 loses at most that much.
class StreamRecorder {
 public:
  StreamRecorder(const std::string& path, mcap::Compression compression = mcap::Compression::Zstd,
                 double flush_interval_s = 1.0, std::size_t max_queued_bytes = std::size_t(512) << 20);
  ~StreamRecorder();  // close()
  StreamRecorder(const StreamRecorder&) = delete;
  StreamRecorder& operator=(const StreamRecorder&) = delete;

  // Thread-safe. Beyond max_queued_bytes waiting (a disk far too slow) a
  // message is dropped and counted rather than waited for.
  void write(Topic topic, std::string payload, uint64_t log_time_ns);
  // Writes what is queued, the summary and the footer. Throws the writer's
  // error (a full disk), if one happened.
  void close();
  uint64_t written() const { return written_.load(); }
  uint64_t dropped() const { return dropped_.load(); }
  const std::string& path() const { return path_; }

 private:
  struct Item {
    Topic topic;
    std::string payload;
    uint64_t log_time;
  };
  void run();
  std::string path_;
  double flush_interval_s_;
  std::size_t max_queued_bytes_;
  mcap::Writer writer_;
  uint16_t channel_[6] = {};
  uint32_t sequence_[6] = {};
  std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<Item> queue_;
  std::size_t queued_bytes_ = 0;
  bool closing_ = false, closed_ = false;
  std::string error_;
  std::atomic<uint64_t> written_{0}, dropped_{0};
  std::thread thread_;
};

struct RecordedMessage {
  Topic topic;
  const std::string& payload;
  uint64_t log_time_ns;
};

// Visits a recording's stream messages in time order from start_ns (channels
// that are not arsim topics are skipped); visit returns false to stop.
// Throws std::runtime_error naming the file when it is not a readable MCAP
// file; a truncated one yields its complete chunks.
void read_recording(const mcap::Reader& reader, const std::function<bool(const RecordedMessage&)>& visit,
                    uint64_t start_ns = 0);

}  // namespace arsim::wire
