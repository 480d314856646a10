// MCAP writer and reader, written from the specification at https://mcap.dev/spec (major version 0).
// See mcap.h for the file layout this writer produces and what the reader guarantees.
#include "mcap/mcap.h"

#include <fcntl.h>
#include <lz4frame.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zstd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <utility>

namespace arsim::mcap {
namespace {

// ---------------------------------------------------------------------------------------------------------
// Format constants
// ---------------------------------------------------------------------------------------------------------

constexpr char kMagic[8] = {'\x89', 'M', 'C', 'A', 'P', '0', '\r', '\n'};
constexpr uint64_t kMagicSize = 8;
constexpr uint64_t kRecordHeaderSize = 9;                      // opcode + uint64 content length
constexpr uint64_t kFooterContentSize = 8 + 8 + 4;             // summary_start, summary_offset_start, crc
constexpr uint64_t kFooterRecordSize = kRecordHeaderSize + kFooterContentSize;

enum Op : uint8_t {
  kHeader = 0x01,
  kFooter = 0x02,
  kSchema = 0x03,
  kChannel = 0x04,
  kMessage = 0x05,
  kChunk = 0x06,
  kMessageIndex = 0x07,
  kChunkIndex = 0x08,
  kAttachment = 0x09,
  kAttachmentIndex = 0x0A,
  kStatistics = 0x0B,
  kMetadata = 0x0C,
  kMetadataIndex = 0x0D,
  kSummaryOffset = 0x0E,
  kDataEnd = 0x0F,
};

const char* record_name(uint8_t op) {
  switch (op) {
    case kHeader: return "header";
    case kFooter: return "footer";
    case kSchema: return "schema";
    case kChannel: return "channel";
    case kMessage: return "message";
    case kChunk: return "chunk";
    case kMessageIndex: return "message index";
    case kChunkIndex: return "chunk index";
    case kAttachment: return "attachment";
    case kAttachmentIndex: return "attachment index";
    case kStatistics: return "statistics";
    case kMetadata: return "metadata";
    case kMetadataIndex: return "metadata index";
    case kSummaryOffset: return "summary offset";
    case kDataEnd: return "data end";
    default: return "unknown record";
  }
}

const char* compression_name(Compression c) {
  switch (c) {
    case Compression::Lz4: return "lz4";
    case Compression::Zstd: return "zstd";
    case Compression::None: break;
  }
  return "";
}

// ---------------------------------------------------------------------------------------------------------
// Serialization (little-endian; strings and maps carry a uint32 byte length, chunk records a uint64)
// ---------------------------------------------------------------------------------------------------------

void put_u8(std::string& out, uint8_t v) { out.push_back(static_cast<char>(v)); }

template <typename T>
void put_le(std::string& out, T v) {
  char b[sizeof(T)];
  for (std::size_t i = 0; i < sizeof(T); ++i) b[i] = static_cast<char>((static_cast<uint64_t>(v) >> (8 * i)) & 0xFF);
  out.append(b, sizeof(T));
}
void put_u16(std::string& out, uint16_t v) { put_le(out, v); }
void put_u32(std::string& out, uint32_t v) { put_le(out, v); }
void put_u64(std::string& out, uint64_t v) { put_le(out, v); }

void put_string(std::string& out, std::string_view s) {
  if (s.size() > std::numeric_limits<uint32_t>::max()) throw std::runtime_error("mcap: string longer than 4 GiB");
  put_u32(out, static_cast<uint32_t>(s.size()));
  out.append(s);
}

void put_string_map(std::string& out, const std::map<std::string, std::string>& m) {
  std::string body;
  for (const auto& [k, v] : m) {
    put_string(body, k);
    put_string(body, v);
  }
  put_string(out, body);  // a map is its uint32 byte length and then its entries
}

// Appends <opcode><uint64 length><content>.
void put_record(std::string& out, uint8_t op, std::string_view content) {
  put_u8(out, op);
  put_u64(out, content.size());
  out.append(content);
}

template <typename T>
T get_le(const char* p) {
  uint64_t v = 0;
  for (std::size_t i = 0; i < sizeof(T); ++i) v |= uint64_t(static_cast<unsigned char>(p[i])) << (8 * i);
  return static_cast<T>(v);
}

// Where a parse is, for error messages: "<file>: chunk at offset 1234: message at chunk offset 56: <what>".
// Built only when an error is thrown, so parsing a million messages allocates no context strings.
struct Context {
  const std::string* file = nullptr;
  const char* outer = nullptr;  // a top-level record name (offset in the file)
  uint64_t outer_offset = 0;
  const char* inner = nullptr;  // a record inside a chunk (offset in the uncompressed records), or null
  uint64_t inner_offset = 0;

  std::string describe() const {
    std::string s = *file;
    if (outer) s += std::string(": ") + outer + " at offset " + std::to_string(outer_offset);
    if (inner) s += std::string(": ") + inner + " at chunk offset " + std::to_string(inner_offset);
    return s;
  }
  [[noreturn]] void fail(const std::string& what) const { throw std::runtime_error(describe() + ": " + what); }
};

// Bounds-checked reader over one record's content: every length is checked against what remains.
class Cursor {
 public:
  Cursor(std::string_view data, const Context& ctx) : data_(data), ctx_(ctx) {}

  uint8_t u8() { return static_cast<uint8_t>(take(1, "uint8")[0]); }
  uint16_t u16() { return get_le<uint16_t>(take(2, "uint16").data()); }
  uint32_t u32() { return get_le<uint32_t>(take(4, "uint32").data()); }
  uint64_t u64() { return get_le<uint64_t>(take(8, "uint64").data()); }

  std::string_view take(uint64_t n, const char* what) {
    if (n > remaining())
      ctx_.fail(std::string(what) + " of " + std::to_string(n) + " bytes extends past the record (" +
                std::to_string(remaining()) + " bytes remain)");
    std::string_view v = data_.substr(pos_, n);
    pos_ += n;
    return v;
  }
  std::string_view bytes32(const char* what) { return take(u32(), what); }
  std::string_view bytes64(const char* what) { return take(u64(), what); }
  std::string string(const char* what) { return std::string(bytes32(what)); }
  std::string_view rest() { return take(remaining(), "data"); }

  uint64_t remaining() const { return data_.size() - pos_; }
  bool empty() const { return pos_ == data_.size(); }
  const Context& context() const { return ctx_; }

 private:
  std::string_view data_;
  std::size_t pos_ = 0;
  const Context& ctx_;
};

std::map<std::string, std::string> get_string_map(Cursor& c) {
  Cursor body(c.bytes32("metadata map"), c.context());
  std::map<std::string, std::string> m;
  while (!body.empty()) {
    std::string k = body.string("map key");
    m[std::move(k)] = body.string("map value");
  }
  return m;
}

Schema parse_schema(Cursor& c) {
  Schema s;
  s.id = c.u16();
  s.name = c.string("schema name");
  s.encoding = c.string("schema encoding");
  s.data = std::string(c.bytes32("schema data"));
  return s;
}

Channel parse_channel(Cursor& c) {
  Channel ch;
  ch.id = c.u16();
  ch.schema_id = c.u16();
  ch.topic = c.string("topic");
  ch.message_encoding = c.string("message encoding");
  ch.metadata = get_string_map(c);
  return ch;
}

Message parse_message(Cursor& c) {
  Message m;
  m.channel_id = c.u16();
  m.sequence = c.u32();
  m.log_time = c.u64();
  m.publish_time = c.u64();
  m.data = std::string(c.rest());  // the Message record is never extended: its data is the rest
  return m;
}

struct ChunkHeader {
  uint64_t start_time = 0, end_time = 0, uncompressed_size = 0;
  uint32_t uncompressed_crc = 0;
  std::string compression;
  std::string_view records;  // compressed
};

ChunkHeader parse_chunk(Cursor& c) {
  ChunkHeader h;
  h.start_time = c.u64();
  h.end_time = c.u64();
  h.uncompressed_size = c.u64();
  h.uncompressed_crc = c.u32();
  h.compression = c.string("compression");
  h.records = c.bytes64("records");
  return h;
}

struct Statistics {
  uint64_t message_count = 0;
  uint32_t chunk_count = 0;
  uint64_t start_time = 0, end_time = 0;
};

Statistics parse_statistics(Cursor& c) {
  Statistics s;
  s.message_count = c.u64();
  c.u16();  // schema_count
  c.u32();  // channel_count
  c.u32();  // attachment_count
  c.u32();  // metadata_count
  s.chunk_count = c.u32();
  s.start_time = c.u64();
  s.end_time = c.u64();
  c.bytes32("channel message counts");  // not needed: read_messages counts per channel if asked
  return s;
}

Reader::ChunkRef parse_chunk_index(Cursor& c) {
  Reader::ChunkRef r;
  r.start_time = c.u64();
  r.end_time = c.u64();
  r.offset = c.u64();
  r.length = c.u64();
  // message_index_offsets, message_index_length, compression, sizes: the reader decompresses whole chunks.
  return r;
}

// Calls visit(opcode, content, offset) for each record of a chunk's uncompressed records, checking the framing.
template <typename Visit>
void for_each_chunk_record(std::string_view records, Context ctx, Visit&& visit) {
  uint64_t pos = 0;
  while (pos < records.size()) {
    ctx.inner = "record";
    ctx.inner_offset = pos;
    const uint64_t left = records.size() - pos;
    if (left < kRecordHeaderSize)
      ctx.fail("record header extends past the chunk's records (" + std::to_string(left) + " bytes remain)");
    const uint8_t op = static_cast<uint8_t>(records[pos]);
    const uint64_t len = get_le<uint64_t>(records.data() + pos + 1);
    ctx.inner = record_name(op);
    if (len > left - kRecordHeaderSize)
      ctx.fail("length " + std::to_string(len) + " extends past the chunk's records (" +
               std::to_string(left - kRecordHeaderSize) + " bytes remain)");
    visit(op, records.substr(pos + kRecordHeaderSize, len), ctx);
    pos += kRecordHeaderSize + len;
  }
}

// ---------------------------------------------------------------------------------------------------------
// Compression
// ---------------------------------------------------------------------------------------------------------

struct ZstdCCtxDeleter {
  void operator()(ZSTD_CCtx* c) const { ZSTD_freeCCtx(c); }
};
struct ZstdDCtxDeleter {
  void operator()(ZSTD_DCtx* d) const { ZSTD_freeDCtx(d); }
};
struct Lz4DCtxDeleter {
  void operator()(LZ4F_dctx* d) const { LZ4F_freeDecompressionContext(d); }
};

// Level 1: the recorder runs beside the simulation, so speed matters more than the last few percent.
constexpr int kZstdLevel = 1;

std::string compress_zstd(ZSTD_CCtx* cctx, std::string_view in) {
  std::string out(ZSTD_compressBound(in.size()), '\0');
  const std::size_t n = ZSTD_compressCCtx(cctx, out.data(), out.size(), in.data(), in.size(), kZstdLevel);
  if (ZSTD_isError(n)) throw std::runtime_error(std::string("mcap: zstd compression failed: ") + ZSTD_getErrorName(n));
  out.resize(n);
  return out;
}

std::string compress_lz4(std::string_view in) {
  LZ4F_preferences_t prefs;
  std::memset(&prefs, 0, sizeof prefs);
  prefs.frameInfo.contentSize = in.size();  // lets a reader check the size before trusting the frame
  std::string out(LZ4F_compressFrameBound(in.size(), &prefs), '\0');
  const std::size_t n = LZ4F_compressFrame(out.data(), out.size(), in.data(), in.size(), &prefs);
  if (LZ4F_isError(n)) throw std::runtime_error(std::string("mcap: lz4 compression failed: ") + LZ4F_getErrorName(n));
  out.resize(n);
  return out;
}

// The output grows only as the decompressor actually produces bytes, up to the declared size plus one spare
// byte that detects overlong data: a hostile uncompressed_size alone never causes a large allocation.
class GrowingOutput {
 public:
  GrowingOutput(uint64_t declared, std::size_t input_size) : cap_(declared + 1) {  // declared <= kMaxChunkRecords
    buf_.resize(static_cast<std::size_t>(std::min<uint64_t>(cap_, std::max<uint64_t>(64 << 10, 4 * uint64_t(input_size)))));
  }
  // Makes room for more output; false when the spare byte is already used.
  bool ensure_room() {
    if (produced_ < buf_.size()) return true;
    if (buf_.size() >= cap_) return false;
    buf_.resize(static_cast<std::size_t>(std::min<uint64_t>(cap_, 2 * uint64_t(buf_.size()))));
    return true;
  }
  char* next() { return buf_.data() + produced_; }
  std::size_t room() const { return buf_.size() - produced_; }
  void advance(std::size_t n) { produced_ += n; }
  std::size_t produced() const { return produced_; }
  std::string take() {
    buf_.resize(produced_);
    return std::move(buf_);
  }

 private:
  uint64_t cap_;
  std::string buf_;
  std::size_t produced_ = 0;
};

std::string decompress_zstd(std::string_view in, uint64_t size, const Context& ctx) {
  std::unique_ptr<ZSTD_DCtx, ZstdDCtxDeleter> dctx(ZSTD_createDCtx());
  if (!dctx) ctx.fail("zstd: cannot create a decompression context");
  GrowingOutput out(size, in.size());
  ZSTD_inBuffer ib{in.data(), in.size(), 0};
  std::size_t hint = 1;
  while (out.ensure_room()) {
    ZSTD_outBuffer ob{out.next(), out.room(), 0};
    const std::size_t in_before = ib.pos;
    hint = ZSTD_decompressStream(dctx.get(), &ob, &ib);
    if (ZSTD_isError(hint)) ctx.fail(std::string("zstd: ") + ZSTD_getErrorName(hint));
    out.advance(ob.pos);
    // zstd has flushed all it can once it leaves output room; with no input left, that is the end.
    if (ib.pos == ib.size && ob.pos < ob.size) break;
    if (ob.pos == 0 && ib.pos == in_before) break;  // no progress: let the checks below report it
  }
  if (out.produced() > size) ctx.fail("decompresses to more than its uncompressed_size " + std::to_string(size));
  if (hint != 0 || ib.pos != ib.size) ctx.fail("zstd: compressed data ends inside a frame");
  return out.take();
}

std::string decompress_lz4(std::string_view in, uint64_t size, const Context& ctx) {
  LZ4F_dctx* raw = nullptr;
  if (LZ4F_isError(LZ4F_createDecompressionContext(&raw, LZ4F_VERSION))) ctx.fail("lz4: cannot create a context");
  std::unique_ptr<LZ4F_dctx, Lz4DCtxDeleter> dctx(raw);
  GrowingOutput out(size, in.size());
  std::size_t pos = 0, hint = 1;
  while (out.ensure_room()) {
    std::size_t dst = out.room(), src = in.size() - pos;
    hint = LZ4F_decompress(dctx.get(), out.next(), &dst, in.data() + pos, &src, nullptr);
    if (LZ4F_isError(hint)) ctx.fail(std::string("lz4: ") + LZ4F_getErrorName(hint));
    pos += src;
    out.advance(dst);
    if (hint == 0 && pos == in.size()) break;  // the last frame is complete
    if (dst == 0 && src == 0) break;           // no progress: let the checks below report it
  }
  if (out.produced() > size) ctx.fail("decompresses to more than its uncompressed_size " + std::to_string(size));
  if (hint != 0 || pos != in.size()) ctx.fail("lz4: compressed data ends inside a frame");
  return out.take();
}

// No writer makes chunks anywhere near this (ours are ~1 MiB); a larger claim is corruption, and refusing it
// keeps a reader from decompressing without bound.
constexpr uint64_t kMaxChunkRecords = uint64_t(4) << 30;

// Decompresses and checks a chunk's records (size always, CRC when it is non-zero).
std::string chunk_records(const ChunkHeader& h, const Context& ctx) {
  if (h.uncompressed_size > kMaxChunkRecords)
    ctx.fail("uncompressed_size " + std::to_string(h.uncompressed_size) + " exceeds the reader's limit of 4 GiB");
  std::string records;
  if (h.compression.empty()) {
    records = std::string(h.records);
  } else if (h.compression == "zstd") {
    records = h.records.empty() && h.uncompressed_size == 0 ? std::string() : decompress_zstd(h.records, h.uncompressed_size, ctx);
  } else if (h.compression == "lz4") {
    records = h.records.empty() && h.uncompressed_size == 0 ? std::string() : decompress_lz4(h.records, h.uncompressed_size, ctx);
  } else {
    ctx.fail("unsupported compression '" + h.compression + "'");
  }
  if (records.size() != h.uncompressed_size)
    ctx.fail("records are " + std::to_string(records.size()) + " bytes, uncompressed_size says " +
             std::to_string(h.uncompressed_size));
  if (h.uncompressed_crc != 0) {
    const uint32_t crc = crc32(records.data(), records.size());
    if (crc != h.uncompressed_crc) {
      char buf[96];
      std::snprintf(buf, sizeof buf, "uncompressed CRC mismatch (stored 0x%08x, computed 0x%08x)", h.uncompressed_crc, crc);
      ctx.fail(buf);
    }
  }
  return records;
}

std::string errno_text() { return std::strerror(errno); }

}  // namespace

// ---------------------------------------------------------------------------------------------------------
// Writer
// ---------------------------------------------------------------------------------------------------------

struct Writer::Impl {
  std::string path;
  WriterOptions options;
  int fd = -1;
  bool closed = false;
  uint64_t offset = 0;     // bytes written so far = file offset of the next record
  uint32_t data_crc = 0;   // CRC of every byte written before Data End (magic included)

  std::map<uint16_t, Schema> schemas;
  std::map<uint16_t, Channel> channels;

  // The open chunk: its uncompressed records, time range and per-channel (log_time, offset) index.
  std::string chunk;
  bool chunk_has_messages = false;
  uint64_t chunk_start = 0, chunk_end = 0;
  std::map<uint16_t, std::vector<std::pair<uint64_t, uint64_t>>> chunk_message_index;

  // For the summary.
  std::vector<std::string> chunk_indexes;  // encoded Chunk Index contents
  uint64_t message_count = 0, start_time = 0, end_time = 0;
  std::map<uint16_t, uint64_t> channel_message_counts;

  std::unique_ptr<ZSTD_CCtx, ZstdCCtxDeleter> zstd;

  [[noreturn]] void fail(const std::string& what) const { throw std::runtime_error(path + ": " + what); }

  void emit(std::string_view bytes, bool in_data_section = true) {
    if (in_data_section) data_crc = crc32(bytes.data(), bytes.size(), data_crc);
    const char* p = bytes.data();
    std::size_t left = bytes.size();
    while (left > 0) {
      const ssize_t n = ::write(fd, p, left);
      if (n < 0 && errno == EINTR) continue;
      if (n < 0) fail("write failed: " + errno_text());
      p += n;
      left -= static_cast<std::size_t>(n);
    }
    offset += bytes.size();
  }

  void write_header() {
    std::string rec(kMagic, kMagicSize), content;
    put_string(content, options.profile);
    put_string(content, options.library);
    put_record(rec, kHeader, content);
    emit(rec);
  }

  std::string compress(std::string_view records) {
    switch (options.compression) {
      case Compression::Zstd: return compress_zstd(zstd.get(), records);
      case Compression::Lz4: return compress_lz4(records);
      case Compression::None: break;
    }
    return std::string(records);
  }

  // Encodes the Message Index records that follow a chunk; fills offsets with each one's file offset.
  std::string message_indexes(uint64_t first_offset, std::map<uint16_t, uint64_t>& offsets) const {
    std::string out;
    for (const auto& [channel, entries] : chunk_message_index) {
      std::string content;
      put_u16(content, channel);
      put_u32(content, static_cast<uint32_t>(entries.size() * 16));
      for (const auto& [time, off] : entries) {
        put_u64(content, time);
        put_u64(content, off);
      }
      offsets[channel] = first_offset + out.size();
      put_record(out, kMessageIndex, content);
    }
    return out;
  }

  std::string chunk_index(uint64_t chunk_offset, uint64_t chunk_length, const std::map<uint16_t, uint64_t>& mi_offsets,
                          uint64_t mi_length, uint64_t compressed_size) const {
    std::string c, offsets;
    put_u64(c, chunk_has_messages ? chunk_start : 0);
    put_u64(c, chunk_has_messages ? chunk_end : 0);
    put_u64(c, chunk_offset);
    put_u64(c, chunk_length);
    for (const auto& [channel, off] : mi_offsets) {
      put_u16(offsets, channel);
      put_u64(offsets, off);
    }
    put_string(c, offsets);  // Map<uint16, uint64>: uint32 byte length, then the entries
    put_u64(c, mi_length);
    put_string(c, compression_name(options.compression));
    put_u64(c, compressed_size);
    put_u64(c, chunk.size());
    return c;
  }

  // Writes the open chunk and its message indexes in one write() and starts a new chunk.
  void write_chunk() {
    if (chunk.empty()) return;
    const std::string compressed = compress(chunk);
    std::string content;
    content.reserve(compressed.size() + 64);
    put_u64(content, chunk_has_messages ? chunk_start : 0);
    put_u64(content, chunk_has_messages ? chunk_end : 0);
    put_u64(content, chunk.size());
    put_u32(content, crc32(chunk.data(), chunk.size()));
    put_string(content, compression_name(options.compression));
    put_u64(content, compressed.size());
    content += compressed;

    std::string out;
    out.reserve(content.size() + 64);
    put_record(out, kChunk, content);
    const uint64_t chunk_offset = offset, chunk_length = out.size();
    std::map<uint16_t, uint64_t> mi_offsets;
    const std::string indexes = message_indexes(chunk_offset + chunk_length, mi_offsets);
    out += indexes;
    chunk_indexes.push_back(chunk_index(chunk_offset, chunk_length, mi_offsets, indexes.size(), compressed.size()));
    emit(out);

    chunk.clear();
    chunk_has_messages = false;
    chunk_start = chunk_end = 0;
    chunk_message_index.clear();
  }

  std::string statistics() const {
    std::string c, counts;
    put_u64(c, message_count);
    put_u16(c, static_cast<uint16_t>(schemas.size()));
    put_u32(c, static_cast<uint32_t>(channels.size()));
    put_u32(c, 0);  // attachments
    put_u32(c, 0);  // metadata
    put_u32(c, static_cast<uint32_t>(chunk_indexes.size()));
    put_u64(c, start_time);
    put_u64(c, end_time);
    for (const auto& [channel, n] : channel_message_counts) {
      put_u16(counts, channel);
      put_u64(counts, n);
    }
    put_string(c, counts);
    return c;
  }

  // Summary: records grouped by opcode (Schema, Channel, Statistics, Chunk Index), then one Summary Offset
  // per group. Returns the bytes; summary_offset_start is set to the absolute offset of the first offset record.
  std::string summary(uint64_t summary_start, uint64_t& summary_offset_start) const {
    std::string s, offsets;
    auto group = [&](uint8_t op, auto&& body) {
      const std::size_t begin = s.size();
      body();
      if (s.size() == begin) return;
      std::string c;
      put_u8(c, op);
      put_u64(c, summary_start + begin);
      put_u64(c, s.size() - begin);
      put_record(offsets, kSummaryOffset, c);
    };
    group(kSchema, [&] {
      for (const auto& kv : schemas) put_record(s, kSchema, encode_schema(kv.second));
    });
    group(kChannel, [&] {
      for (const auto& kv : channels) put_record(s, kChannel, encode_channel(kv.second));
    });
    group(kStatistics, [&] { put_record(s, kStatistics, statistics()); });
    group(kChunkIndex, [&] {
      for (const auto& ci : chunk_indexes) put_record(s, kChunkIndex, ci);
    });
    summary_offset_start = summary_start + s.size();
    return s + offsets;
  }

  static std::string encode_schema(const Schema& sc) {
    std::string c;
    put_u16(c, sc.id);
    put_string(c, sc.name);
    put_string(c, sc.encoding);
    put_string(c, sc.data);  // uint32 length-prefixed bytes
    return c;
  }

  static std::string encode_channel(const Channel& ch) {
    std::string c;
    put_u16(c, ch.id);
    put_u16(c, ch.schema_id);
    put_string(c, ch.topic);
    put_string(c, ch.message_encoding);
    put_string_map(c, ch.metadata);
    return c;
  }

  void finish() {
    write_chunk();
    std::string data_end;
    put_u32(data_end, data_crc);  // everything before this record, from the leading magic on
    std::string tail;
    put_record(tail, kDataEnd, data_end);
    emit(tail);

    const uint64_t summary_start = offset;
    uint64_t summary_offset_start = 0;
    std::string out = summary(summary_start, summary_offset_start);
    // The footer's CRC covers the summary, the summary offsets and the footer up to summary_offset_start.
    put_u8(out, kFooter);
    put_u64(out, kFooterContentSize);
    put_u64(out, summary_start);
    put_u64(out, summary_offset_start);
    put_u32(out, crc32(out.data(), out.size()));
    out.append(kMagic, kMagicSize);
    emit(out, false);
  }
};

Writer::Writer(const std::string& path, WriterOptions options) : impl_(std::make_unique<Impl>()) {
  impl_->path = path;
  impl_->options = std::move(options);
  if (impl_->options.chunk_size == 0) impl_->options.chunk_size = 1;
  if (impl_->options.compression == Compression::Zstd) {
    impl_->zstd.reset(ZSTD_createCCtx());
    if (!impl_->zstd) impl_->fail("cannot create a zstd context");
  }
  impl_->fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (impl_->fd < 0) impl_->fail("cannot create: " + errno_text());
  try {
    impl_->write_header();
  } catch (...) {
    ::close(impl_->fd);
    throw;
  }
}

Writer::~Writer() {
  if (!impl_ || impl_->closed) return;
  try {
    close();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "arsim::mcap::Writer: %s\n", e.what());
  }
}

uint16_t Writer::add_schema(const std::string& name, const std::string& encoding, const std::string& data) {
  Impl& w = *impl_;
  if (w.closed) w.fail("add_schema after close");
  if (w.schemas.size() >= std::numeric_limits<uint16_t>::max()) w.fail("too many schemas (65535)");
  Schema s{static_cast<uint16_t>(w.schemas.size() + 1), name, encoding, data};  // ids 1.., 0 means "none"
  put_record(w.chunk, kSchema, Impl::encode_schema(s));
  w.schemas[s.id] = s;
  return s.id;
}

uint16_t Writer::add_channel(uint16_t schema_id, const std::string& topic, const std::string& message_encoding,
                             const std::map<std::string, std::string>& metadata) {
  Impl& w = *impl_;
  if (w.closed) w.fail("add_channel after close");
  if (schema_id != 0 && !w.schemas.count(schema_id)) w.fail("add_channel '" + topic + "': unknown schema id " + std::to_string(schema_id));
  if (w.channels.size() >= std::numeric_limits<uint16_t>::max()) w.fail("too many channels (65535)");
  Channel c{static_cast<uint16_t>(w.channels.size() + 1), schema_id, topic, message_encoding, metadata};
  put_record(w.chunk, kChannel, Impl::encode_channel(c));
  w.channels[c.id] = c;
  return c.id;
}

void Writer::write(const Message& m) {
  Impl& w = *impl_;
  if (w.closed) w.fail("write after close");
  if (!w.channels.count(m.channel_id)) w.fail("write: unknown channel id " + std::to_string(m.channel_id));
  w.chunk_message_index[m.channel_id].emplace_back(m.log_time, w.chunk.size());
  put_u8(w.chunk, kMessage);
  put_u64(w.chunk, 2 + 4 + 8 + 8 + m.data.size());
  put_u16(w.chunk, m.channel_id);
  put_u32(w.chunk, m.sequence);
  put_u64(w.chunk, m.log_time);
  put_u64(w.chunk, m.publish_time);
  w.chunk += m.data;

  w.chunk_start = w.chunk_has_messages ? std::min(w.chunk_start, m.log_time) : m.log_time;
  w.chunk_end = w.chunk_has_messages ? std::max(w.chunk_end, m.log_time) : m.log_time;
  w.chunk_has_messages = true;
  w.start_time = w.message_count ? std::min(w.start_time, m.log_time) : m.log_time;
  w.end_time = w.message_count ? std::max(w.end_time, m.log_time) : m.log_time;
  ++w.message_count;
  ++w.channel_message_counts[m.channel_id];
  if (w.chunk.size() >= w.options.chunk_size) w.write_chunk();
}

void Writer::flush() {
  if (impl_->closed) impl_->fail("flush after close");
  impl_->write_chunk();
}

void Writer::close() {
  Impl& w = *impl_;
  if (w.closed) return;
  w.closed = true;  // a failed close is not retried by the destructor
  try {
    w.finish();
  } catch (...) {
    ::close(w.fd);
    throw;
  }
  if (::close(w.fd) != 0) w.fail("close failed: " + errno_text());
}

bool Writer::closed() const { return impl_->closed; }

// ---------------------------------------------------------------------------------------------------------
// Reader: byte sources
// ---------------------------------------------------------------------------------------------------------

class Reader::Source {
 public:
  explicit Source(std::string name) : name_(std::move(name)) {}
  virtual ~Source() = default;
  uint64_t size() const { return size_; }
  const std::string& name() const { return name_; }
  // Exactly n bytes at offset; the caller has checked offset + n <= size().
  virtual std::string read(uint64_t offset, uint64_t n) const = 0;

 protected:
  std::string name_;
  uint64_t size_ = 0;
};

namespace {

class BufferSource final : public Reader::Source {
 public:
  BufferSource(std::string bytes, std::string name) : Source(std::move(name)), bytes_(std::move(bytes)) {
    size_ = bytes_.size();
  }
  std::string read(uint64_t offset, uint64_t n) const override { return bytes_.substr(offset, n); }

 private:
  std::string bytes_;
};

class FileSource final : public Reader::Source {
 public:
  explicit FileSource(const std::string& path) : Source(path) {
    fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd_ < 0) throw std::runtime_error(path + ": cannot open: " + errno_text());
    struct stat st {};
    if (::fstat(fd_, &st) != 0) {
      const std::string why = errno_text();
      ::close(fd_);
      throw std::runtime_error(path + ": cannot stat: " + why);
    }
    if (!S_ISREG(st.st_mode)) {  // the reader seeks and needs the size: a pipe or a directory will not do
      ::close(fd_);
      throw std::runtime_error(path + (S_ISDIR(st.st_mode) ? ": cannot read: is a directory" : ": cannot read: not a regular file"));
    }
    size_ = static_cast<uint64_t>(st.st_size);  // a file still being written is read as of now
  }
  ~FileSource() override { ::close(fd_); }
  FileSource(const FileSource&) = delete;
  FileSource& operator=(const FileSource&) = delete;

  std::string read(uint64_t offset, uint64_t n) const override {
    std::string out(static_cast<std::size_t>(n), '\0');
    std::size_t done = 0;
    while (done < n) {
      const ssize_t r = ::pread(fd_, out.data() + done, n - done, static_cast<off_t>(offset + done));
      if (r < 0 && errno == EINTR) continue;
      if (r < 0) throw std::runtime_error(name_ + ": read at offset " + std::to_string(offset + done) + " failed: " + errno_text());
      if (r == 0) throw std::runtime_error(name_ + ": file shrank while being read (offset " + std::to_string(offset + done) + ")");
      done += static_cast<std::size_t>(r);
    }
    return out;
  }

 private:
  int fd_ = -1;
};

}  // namespace

// ---------------------------------------------------------------------------------------------------------
// Reader
// ---------------------------------------------------------------------------------------------------------

Reader::Reader(const std::string& path) : source_(std::make_shared<FileSource>(path)) { open(); }

Reader::Reader(std::shared_ptr<const Source> source) : source_(std::move(source)) { open(); }

Reader Reader::from_buffer(std::string bytes, std::string name) {
  return Reader(std::make_shared<BufferSource>(std::move(bytes), std::move(name)));
}

std::string Reader::where(const char* what, uint64_t offset) const {
  return source_->name() + ": " + what + " at offset " + std::to_string(offset);
}

void Reader::open() {
  const uint64_t size = source_->size();
  const std::string& name = source_->name();
  const std::string head = source_->read(0, std::min(size, kMagicSize));
  // A prefix of the magic is a file the writer was killed in the middle of creating.
  if (head.compare(0, head.size(), kMagic, head.size()) != 0) {
    if (head.size() >= 6 && head.compare(0, 5, kMagic, 5) == 0)
      throw std::runtime_error(name + ": unsupported MCAP major version '" + head.substr(5, 1) + "'");
    throw std::runtime_error(name + ": not an MCAP file (bad magic)");
  }
  truncated_ = true;  // until the footer is found
  if (size < kMagicSize) {
    truncation_reason_ = "file ends inside the leading magic (" + std::to_string(size) + " bytes)";
    return;
  }
  if (size < kMagicSize + kRecordHeaderSize) {
    truncation_reason_ = "file ends inside the header record";
    return;
  }
  const std::string hdr = source_->read(kMagicSize, kRecordHeaderSize);
  if (static_cast<uint8_t>(hdr[0]) != kHeader)
    throw std::runtime_error(where("first record", kMagicSize) + ": opcode " + std::to_string(uint8_t(hdr[0])) +
                             " is not a Header (1)");
  const uint64_t len = get_le<uint64_t>(hdr.data() + 1);
  if (len > size - kMagicSize - kRecordHeaderSize) {
    truncation_reason_ = "file ends inside the header record";
    return;
  }
  const std::string content = source_->read(kMagicSize + kRecordHeaderSize, len);
  Context ctx{&name, "header", kMagicSize};
  Cursor c(content, ctx);
  profile_ = c.string("profile");
  library_ = c.string("library");
  data_begin_ = kMagicSize + kRecordHeaderSize + len;
  if (!open_from_footer()) scan_data_section(size, false);
}

bool Reader::open_from_footer() {
  const uint64_t size = source_->size();
  if (size < data_begin_ + kFooterRecordSize + kMagicSize) return false;
  const uint64_t footer_pos = size - kMagicSize - kFooterRecordSize;
  const std::string tail = source_->read(footer_pos, kFooterRecordSize + kMagicSize);
  // Without the trailing magic and a well-formed Footer before it, the file did not end where its writer
  // meant it to: read it as truncated.
  if (tail.compare(kFooterRecordSize, kMagicSize, kMagic, kMagicSize) != 0 || uint8_t(tail[0]) != kFooter ||
      get_le<uint64_t>(tail.data() + 1) != kFooterContentSize)
    return false;
  struct {
    uint64_t summary_start, summary_offset_start;
    uint32_t summary_crc;
  } f;
  f.summary_start = get_le<uint64_t>(tail.data() + 9);
  f.summary_offset_start = get_le<uint64_t>(tail.data() + 17);
  f.summary_crc = get_le<uint32_t>(tail.data() + 25);
  truncated_ = false;

  if (f.summary_start == 0) {  // complete, but without a summary: scan it
    scan_data_section(footer_pos, true);
    return true;
  }
  if (f.summary_start < data_begin_ || f.summary_start > footer_pos)
    throw std::runtime_error(where("footer", footer_pos) + ": summary_start " + std::to_string(f.summary_start) +
                             " is outside the file's records");
  if (f.summary_offset_start != 0 && (f.summary_offset_start < f.summary_start || f.summary_offset_start > footer_pos))
    throw std::runtime_error(where("footer", footer_pos) + ": summary_offset_start " +
                             std::to_string(f.summary_offset_start) + " is outside the summary");
  if (f.summary_crc != 0) {
    // From the first summary byte through the footer's summary_offset_start field.
    const std::string covered = source_->read(f.summary_start, footer_pos + kRecordHeaderSize + 16 - f.summary_start);
    if (crc32(covered.data(), covered.size()) != f.summary_crc)
      throw std::runtime_error(where("footer", footer_pos) + ": summary CRC mismatch");
  }
  read_summary(f.summary_start, f.summary_offset_start ? f.summary_offset_start : footer_pos);
  indexed_ = true;
  return true;
}

void Reader::add_schema(const Schema& s) {
  if (s.id != 0) schemas_.emplace(s.id, s);  // id 0 is invalid and ignored; duplicates must be identical
}

void Reader::add_channel(const Channel& c) { channels_.emplace(c.id, c); }

void Reader::read_summary(uint64_t summary_start, uint64_t summary_end) {
  const std::string& name = source_->name();
  const std::string bytes = source_->read(summary_start, summary_end - summary_start);
  bool have_stats = false;
  Statistics stats;
  uint64_t pos = 0;
  while (pos < bytes.size()) {
    const uint64_t at = summary_start + pos, left = bytes.size() - pos;
    if (left < kRecordHeaderSize)
      throw std::runtime_error(where("summary record", at) + ": record header extends past the summary section");
    const uint8_t op = static_cast<uint8_t>(bytes[pos]);
    const uint64_t len = get_le<uint64_t>(bytes.data() + pos + 1);
    if (len > left - kRecordHeaderSize)
      throw std::runtime_error(where(record_name(op), at) + ": length " + std::to_string(len) +
                               " extends past the summary section");
    const Context ctx{&name, record_name(op), at};
    Cursor c(std::string_view(bytes).substr(pos + kRecordHeaderSize, len), ctx);
    if (op == kSchema) {
      add_schema(parse_schema(c));
    } else if (op == kChannel) {
      add_channel(parse_channel(c));
    } else if (op == kStatistics) {
      stats = parse_statistics(c);
      have_stats = true;
    } else if (op == kChunkIndex) {
      ChunkRef r = parse_chunk_index(c);
      if (r.offset < kMagicSize || r.length < kRecordHeaderSize || r.offset > summary_start ||
          r.length > summary_start - r.offset)
        ctx.fail("chunk [" + std::to_string(r.offset) + ", +" + std::to_string(r.length) +
                 ") is outside the data section");
      chunks_.push_back(r);
    }  // other summary records (attachment and metadata indexes, unknown opcodes) are not needed
    pos += kRecordHeaderSize + len;
  }
  message_count_ = stats.message_count;
  start_time_ = stats.start_time;
  end_time_ = stats.end_time;
  // Without statistics, or with messages the chunk index does not cover (messages outside chunks), the
  // summary is not enough: scan the data section for the rest.
  const bool covered = have_stats && stats.chunk_count == chunks_.size() && (stats.message_count == 0 || !chunks_.empty());
  if (!covered) {
    chunks_.clear();
    scan_data_section(summary_start, true);
  }
}

// Reads the data section record by record from data_begin_ to `end`. In a complete file a record that
// does not fit is an error; in a truncated one it is where the writer stopped, and the scan ends there.
void Reader::scan_data_section(uint64_t end, bool complete) {
  const std::string& name = source_->name();
  message_count_ = start_time_ = end_time_ = 0;
  auto count_message = [this](uint64_t t) {
    start_time_ = message_count_ ? std::min(start_time_, t) : t;
    end_time_ = message_count_ ? std::max(end_time_, t) : t;
    ++message_count_;
  };
  auto stop = [&](const std::string& error, const std::string& reason) {
    if (complete) throw std::runtime_error(error);
    truncation_reason_ = reason;
  };
  const std::string prefix = source_->read(0, data_begin_);
  uint32_t data_crc = crc32(prefix.data(), prefix.size());  // the data section CRC starts at the magic
  uint64_t pos = data_begin_;
  for (;;) {
    if (pos == end) {  // a complete file may omit Data End ([Header][Footer] is the spec's empty file)
      if (!complete)
        truncation_reason_ = "file ends at offset " + std::to_string(pos) + ", between records, before its Data End record";
      return;
    }
    const uint64_t left = end - pos;
    if (left < kRecordHeaderSize) {
      stop(where("record", pos) + ": record header extends past the data section",
           "file ends inside the record header at offset " + std::to_string(pos));
      return;
    }
    const std::string hdr = source_->read(pos, kRecordHeaderSize);
    const uint8_t op = static_cast<uint8_t>(hdr[0]);
    const uint64_t len = get_le<uint64_t>(hdr.data() + 1);
    if (len > left - kRecordHeaderSize) {
      const std::string need = std::to_string(len) + " bytes, " + std::to_string(left - kRecordHeaderSize) + " remain";
      stop(where(record_name(op), pos) + ": length extends past the data section (" + need + ")",
           std::string("file ends inside the ") + record_name(op) + " record at offset " + std::to_string(pos) + " (" +
               need + ")");
      return;
    }
    const std::string content = source_->read(pos + kRecordHeaderSize, len);
    const Context ctx{&name, record_name(op), pos};
    Cursor c(content, ctx);
    if (op == kDataEnd) {
      const uint32_t stored = c.u32();
      if (complete && stored != 0 && stored != data_crc) ctx.fail("data section CRC mismatch");
      if (!complete) truncation_reason_ = "file ends after its data section, before its footer";
      return;
    }
    data_crc = crc32(hdr.data(), hdr.size(), data_crc);
    data_crc = crc32(content.data(), content.size(), data_crc);
    if (op == kSchema) {
      add_schema(parse_schema(c));
    } else if (op == kChannel) {
      add_channel(parse_channel(c));
    } else if (op == kMessage) {
      Message m = parse_message(c);
      count_message(m.log_time);
      loose_messages_.emplace_back(pos, std::move(m));
    } else if (op == kChunk) {
      const std::string records = chunk_records(parse_chunk(c), ctx);
      ChunkRef ref{pos, kRecordHeaderSize + len, 0, 0};
      bool any = false;
      for_each_chunk_record(records, ctx, [&](uint8_t iop, std::string_view body, const Context& ictx) {
        Cursor ic(body, ictx);
        if (iop == kSchema) {
          add_schema(parse_schema(ic));
        } else if (iop == kChannel) {
          add_channel(parse_channel(ic));
        } else if (iop == kMessage) {
          ic.u16();
          ic.u32();
          const uint64_t t = ic.u64();
          ic.u64();
          ref.start_time = any ? std::min(ref.start_time, t) : t;
          ref.end_time = any ? std::max(ref.end_time, t) : t;
          any = true;
          count_message(t);
        }  // unknown records inside a chunk are skipped, as the spec asks
      });
      chunks_.push_back(ref);
    }  // Message Index, Attachment, Metadata and unknown opcodes are skipped
    pos += kRecordHeaderSize + len;
  }
}

bool Reader::indexed() const { return indexed_; }
bool Reader::truncated() const { return truncated_; }
std::string Reader::truncation_reason() const { return truncation_reason_; }
const std::string& Reader::profile() const { return profile_; }
const std::string& Reader::library() const { return library_; }
const std::map<uint16_t, Schema>& Reader::schemas() const { return schemas_; }
const std::map<uint16_t, Channel>& Reader::channels() const { return channels_; }
uint64_t Reader::message_count() const { return message_count_; }
uint64_t Reader::start_time() const { return start_time_; }
uint64_t Reader::end_time() const { return end_time_; }
std::size_t Reader::chunk_count() const { return chunks_.size(); }

namespace {

// A message waiting in read_messages' merge, ordered by log_time and then by position in the file.
struct Pending {
  uint64_t log_time, file_order;
  uint32_t index;
  Message message;
};
struct Later {
  bool operator()(const Pending& a, const Pending& b) const {
    if (a.log_time != b.log_time) return a.log_time > b.log_time;
    if (a.file_order != b.file_order) return a.file_order > b.file_order;
    return a.index > b.index;
  }
};

}  // namespace

void Reader::read_messages(const std::function<bool(const Channel&, const Message&)>& visit, uint64_t start) const {
  const std::string& name = source_->name();
  std::vector<ChunkRef> todo;
  for (const ChunkRef& r : chunks_)
    if (r.end_time >= start) todo.push_back(r);  // the skip: chunks that end before `start` are never read
  std::sort(todo.begin(), todo.end(), [](const ChunkRef& a, const ChunkRef& b) {
    return a.start_time != b.start_time ? a.start_time < b.start_time : a.offset < b.offset;
  });

  std::vector<Pending> heap;
  for (const auto& [offset, m] : loose_messages_)
    if (m.log_time >= start) heap.push_back(Pending{m.log_time, offset, 0, m});
  std::make_heap(heap.begin(), heap.end(), Later{});

  auto load = [&](const ChunkRef& r) {
    const Context ctx{&name, "chunk", r.offset};
    const std::string hdr = source_->read(r.offset, kRecordHeaderSize);
    const uint64_t len = get_le<uint64_t>(hdr.data() + 1);
    if (uint8_t(hdr[0]) != kChunk) ctx.fail("the chunk index points at a " + std::string(record_name(uint8_t(hdr[0]))) + " record");
    if (len != r.length - kRecordHeaderSize) ctx.fail("record length " + std::to_string(len) + " disagrees with the chunk index");
    const std::string content = source_->read(r.offset + kRecordHeaderSize, len);
    Cursor c(content, ctx);
    const std::string records = chunk_records(parse_chunk(c), ctx);
    uint32_t index = 0;
    for_each_chunk_record(records, ctx, [&](uint8_t op, std::string_view body, const Context& ictx) {
      if (op != kMessage) return;
      Cursor mc(body, ictx);
      Message m = parse_message(mc);
      if (!channels_.count(m.channel_id)) ictx.fail("message on unknown channel " + std::to_string(m.channel_id));
      if (m.log_time < start) return;
      heap.push_back(Pending{m.log_time, r.offset, index++, std::move(m)});
      std::push_heap(heap.begin(), heap.end(), Later{});
    });
  };

  std::size_t next = 0;
  for (;;) {
    // A chunk must be opened before any message later than its start is visited: it may hold earlier ones.
    while (next < todo.size() && (heap.empty() || todo[next].start_time <= heap.front().log_time)) load(todo[next++]);
    if (heap.empty()) return;
    std::pop_heap(heap.begin(), heap.end(), Later{});
    Pending p = std::move(heap.back());
    heap.pop_back();
    const auto ch = channels_.find(p.message.channel_id);
    if (ch == channels_.end())
      throw std::runtime_error(where("message", p.file_order) + ": message on unknown channel " +
                               std::to_string(p.message.channel_id));
    if (!visit(ch->second, p.message)) return;
  }
}

}  // namespace arsim::mcap
