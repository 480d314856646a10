// Tests of the MCAP writer and reader (proto/mcap): round trips for each compression, the summary, seeking,
// truncation at every byte, CRC errors, unknown records, hostile input, and a cross-check against the official
// Python reader (tests/mcap_independent_reader.py in .venv-test/, made by deploy/setup-test-tools.sh).
#include "mcap/mcap.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#ifndef ARSIM_SOURCE_DIR
#define ARSIM_SOURCE_DIR "."
#endif

namespace mcap = arsim::mcap;

namespace {

// ---- helpers -----------------------------------------------------------------------------------------------

class TempDir {
 public:
  TempDir() {
    std::string tmpl = (std::getenv("TMPDIR") ? std::string(std::getenv("TMPDIR")) : std::string("/tmp")) + "/test_mcap.XXXXXX";
    if (!::mkdtemp(tmpl.data())) throw std::runtime_error("mkdtemp failed");
    path_ = tmpl;
  }
  ~TempDir() { std::system(("rm -rf '" + path_ + "'").c_str()); }
  std::string file(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

void spit(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

const char* kTopics[3] = {"/camera/depth", "/imu", "/particles"};

struct Written {
  std::vector<mcap::Message> messages;  // in write (= file) order
  std::vector<std::size_t> flushed_after;  // message counts at each explicit flush
};

// Payload of message i: varied sizes, compressible but not constant, and never containing the MCAP magic.
std::string payload(std::size_t i) {
  std::string s(8 + (i * 37) % 200, '\0');
  for (std::size_t k = 0; k < s.size(); ++k) s[k] = static_cast<char>('a' + (i * 7 + k * (i % 5 + 1)) % 26);
  return s;
}

// Writes n messages round-robin over 3 channels. `time_of(i)` gives message i's log_time; every `flush_every`
// messages (0: never) the open chunk is flushed explicitly.
template <typename TimeOf>
Written write_file(const std::string& path, mcap::WriterOptions opt, std::size_t n, TimeOf time_of,
                   std::size_t flush_every = 0) {
  Written w;
  mcap::Writer writer(path, opt);
  const uint16_t s1 = writer.add_schema("arsim.Frame", "protobuf", std::string("\x0a\x05hello\x00\x01", 9));
  const uint16_t s2 = writer.add_schema("arsim.Imu", "jsonschema", "{\"type\":\"object\"}");
  uint16_t ch[3];
  ch[0] = writer.add_channel(s1, kTopics[0], "protobuf", {{"frame_id", "depth"}, {"rate", "30"}});
  ch[1] = writer.add_channel(s2, kTopics[1], "json");
  ch[2] = writer.add_channel(0, kTopics[2], "x-arsim-particles", {{"codec", "v1"}});
  for (std::size_t i = 0; i < n; ++i) {
    mcap::Message m;
    m.channel_id = ch[i % 3];
    m.sequence = static_cast<uint32_t>(i);
    m.log_time = time_of(i);
    m.publish_time = m.log_time - 5;
    m.data = payload(i);
    writer.write(m);
    w.messages.push_back(std::move(m));
    if (flush_every && (i + 1) % flush_every == 0) {
      writer.flush();
      w.flushed_after.push_back(i + 1);
    }
  }
  writer.close();
  return w;
}

uint64_t monotonic_time(std::size_t i) { return 1'000'000 + 1000 * uint64_t(i); }

// Mostly increasing with jumps backwards and runs of equal times, so chunks overlap in time and the
// reader's merge and its stability for equal times are both exercised.
uint64_t jittered_time(std::size_t i) {
  uint64_t t = 5'000'000 + 1000 * uint64_t(i);
  if (i % 5 == 0) t -= 40'000;
  if (i % 11 == 0) t = 5'000'000 + 1000 * uint64_t(i / 11 * 11);
  return t;
}

std::vector<mcap::Message> read_all(const mcap::Reader& r, uint64_t start = 0) {
  std::vector<mcap::Message> out;
  r.read_messages([&](const mcap::Channel& c, const mcap::Message& m) {
    EXPECT_EQ(c.id, m.channel_id);
    out.push_back(m);
    return true;
  }, start);
  return out;
}

std::vector<mcap::Message> in_log_time_order(std::vector<mcap::Message> v) {
  std::stable_sort(v.begin(), v.end(), [](const mcap::Message& a, const mcap::Message& b) { return a.log_time < b.log_time; });
  return v;
}

::testing::AssertionResult same_messages(const std::vector<mcap::Message>& got, const std::vector<mcap::Message>& want) {
  if (got.size() != want.size())
    return ::testing::AssertionFailure() << "got " << got.size() << " messages, want " << want.size();
  for (std::size_t i = 0; i < got.size(); ++i) {
    const auto &a = got[i], &b = want[i];
    if (a.channel_id != b.channel_id || a.sequence != b.sequence || a.log_time != b.log_time ||
        a.publish_time != b.publish_time || a.data != b.data)
      return ::testing::AssertionFailure() << "message " << i << " differs: got seq " << a.sequence << " t " << a.log_time
                                           << ", want seq " << b.sequence << " t " << b.log_time;
  }
  return ::testing::AssertionSuccess();
}

std::string expect_throw_message(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  ADD_FAILURE() << "no std::runtime_error thrown";
  return {};
}

// ---- a tiny independent MCAP encoder, for hand-made files the Writer would never produce ---------------------

std::string le(uint64_t v, int bytes) {
  std::string s;
  for (int i = 0; i < bytes; ++i) s.push_back(static_cast<char>((v >> (8 * i)) & 0xFF));
  return s;
}
std::string str(const std::string& s) { return le(s.size(), 4) + s; }
std::string record(uint8_t op, const std::string& content) { return std::string(1, char(op)) + le(content.size(), 8) + content; }
const std::string kMagic("\x89MCAP0\r\n", 8);

std::string header_record() { return record(0x01, str("") + str("hand-made")); }
std::string footer_record(uint64_t summary_start, uint64_t summary_offset_start, uint32_t crc) {
  return record(0x02, le(summary_start, 8) + le(summary_offset_start, 8) + le(crc, 4));
}
std::string message_record(uint16_t channel, uint32_t seq, uint64_t t, const std::string& data) {
  return record(0x05, le(channel, 2) + le(seq, 4) + le(t, 8) + le(t, 8) + data);
}
std::string chunk_record(uint64_t start, uint64_t end, const std::string& records, const std::string& compression = "",
                         uint64_t uncompressed_size = ~uint64_t(0), bool with_crc = true) {
  if (uncompressed_size == ~uint64_t(0)) uncompressed_size = records.size();
  const uint32_t crc = with_crc ? mcap::crc32(records.data(), records.size()) : 0;
  return record(0x06, le(start, 8) + le(end, 8) + le(uncompressed_size, 8) + le(crc, 4) + str(compression) +
                          le(records.size(), 8) + records);
}

// Offsets (end of each Chunk record) found by walking the top-level records of a complete file.
std::vector<uint64_t> chunk_ends(const std::string& file) {
  std::vector<uint64_t> ends;
  uint64_t pos = 8;
  while (pos + 9 <= file.size()) {
    const uint8_t op = static_cast<uint8_t>(file[pos]);
    uint64_t len = 0;
    for (int i = 0; i < 8; ++i) len |= uint64_t(static_cast<unsigned char>(file[pos + 1 + i])) << (8 * i);
    if (op == 0x06) ends.push_back(pos + 9 + len);
    if (op == 0x0F) break;  // Data End
    pos += 9 + len;
  }
  return ends;
}

// ---- tests ---------------------------------------------------------------------------------------------------

TEST(McapCrc32, KnownVectorsAndIncremental) {
  EXPECT_EQ(mcap::crc32("", 0), 0u);
  EXPECT_EQ(mcap::crc32("123456789", 9), 0xCBF43926u);
  EXPECT_EQ(mcap::crc32("The quick brown fox jumps over the lazy dog", 43), 0x414FA339u);
  std::string big(100'003, '\0');
  std::mt19937 rng(7);
  for (auto& c : big) c = static_cast<char>(rng());
  uint32_t bitwise = 0xFFFFFFFFu;  // reference: the bit-at-a-time definition
  for (unsigned char b : big) {
    bitwise ^= b;
    for (int k = 0; k < 8; ++k) bitwise = (bitwise & 1) ? (bitwise >> 1) ^ 0xEDB88320u : bitwise >> 1;
  }
  bitwise = ~bitwise;
  EXPECT_EQ(mcap::crc32(big.data(), big.size()), bitwise);
  const uint32_t part = mcap::crc32(big.data(), 12'345);
  EXPECT_EQ(mcap::crc32(big.data() + 12'345, big.size() - 12'345, part), bitwise);
}

std::string compression_param_name(const ::testing::TestParamInfo<mcap::Compression>& p) {
  switch (p.param) {
    case mcap::Compression::None: return "None";
    case mcap::Compression::Lz4: return "Lz4";
    case mcap::Compression::Zstd: break;
  }
  return "Zstd";
}

class McapRoundTrip : public ::testing::TestWithParam<mcap::Compression> {};

TEST_P(McapRoundTrip, ThousandsOfMessagesOverThreeChannels) {
  TempDir dir;
  const std::string path = dir.file("rt.mcap");
  mcap::WriterOptions opt;
  opt.compression = GetParam();
  opt.chunk_size = 32 << 10;  // many chunks
  opt.profile = "x-arsim";
  const Written w = write_file(path, opt, 6000, jittered_time);

  const mcap::Reader r(path);
  EXPECT_TRUE(r.indexed());
  EXPECT_FALSE(r.truncated()) << r.truncation_reason();
  EXPECT_EQ(r.profile(), "x-arsim");
  EXPECT_EQ(r.library(), "arsim");
  EXPECT_GT(r.chunk_count(), 10u);

  ASSERT_EQ(r.schemas().size(), 2u);
  EXPECT_EQ(r.schemas().at(1).name, "arsim.Frame");
  EXPECT_EQ(r.schemas().at(1).encoding, "protobuf");
  EXPECT_EQ(r.schemas().at(1).data, std::string("\x0a\x05hello\x00\x01", 9));
  EXPECT_EQ(r.schemas().at(2).data, "{\"type\":\"object\"}");
  ASSERT_EQ(r.channels().size(), 3u);
  EXPECT_EQ(r.channels().at(1).topic, kTopics[0]);
  EXPECT_EQ(r.channels().at(1).schema_id, 1);
  EXPECT_EQ(r.channels().at(1).metadata, (std::map<std::string, std::string>{{"frame_id", "depth"}, {"rate", "30"}}));
  EXPECT_EQ(r.channels().at(2).message_encoding, "json");
  EXPECT_TRUE(r.channels().at(2).metadata.empty());
  EXPECT_EQ(r.channels().at(3).schema_id, 0);

  // The summary's Statistics.
  uint64_t lo = ~uint64_t(0), hi = 0;
  for (const auto& m : w.messages) lo = std::min(lo, m.log_time), hi = std::max(hi, m.log_time);
  EXPECT_EQ(r.message_count(), 6000u);
  EXPECT_EQ(r.start_time(), lo);
  EXPECT_EQ(r.end_time(), hi);

  const auto got = read_all(r);
  EXPECT_TRUE(same_messages(got, in_log_time_order(w.messages)));

  // Stop early: visit returning false ends the walk.
  std::size_t visited = 0;
  r.read_messages([&](const mcap::Channel&, const mcap::Message&) { return ++visited < 10; });
  EXPECT_EQ(visited, 10u);

  // Compression actually happened (the payloads are very compressible).
  struct stat st {};
  ASSERT_EQ(::stat(path.c_str(), &st), 0);
  uint64_t raw = 0;
  for (const auto& m : w.messages) raw += m.data.size();
  if (GetParam() != mcap::Compression::None) {
    EXPECT_LT(uint64_t(st.st_size), raw / 2);
  }
}

INSTANTIATE_TEST_SUITE_P(AllCompressions, McapRoundTrip,
                         ::testing::Values(mcap::Compression::None, mcap::Compression::Lz4, mcap::Compression::Zstd),
                         compression_param_name);

TEST(McapReader, LinearScanOfTruncatedFileMatchesIndexedRead) {
  TempDir dir;
  const std::string path = dir.file("t.mcap");
  mcap::WriterOptions opt;
  opt.chunk_size = 16 << 10;
  const Written w = write_file(path, opt, 3000, jittered_time);
  std::string bytes = slurp(path);
  bytes.pop_back();  // no trailing magic: the reader must scan
  const auto r = mcap::Reader::from_buffer(bytes, "cut.mcap");
  EXPECT_FALSE(r.indexed());
  EXPECT_TRUE(r.truncated());
  EXPECT_NE(r.truncation_reason().find("after its data section"), std::string::npos) << r.truncation_reason();
  EXPECT_EQ(r.message_count(), 3000u);
  EXPECT_EQ(r.channels().size(), 3u);
  EXPECT_EQ(r.schemas().size(), 2u);
  EXPECT_TRUE(same_messages(read_all(r), in_log_time_order(w.messages)));
  EXPECT_TRUE(same_messages(read_all(r, 2'000'000 + 5'000'000), read_all(mcap::Reader(path), 2'000'000 + 5'000'000)));
}

TEST(McapReader, SeekingSkipsEarlierChunks) {
  TempDir dir;
  const std::string path = dir.file("seek.mcap");
  mcap::WriterOptions opt;
  opt.compression = mcap::Compression::None;
  const Written w = write_file(path, opt, 10'000, monotonic_time, 500);  // 20 chunks of 500 messages
  const mcap::Reader r(path);
  ASSERT_TRUE(r.indexed());
  ASSERT_EQ(r.chunk_count(), 20u);

  const uint64_t start = w.messages[7'250].log_time;
  const auto got = read_all(r, start);
  const std::vector<mcap::Message> want(w.messages.begin() + 7'250, w.messages.end());
  EXPECT_TRUE(same_messages(got, want));
  EXPECT_EQ(read_all(r, w.messages.back().log_time + 1).size(), 0u);
  EXPECT_EQ(read_all(r, w.messages.back().log_time).size(), 1u);

  // Proof that the earlier chunks are not read: break the first chunk's CRC (the summary's CRC does not cover
  // the data section, so the file still opens through its index). A full read now fails; a seek past it does not.
  std::string bytes = slurp(path);
  const std::string first = payload(3);
  const std::size_t at = bytes.find(first);
  ASSERT_NE(at, std::string::npos);
  ASSERT_LT(at, chunk_ends(bytes).at(0));
  bytes[at] ^= 0x20;
  const auto broken = mcap::Reader::from_buffer(bytes, "broken.mcap");
  ASSERT_TRUE(broken.indexed());
  const std::string err = expect_throw_message([&] { read_all(broken); });
  EXPECT_NE(err.find("uncompressed CRC mismatch"), std::string::npos) << err;
  EXPECT_TRUE(same_messages(read_all(broken, w.messages[500].log_time), {w.messages.begin() + 500, w.messages.end()}));
}

// Cuts a file at every byte (or every `stride` bytes) and checks that each prefix opens as truncated and yields
// exactly the messages of the chunks that are complete in it.
void check_every_cut(const std::string& bytes, const Written& w, std::size_t stride) {
  const std::vector<uint64_t> ends = chunk_ends(bytes);
  ASSERT_EQ(ends.size(), w.flushed_after.size());
  for (std::size_t cut = 0; cut < bytes.size(); cut += stride) {
    SCOPED_TRACE("cut at " + std::to_string(cut) + " of " + std::to_string(bytes.size()));
    std::size_t complete = 0;  // chunks wholly inside the prefix
    while (complete < ends.size() && ends[complete] <= cut) ++complete;
    const std::size_t n = complete ? w.flushed_after[complete - 1] : 0;
    std::vector<mcap::Message> got;
    bool truncated = false;
    std::string reason;
    try {
      const auto r = mcap::Reader::from_buffer(bytes.substr(0, cut), "cut.mcap");
      truncated = r.truncated();
      reason = r.truncation_reason();
      ASSERT_EQ(r.message_count(), n);
      if (complete) {
        ASSERT_EQ(r.channels().size(), 3u);
      }
      got = read_all(r);
    } catch (const std::exception& e) {
      FAIL() << e.what();
    }
    ASSERT_TRUE(truncated);
    ASSERT_FALSE(reason.empty());
    ASSERT_TRUE(same_messages(got, {w.messages.begin(), w.messages.begin() + static_cast<std::ptrdiff_t>(n)}));
  }
  const auto whole = mcap::Reader::from_buffer(bytes);
  EXPECT_FALSE(whole.truncated());
  EXPECT_TRUE(same_messages(read_all(whole), w.messages));
}

class McapTruncation : public ::testing::TestWithParam<mcap::Compression> {};

TEST_P(McapTruncation, EveryByteOfSmallMultiChunkFile) {
  TempDir dir;
  mcap::WriterOptions opt;
  opt.compression = GetParam();
  const Written w = write_file(dir.file("small.mcap"), opt, 45, monotonic_time, 9);  // 5 chunks
  const std::string bytes = slurp(dir.file("small.mcap"));
  ASSERT_EQ(w.flushed_after.size(), 5u);
  check_every_cut(bytes, w, 1);
}

TEST_P(McapTruncation, StrideThroughLargerFile) {
  TempDir dir;
  mcap::WriterOptions opt;
  opt.compression = GetParam();
  const Written w = write_file(dir.file("big.mcap"), opt, 3000, monotonic_time, 200);  // 15 chunks
  check_every_cut(slurp(dir.file("big.mcap")), w, 509);
}

INSTANTIATE_TEST_SUITE_P(AllCompressions, McapTruncation,
                         ::testing::Values(mcap::Compression::None, mcap::Compression::Lz4, mcap::Compression::Zstd),
                         compression_param_name);

TEST(McapReader, KilledWriterLeavesReadableFile) {
  TempDir dir;
  const std::string path = dir.file("killed.mcap");
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {  // the recorder: flushes every 100 messages, then dies by SIGKILL mid-chunk
    mcap::Writer writer(path);
    const uint16_t ch = writer.add_channel(0, "/imu", "json");
    for (uint32_t i = 0; i < 1050; ++i) {
      writer.write(mcap::Message{ch, i, 1000 + i, 1000 + i, payload(i)});
      if ((i + 1) % 100 == 0) writer.flush();
    }
    ::raise(SIGKILL);
    ::_exit(1);
  }
  int status = 0;
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL);
  const mcap::Reader r(path);
  EXPECT_TRUE(r.truncated());
  EXPECT_EQ(r.message_count(), 1000u);
  const auto got = read_all(r);
  ASSERT_EQ(got.size(), 1000u);
  EXPECT_EQ(got.back().sequence, 999u);
  EXPECT_EQ(got.back().data, payload(999));
}

TEST(McapReader, FlushedFileReadableWhileWriterIsOpen) {
  TempDir dir;
  const std::string path = dir.file("live.mcap");
  mcap::Writer writer(path);
  const uint16_t ch = writer.add_channel(0, "/a", "json");
  for (uint32_t i = 0; i < 10; ++i) writer.write(mcap::Message{ch, i, i, i, "x"});
  EXPECT_EQ(mcap::Reader(path).message_count(), 0u);  // still in the open chunk
  writer.flush();
  const mcap::Reader r(path);
  EXPECT_TRUE(r.truncated());
  EXPECT_EQ(r.message_count(), 10u);
  writer.close();
  EXPECT_FALSE(mcap::Reader(path).truncated());
}

TEST(McapReader, CorruptedChunkCrcIsAClearError) {
  TempDir dir;
  const std::string path = dir.file("crc.mcap");
  mcap::WriterOptions opt;
  opt.compression = mcap::Compression::None;
  write_file(path, opt, 300, monotonic_time, 100);
  std::string bytes = slurp(path);
  const std::size_t at = bytes.find(payload(150));
  ASSERT_NE(at, std::string::npos);
  bytes[at + 3] ^= 0x01;
  spit(path, bytes);

  // Indexed: the summary opens; the chunk fails when read.
  const mcap::Reader r(path);
  const std::string err = expect_throw_message([&] { read_all(r); });
  EXPECT_NE(err.find(path + ": chunk at offset "), std::string::npos) << err;
  EXPECT_NE(err.find(": uncompressed CRC mismatch"), std::string::npos) << err;
  // Truncated (linear scan at open): the open itself fails, naming the same chunk.
  spit(path, bytes.substr(0, bytes.size() - 1));
  const std::string err2 = expect_throw_message([&] { mcap::Reader{path}; });
  EXPECT_NE(err2.find("uncompressed CRC mismatch"), std::string::npos) << err2;
  EXPECT_EQ(err.substr(0, err.find(": uncompressed")), err2.substr(0, err2.find(": uncompressed")));
}

TEST(McapReader, CorruptedCompressedChunkIsAnError) {
  for (auto c : {mcap::Compression::Lz4, mcap::Compression::Zstd}) {
    TempDir dir;
    mcap::WriterOptions opt;
    opt.compression = c;
    write_file(dir.file("c.mcap"), opt, 300, monotonic_time, 100);
    std::string bytes = slurp(dir.file("c.mcap"));
    const std::vector<uint64_t> ends = chunk_ends(bytes);
    bytes[ends[1] - 40] ^= 0x5A;  // inside the second chunk's compressed records
    const auto r = mcap::Reader::from_buffer(bytes, "c.mcap");
    const std::string err = expect_throw_message([&] { read_all(r); });
    EXPECT_NE(err.find("c.mcap: chunk at offset "), std::string::npos) << err;
  }
}

TEST(McapReader, CorruptedSummaryCrcIsAClearError) {
  TempDir dir;
  const std::string path = dir.file("s.mcap");
  write_file(path, {}, 100, monotonic_time);
  std::string bytes = slurp(path);
  const std::size_t at = bytes.rfind(kTopics[1]);  // the channel's copy in the summary
  ASSERT_NE(at, std::string::npos);
  bytes[at + 1] ^= 0x01;
  const std::string err = expect_throw_message([&] { mcap::Reader::from_buffer(bytes, "s.mcap"); });
  EXPECT_NE(err.find("s.mcap: footer at offset " + std::to_string(bytes.size() - 37) + ": summary CRC mismatch"),
            std::string::npos)
      << err;
}

// A hand-made file with unknown opcodes at the top level, inside a chunk and in the summary, and known records
// extended with trailing fields a future spec version might add: the reader must skip what it does not know.
std::string file_with_unknown_records(bool with_summary) {
  const std::string schema = record(0x03, le(1, 2) + str("S") + str("jsonschema") + str("{}") + "future-field");
  const std::string channel =
      record(0x04, le(7, 2) + le(1, 2) + str("/x") + str("json") + le(0, 4) + "more-future-fields");
  const std::string records = schema + channel + record(0x90, "inside a chunk") + message_record(7, 1, 50, "m1") +
                              record(0xFF, "") + message_record(7, 2, 60, "m2");
  std::string f = kMagic + header_record() + record(0x80, std::string(100, 'u'));
  const uint64_t chunk_offset = f.size();
  const std::string chunk = chunk_record(50, 60, records);
  f += chunk + record(0x7F, "reserved, unknown") + record(0x0F, le(0, 4));
  if (!with_summary) return f + footer_record(0, 0, 0) + kMagic;
  const uint64_t summary_start = f.size();
  std::string s = channel + record(0xAB, "unknown summary record");
  s += record(0x0B, le(2, 8) + le(1, 2) + le(1, 4) + le(0, 4) + le(0, 4) + le(1, 4) + le(50, 8) + le(60, 8) +
                        le(10, 4) + le(7, 2) + le(2, 8));
  s += record(0x08, le(50, 8) + le(60, 8) + le(chunk_offset, 8) + le(chunk.size(), 8) + le(0, 4) + le(0, 8) + str("") +
                        le(records.size(), 8) + le(records.size(), 8));
  s = schema + s;
  const std::string footer_head = std::string(1, '\x02') + le(20, 8) + le(summary_start, 8) + le(0, 8);
  const std::string covered = s + footer_head;
  return f + s + footer_head + le(mcap::crc32(covered.data(), covered.size()), 4) + kMagic;
}

TEST(McapReader, UnknownOpcodesAndFieldsAreSkipped) {
  for (bool with_summary : {false, true}) {
    SCOPED_TRACE(with_summary ? "with summary" : "without summary");
    const std::string bytes = file_with_unknown_records(with_summary);
    for (const std::string& variant : {bytes, bytes.substr(0, bytes.size() - 3)}) {
      const auto r = mcap::Reader::from_buffer(variant, "unknown.mcap");
      EXPECT_EQ(r.indexed(), with_summary && variant.size() == bytes.size());
      EXPECT_EQ(r.truncated(), variant.size() != bytes.size());
      ASSERT_EQ(r.channels().size(), 1u);
      EXPECT_EQ(r.channels().at(7).topic, "/x");
      EXPECT_EQ(r.schemas().at(1).data, "{}");
      EXPECT_EQ(r.message_count(), 2u);
      EXPECT_EQ(r.start_time(), 50u);
      EXPECT_EQ(r.end_time(), 60u);
      const auto got = read_all(r);
      ASSERT_EQ(got.size(), 2u);
      EXPECT_EQ(got[0].data, "m1");
      EXPECT_EQ(got[1].data, "m2");
    }
  }
}

TEST(McapReader, DataSectionCrcCheckedByLinearScan) {
  // The writer's own file with its summary dropped from the footer: a complete file the reader must scan,
  // checking the Data End's CRC of everything before it (magic included, as the spec's data section CRC is).
  TempDir dir;
  const Written w = write_file(dir.file("d.mcap"), {}, 500, jittered_time, 100);
  std::string bytes = slurp(dir.file("d.mcap"));
  bytes.replace(bytes.size() - 8 - 20, 20, std::string(20, '\0'));  // summary_start, summary_offset_start, crc
  const auto r = mcap::Reader::from_buffer(bytes, "d.mcap");
  EXPECT_FALSE(r.indexed());
  EXPECT_FALSE(r.truncated());
  EXPECT_TRUE(same_messages(read_all(r), in_log_time_order(w.messages)));
  // A hand-made file whose Data End CRC is wrong.
  std::string f = kMagic + header_record() + record(0x04, le(1, 2) + le(0, 2) + str("/u") + str("json") + le(0, 4));
  const uint32_t good = mcap::crc32(f.data(), f.size());
  const std::string tail = footer_record(0, 0, 0) + kMagic;
  EXPECT_NO_THROW(mcap::Reader::from_buffer(f + record(0x0F, le(good, 4)) + tail));
  const std::string err =
      expect_throw_message([&] { mcap::Reader::from_buffer(f + record(0x0F, le(good ^ 1, 4)) + tail, "bad.mcap"); });
  EXPECT_NE(err.find("bad.mcap: data end at offset " + std::to_string(f.size()) + ": data section CRC mismatch"),
            std::string::npos)
      << err;
}

TEST(McapReader, SpecEmptyFileAndMessagesOutsideChunks) {
  // The spec's smallest valid file: [Header][Footer].
  const auto empty = mcap::Reader::from_buffer(kMagic + header_record() + footer_record(0, 0, 0) + kMagic);
  EXPECT_FALSE(empty.truncated());
  EXPECT_EQ(empty.message_count(), 0u);
  EXPECT_TRUE(read_all(empty).empty());
  // Unchunked messages (other writers may do this), out of order, with an unchunked channel.
  const std::string f = kMagic + header_record() + record(0x04, le(1, 2) + le(0, 2) + str("/u") + str("json") + le(0, 4)) +
                        message_record(1, 0, 30, "c") + message_record(1, 1, 10, "a") + message_record(1, 2, 20, "b") +
                        record(0x0F, le(0, 4)) + footer_record(0, 0, 0) + kMagic;
  const auto r = mcap::Reader::from_buffer(f);
  EXPECT_EQ(r.message_count(), 3u);
  EXPECT_EQ(r.start_time(), 10u);
  EXPECT_EQ(r.end_time(), 30u);
  std::string order;
  r.read_messages([&](const mcap::Channel&, const mcap::Message& m) { order += m.data; return true; });
  EXPECT_EQ(order, "abc");
  order.clear();
  r.read_messages([&](const mcap::Channel&, const mcap::Message& m) { order += m.data; return true; }, 15);
  EXPECT_EQ(order, "bc");
}

TEST(McapReader, EmptyWriterFile) {
  TempDir dir;
  { mcap::Writer w(dir.file("e.mcap")); }  // the destructor closes
  const mcap::Reader r(dir.file("e.mcap"));
  EXPECT_TRUE(r.indexed());
  EXPECT_FALSE(r.truncated());
  EXPECT_EQ(r.message_count(), 0u);
  EXPECT_EQ(r.chunk_count(), 0u);
}

TEST(McapReader, GarbageIsAnExceptionNotACrash) {
  EXPECT_NE(expect_throw_message([] { mcap::Reader::from_buffer("hello, world, not mcap", "g.bin"); })
                .find("g.bin: not an MCAP file (bad magic)"),
            std::string::npos);
  EXPECT_NE(expect_throw_message([] { mcap::Reader::from_buffer(std::string("\x89MCAP1\r\n", 8), "v1.mcap"); })
                .find("unsupported MCAP major version '1'"),
            std::string::npos);
  EXPECT_NE(expect_throw_message([] { mcap::Reader("/nonexistent/dir/x.mcap"); }).find("/nonexistent/dir/x.mcap: cannot open"),
            std::string::npos);
  EXPECT_NE(expect_throw_message([] { mcap::Reader("/tmp"); }).find("/tmp: cannot read: is a directory"), std::string::npos);

  std::mt19937_64 rng(42);
  std::size_t opened = 0, threw = 0;
  for (int i = 0; i < 3000; ++i) {
    std::string bytes(rng() % 600, '\0');
    for (auto& c : bytes) c = static_cast<char>(rng());
    // Half of them get a valid start, so the reader gets past the magic into the records.
    if (i % 2) bytes = kMagic + header_record() + bytes;
    if (i % 4 == 3) bytes += footer_record(rng() % (bytes.size() + 40), rng() % 3 ? 0 : rng() % bytes.size(), rng() % 2) + kMagic;
    try {
      const auto r = mcap::Reader::from_buffer(bytes, "garbage");
      read_all(r);
      ++opened;
    } catch (const std::runtime_error& e) {
      EXPECT_EQ(std::string(e.what()).rfind("garbage: ", 0), 0u) << e.what();
      ++threw;
    }
  }
  EXPECT_EQ(opened + threw, 3000u);
  EXPECT_GT(threw, 1400u);  // nearly every one without the magic, and more
}

TEST(McapReader, HostileLengthsDoNotAllocate) {
  // A chunk claiming an exabyte of records, in a complete file: an error, not an allocation.
  const std::string huge_records = record(0x06, le(0, 8) + le(0, 8) + le(uint64_t(1) << 60, 8) + le(0, 4) + str("zstd") +
                                                    le(uint64_t(1) << 62, 8) + "xx");
  std::string f = kMagic + header_record() + huge_records + record(0x0F, le(0, 4)) + footer_record(0, 0, 0) + kMagic;
  std::string err = expect_throw_message([&] { mcap::Reader::from_buffer(f, "h.mcap"); });
  EXPECT_NE(err.find("h.mcap: chunk at offset 34: records of"), std::string::npos) << err;
  // The same as the last record of a truncated file: it is where the file ends.
  const auto r = mcap::Reader::from_buffer(kMagic + header_record() + record(0x06, std::string(10, '\0')).substr(0, 15));
  EXPECT_TRUE(r.truncated());
  // A real zstd frame claiming a huge uncompressed size: bounded by what decompression produces.
  TempDir dir;
  mcap::WriterOptions opt;
  opt.compression = mcap::Compression::Zstd;
  write_file(dir.file("z.mcap"), opt, 30, monotonic_time);
  std::string bytes = slurp(dir.file("z.mcap"));
  const uint64_t first_chunk = 8 + 9 + (bytes[9] & 0xFF);  // the header's length fits one byte here
  ASSERT_EQ(bytes[first_chunk], '\x06');
  bytes.replace(first_chunk + 9 + 16, 8, le(uint64_t(2) << 30, 8));  // uncompressed_size: 2 GiB
  err = expect_throw_message([&] { read_all(mcap::Reader::from_buffer(bytes, "z.mcap")); });
  EXPECT_NE(err.find("z.mcap: chunk at offset 30: records are "), std::string::npos) << err;
  EXPECT_NE(err.find(" bytes, uncompressed_size says 2147483648"), std::string::npos) << err;
  bytes.replace(first_chunk + 9 + 16, 8, le(uint64_t(1) << 50, 8));
  err = expect_throw_message([&] { read_all(mcap::Reader::from_buffer(bytes, "z.mcap")); });
  EXPECT_NE(err.find("exceeds the reader's limit"), std::string::npos) << err;
  // A chunk index pointing outside the data section.
  std::string idx = file_with_unknown_records(true);
  const std::size_t ci = idx.find(std::string("\x08", 1) + le(8 + 8 + 8 + 8 + 4 + 8 + 4 + 8 + 8, 8));
  ASSERT_NE(ci, std::string::npos);
  idx.replace(ci + 9 + 16, 8, le(uint64_t(1) << 40, 8));  // chunk_start_offset
  err = expect_throw_message([&] { mcap::Reader::from_buffer(idx, "i.mcap"); });
  EXPECT_NE(err.find("summary CRC mismatch"), std::string::npos) << err;
  idx.replace(idx.size() - 12, 4, le(0, 4));  // summary_crc 0: not checked, so the index itself is
  err = expect_throw_message([&] { mcap::Reader::from_buffer(idx, "i.mcap"); });
  EXPECT_NE(err.find("i.mcap: chunk index at offset "), std::string::npos) << err;
  EXPECT_NE(err.find("is outside the data section"), std::string::npos) << err;
}

TEST(McapWriter, ErrorsNameThePath) {
  EXPECT_NE(expect_throw_message([] { mcap::Writer("/nonexistent/dir/out.mcap"); }).find("/nonexistent/dir/out.mcap: cannot create"),
            std::string::npos);
  TempDir dir;
  mcap::Writer w(dir.file("w.mcap"));
  EXPECT_NE(expect_throw_message([&] { w.add_channel(9, "/t", "json"); }).find("unknown schema id 9"), std::string::npos);
  EXPECT_NE(expect_throw_message([&] { w.write(mcap::Message{3, 0, 0, 0, ""}); }).find("unknown channel id 3"),
            std::string::npos);
  w.close();
  EXPECT_TRUE(w.closed());
  EXPECT_NE(expect_throw_message([&] { w.write(mcap::Message{}); }).find("after close"), std::string::npos);
}

// ---- the official Python reader as an independent check -------------------------------------------------------

std::string run_independent_reader(const std::string& file, std::string& stderr_text, int& rc) {
  const std::string root = ARSIM_SOURCE_DIR;
  const std::string err_path = file + ".stderr";
  const std::string cmd = "'" + root + "/.venv-test/bin/python' '" + root + "/tests/mcap_independent_reader.py' '" + file +
                          "' 2>'" + err_path + "'";
  std::string out;
  FILE* p = ::popen(cmd.c_str(), "r");
  if (!p) return out;
  char buf[4096];
  std::size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  rc = ::pclose(p);
  stderr_text = slurp(err_path);
  return out;
}

class McapIndependentReader : public ::testing::TestWithParam<mcap::Compression> {};

TEST_P(McapIndependentReader, CountsAgree) {
  const std::string python = std::string(ARSIM_SOURCE_DIR) + "/.venv-test/bin/python";
  if (::access(python.c_str(), X_OK) != 0)
    GTEST_SKIP() << python << " is missing: run deploy/setup-test-tools.sh to install the official mcap reader";
  TempDir dir;
  const std::string path = dir.file("independent.mcap");
  mcap::WriterOptions opt;
  opt.compression = GetParam();
  opt.chunk_size = 24 << 10;
  const Written w = write_file(path, opt, 3001, jittered_time);
  std::map<std::string, std::size_t> counts;
  for (const auto& m : w.messages) ++counts[kTopics[(m.channel_id - 1) % 3]];
  std::string want = "{";
  for (const auto& [topic, n] : counts) want += (want.size() > 1 ? ", \"" : "\"") + topic + "\": " + std::to_string(n);
  want += "}\n";

  std::string err;
  int rc = -1;
  const std::string out = run_independent_reader(path, err, rc);
  EXPECT_EQ(rc, 0) << err;
  EXPECT_EQ(out, want) << err;
  // And our reader agrees with the same numbers.
  const mcap::Reader r(path);
  std::map<std::string, std::size_t> ours;
  r.read_messages([&](const mcap::Channel& c, const mcap::Message&) { ++ours[c.topic]; return true; });
  EXPECT_EQ(ours, counts);
}

TEST(McapIndependentReaderSelfCheck, RejectsACorruptFile) {
  const std::string python = std::string(ARSIM_SOURCE_DIR) + "/.venv-test/bin/python";
  if (::access(python.c_str(), X_OK) != 0)
    GTEST_SKIP() << python << " is missing: run deploy/setup-test-tools.sh to install the official mcap reader";
  TempDir dir;
  const std::string path = dir.file("bad.mcap");
  mcap::WriterOptions opt;
  opt.compression = mcap::Compression::None;
  write_file(path, opt, 100, monotonic_time);
  std::string bytes = slurp(path);
  bytes[bytes.find(payload(50)) + 2] ^= 1;  // breaks the chunk CRC
  spit(path, bytes);
  std::string err;
  int rc = 0;
  run_independent_reader(path, err, rc);
  EXPECT_NE(rc, 0) << "the independent reader accepted a file with a bad chunk CRC";
}

INSTANTIATE_TEST_SUITE_P(AllCompressions, McapIndependentReader,
                         ::testing::Values(mcap::Compression::Zstd, mcap::Compression::Lz4, mcap::Compression::None),
                         compression_param_name);

}  // namespace
