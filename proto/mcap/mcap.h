// MCAP (https://mcap.dev/spec, major version 0) writer and reader, written from the specification.
//
// The writer produces a chunked, indexed file:
//   magic, Header, { Chunk(Schema*, Channel*, Message*), MessageIndex* }*, DataEnd,
//   summary (Schema*, Channel*, Statistics, ChunkIndex*), SummaryOffset*, Footer, magic.
// Schemas and Channels are written into the chunk that is open when they are added, so a file cut anywhere
// (the recorder killed) still decodes: every complete chunk carries or follows the definitions it uses.
//
// The reader opens complete files through the footer and summary (seeking past chunks before a start time
// through the chunk index) and incomplete ones by a linear scan that stops at the first incomplete record.
// Every length is checked against the bytes that remain, so hostile input yields std::runtime_error, never
// an out-of-bounds read or an allocation larger than the input (or a chunk's declared uncompressed size,
// allocated only as decompression actually produces it).
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

namespace arsim::mcap {

// Chunk compression: "" (none), "lz4" (LZ4 frame format) or "zstd", as the spec's compression field names them.
enum class Compression { None, Lz4, Zstd };

struct Schema {
  uint16_t id = 0;
  std::string name, encoding;
  std::string data;
};

struct Channel {
  uint16_t id = 0;
  uint16_t schema_id = 0;  // 0: no schema
  std::string topic, message_encoding;
  std::map<std::string, std::string> metadata;
};

struct Message {
  uint16_t channel_id = 0;
  uint32_t sequence = 0;
  uint64_t log_time = 0, publish_time = 0;  // nanoseconds
  std::string data;
};

struct WriterOptions {
  Compression compression = Compression::Zstd;
  std::size_t chunk_size = 1 << 20;  // uncompressed bytes in a chunk before it is written out
  std::string profile;               // Header.profile ("" or e.g. "x-arsim")
  std::string library = "arsim";     // Header.library
};

// CRC-32 (ISO-HDLC / zlib's crc32) of `data`, continuing from `crc` (0 to start).
uint32_t crc32(const void* data, std::size_t size, uint32_t crc = 0);

class Writer {
 public:
  // Creates (truncates) `path` and writes the magic and Header. Throws std::runtime_error naming the path.
  explicit Writer(const std::string& path, WriterOptions options = {});
  Writer(const Writer&) = delete;
  Writer& operator=(const Writer&) = delete;
  ~Writer();  // close() if not yet closed; errors go to stderr, never thrown

  // Ids start at 1 and are unique in the file. add_channel's schema_id must be 0 or an id add_schema returned.
  uint16_t add_schema(const std::string& name, const std::string& encoding, const std::string& data);
  uint16_t add_channel(uint16_t schema_id, const std::string& topic, const std::string& message_encoding,
                       const std::map<std::string, std::string>& metadata = {});

  // Appends to the open chunk; a chunk that reaches chunk_size is written out (and so handed to the OS).
  void write(const Message& m);
  // Writes the open chunk now (call e.g. once a second, so that a kill -9 loses at most that much).
  void flush();
  // Writes the last chunk, Data End, the summary, the summary offsets, the footer and the magic; closes the file.
  void close();
  bool closed() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

class Reader {
 public:
  // Throws std::runtime_error naming the path and what is wrong (cannot open, not MCAP, bad CRC, ...).
  explicit Reader(const std::string& path);
  // Reads an in-memory file; `name` stands for the path in error messages.
  static Reader from_buffer(std::string bytes, std::string name = "<buffer>");

  bool indexed() const;    // a valid footer and summary were found and used
  bool truncated() const;  // the file ended before its footer: messages are those of its complete records
  std::string truncation_reason() const;  // empty unless truncated()
  const std::string& profile() const;
  const std::string& library() const;

  const std::map<uint16_t, Schema>& schemas() const;
  const std::map<uint16_t, Channel>& channels() const;
  uint64_t message_count() const;
  uint64_t start_time() const;  // earliest log_time, 0 without messages
  uint64_t end_time() const;    // latest log_time, 0 without messages
  std::size_t chunk_count() const;

  // Visits the messages with log_time >= start in log_time order (equal times in file order); `visit`
  // returns false to stop. Chunks that end before `start` are not read at all (found through the chunk index,
  // or through the chunk list the linear scan built). Throws std::runtime_error on a malformed chunk.
  void read_messages(const std::function<bool(const Channel&, const Message&)>& visit, uint64_t start = 0) const;

  // Where a chunk is, from the chunk index or the linear scan.
  struct ChunkRef {
    uint64_t offset = 0;  // of the Chunk record's opcode
    uint64_t length = 0;  // whole record: opcode, length and content
    uint64_t start_time = 0, end_time = 0;
  };
  // Byte source behind the reader: a file (pread) or a buffer.
  class Source;

 private:
  Reader(std::shared_ptr<const Source> source);
  void open();
  bool open_from_footer();  // false when there is no footer (a truncated file)
  void scan_data_section(uint64_t end, bool complete);
  void read_summary(uint64_t summary_start, uint64_t summary_end);
  void add_schema(const Schema& s);
  void add_channel(const Channel& c);
  std::string where(const char* what, uint64_t offset) const;

  std::shared_ptr<const Source> source_;
  std::string profile_, library_;
  bool indexed_ = false, truncated_ = false;
  std::string truncation_reason_;
  std::map<uint16_t, Schema> schemas_;
  std::map<uint16_t, Channel> channels_;
  std::vector<ChunkRef> chunks_;
  std::vector<std::pair<uint64_t, Message>> loose_messages_;  // Messages outside chunks, with their offsets
  uint64_t message_count_ = 0, start_time_ = 0, end_time_ = 0;
  uint64_t data_begin_ = 0;  // the first record after the Header
};

}  // namespace arsim::mcap
