// libFuzzer target for the MCAP reader (proto/mcap): arbitrary bytes must give a Reader or a
// std::runtime_error, never a crash, an out-of-bounds access (ASan), undefined behaviour (UBSan), an uncaught
// exception of another type (std::bad_alloc from a hostile length, std::out_of_range, ...) or a hang.
//
// Build (configure with clang; ARSIM_FUZZ adds this target in tests/fuzz/CMakeLists.txt):
//   cmake -S . -B build-fuzz -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DARSIM_CUDA=OFF -DARSIM_FUZZ=ON \
//         -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++
//   cmake --build build-fuzz --target fuzz_mcap_reader
// or without configuring the project, straight from the repository root:
//   clang++ -std=c++17 -g -O1 -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined -Iproto \
//       -Itests/fuzz tests/fuzz/fuzz_mcap_reader.cpp proto/mcap/mcap.cpp proto/mcap/crc32.cpp -llz4 -lzstd -o fuzz_mcap_reader
//
// Seed corpus: real files of every compression, small enough for libFuzzer's -max_len, e.g. from the unit tests'
// writer, or with a few lines of C++ against mcap::Writer (chunk_size 512, 30 messages over 3 channels, one
// file per Compression, plus a copy cut in the middle of a chunk). Then run:
//   mkdir -p fuzz-corpus && cp seeds/*.mcap fuzz-corpus/
//   build-fuzz/bin/fuzz_mcap_reader -max_len=8192 -rss_limit_mb=2048 -max_total_time=60 fuzz-corpus
// Setting ARSIM_FUZZ_WRITE_SEEDS=DIR makes the binary write such seeds into DIR itself and exit (it also writes
// copies with the CRCs zeroed, so that mutations get past the CRC checks into the records they protect):
//   ARSIM_FUZZ_WRITE_SEEDS=fuzz-corpus build-fuzz/bin/fuzz_mcap_reader
#include <cstdint>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>

#include "fuzz_seeds.h"
#include "mcap/mcap.h"

namespace {

namespace mcap = arsim::mcap;

uint64_t le64(const std::string& b, std::size_t at) {
  uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v |= uint64_t(static_cast<unsigned char>(b[at + i])) << (8 * i);
  return v;
}

// A copy of `in` with every chunk's uncompressed_crc and the footer's summary_crc set to 0 ("not available"):
// mutations then reach the records inside chunks and the summary instead of stopping at a CRC mismatch.
void write_without_crcs(const std::string& in, const std::string& out) {
  std::ifstream f(in, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  std::string b = ss.str();
  for (std::size_t pos = 8; pos + 9 <= b.size();) {
    const uint64_t len = le64(b, pos + 1);
    if (b[pos] == 0x06 && len >= 28) b.replace(pos + 9 + 24, 4, 4, '\0');
    if (b[pos] == 0x02 && len == 20) b.replace(pos + 9 + 16, 4, 4, '\0');
    if (len > b.size() - pos - 9) break;
    pos += 9 + len;
  }
  std::ofstream(out, std::ios::binary) << b;
}

// Writes a few valid (and one truncated) files as a starting corpus, so the fuzzer begins inside the format.
void write_seeds(const std::string& dir) {
  const mcap::Compression kinds[] = {mcap::Compression::None, mcap::Compression::Lz4, mcap::Compression::Zstd};
  for (int k = 0; k < 3; ++k) {
    mcap::WriterOptions opt;
    opt.compression = kinds[k];
    opt.chunk_size = 512;
    const std::string path = dir + "/seed" + std::to_string(k) + ".mcap";
    {
      mcap::Writer w(path, opt);
      const uint16_t s = w.add_schema("S", "jsonschema", "{}");
      const uint16_t ch[3] = {w.add_channel(s, "/a", "json", {{"k", "v"}}), w.add_channel(0, "/b", "x"),
                              w.add_channel(s, "/c", "json")};
      for (uint32_t i = 0; i < 30; ++i)
        w.write(mcap::Message{ch[i % 3], i, 1000 + 10 * uint64_t(i) - (i % 4 == 0 ? 25 : 0), 0, std::string(i % 17, 'a' + char(i % 26))});
    }
    write_without_crcs(path, dir + "/seed" + std::to_string(k) + "-nocrc.mcap");
    if (k == 2) {  // a copy cut short, as a killed recorder leaves it
      std::string cmd = "head -c 700 '" + path + "' > '" + dir + "/seed-cut.mcap'";
      if (std::system(cmd.c_str()) != 0) std::abort();
    }
  }
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  arsim::fuzz::write_seeds_if_asked(write_seeds);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    const auto r = mcap::Reader::from_buffer(std::string(reinterpret_cast<const char*>(data), size), "fuzz");
    (void)r.indexed();
    (void)r.truncation_reason();
    uint64_t n = 0;
    const auto count = [&](const mcap::Channel& c, const mcap::Message& m) {
      if (c.id != m.channel_id) std::abort();  // the reader must hand each message its own channel
      return ++n < 100000;
    };
    r.read_messages(count);
    // And the seeking path: from the middle of the time range, through the chunk index when there is one.
    n = 0;
    r.read_messages(count, r.start_time() / 2 + r.end_time() / 2);
  } catch (const std::runtime_error&) {
    // The one way the reader may reject its input.
  }
  return 0;
}
