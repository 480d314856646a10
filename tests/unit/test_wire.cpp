// The protocol library's pure parts: particle encodings, endpoints, keys.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <unistd.h>
#include <random>

#include "wire/curve.h"
#include "wire/particle_codec.h"
#include "wire/protocol.h"
#include "wire/stream_client.h"

using namespace arsim;

namespace {

std::vector<float> random_positions(std::size_t n, uint32_t seed, float lo = -2.0f, float hi = 2.0f) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(lo, hi);
  std::vector<float> xyz(3 * n);
  for (float& v : xyz) v = u(rng);
  return xyz;
}

// What decode_positions says when it refuses a message ("" if it accepts it).
std::string decode_refusal(const v1::Particles& p) {
  try {
    wire::decode_positions(p);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

wire::Box room() {
  wire::Box b;
  for (int a = 0; a < 3; ++a) b.min[a] = -2.0f, b.max[a] = 2.0f;
  return b;
}

}  // namespace

TEST(ParticleCodec, Float32IsExactAtTwelveBytesAParticle) {
  const auto xyz = random_positions(10000, 1);
  v1::Particles p;
  wire::encode_positions(xyz.data(), 10000, nullptr, v1::PARTICLE_ENCODING_FLOAT32, room(), p);
  EXPECT_EQ(p.positions().size(), 10000u * 12);
  EXPECT_EQ(wire::decode_positions(p), xyz);
}

TEST(ParticleCodec, Fixed16StaysWithinHalfAStepAtSixBytesAParticle) {
  const auto xyz = random_positions(100000, 2);
  v1::Particles p;
  wire::RunBuilder runs;
  for (int i = 0; i < 100000; ++i) runs.add(uint32_t(i / 25000), v1::OBJECT_KIND_FLUID, false);
  runs.finish(p);
  wire::encode_positions(xyz.data(), 100000, nullptr, v1::PARTICLE_ENCODING_FIXED16, room(), p);
  EXPECT_EQ(p.positions().size(), 100000u * 6);
  ASSERT_EQ(p.runs_size(), 4);  // an id per object, not per particle
  // Everything else the message carries is small: under 6.01 bytes a particle in all.
  EXPECT_LT(double(p.ByteSizeLong()) / 100000.0, 6.01);
  const auto back = wire::decode_positions(p);
  const float bound = wire::fixed16_resolution(room()) * 1.001f;  // 4 m / 65535 / 2 = 0.031 mm
  EXPECT_NEAR(bound, 4.0f / 65535.0f / 2.0f, 1e-6f);
  float worst = 0;
  for (std::size_t i = 0; i < xyz.size(); ++i) worst = std::max(worst, std::fabs(back[i] - xyz[i]));
  EXPECT_LE(worst, bound);
  EXPECT_GT(worst, 0.5f * bound);  // it does quantise
}

TEST(ParticleCodec, Fixed16GrowsItsBoxForParticlesOutsideTheSceneButClampsRetiredOnes) {
  std::vector<float> xyz = {0, 0, 0, 3.5f, -0.5f, 0.25f, 40.0f, 40.0f, 40.0f};
  const uint8_t retired[3] = {0, 0, 1};
  v1::Particles p;
  wire::encode_positions(xyz.data(), 3, retired, v1::PARTICLE_ENCODING_FIXED16, room(), p);
  EXPECT_FLOAT_EQ(p.quantisation_bounds().max().x(), 3.5f);
  EXPECT_FLOAT_EQ(p.quantisation_bounds().max().y(), 2.0f);
  const auto back = wire::decode_positions(p);
  EXPECT_NEAR(back[3], 3.5f, 1e-4f);
  EXPECT_NEAR(back[4], -0.5f, 1e-4f);
  EXPECT_NEAR(back[6], 3.5f, 1e-4f);  // the retired particle is clamped to the box
}

namespace {

// Blocks of 1000 particles on a 1 cm lattice, shaken by up to 2 mm, placed
// anywhere in the room: how a solver's objects lie.
std::vector<float> fluid_blocks(std::size_t n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> anywhere(-1.9f, 1.9f), shake(-0.002f, 0.002f);
  std::vector<float> xyz(3 * n);
  float origin[3] = {0, 0, 0};
  for (std::size_t k = 0; k < n; ++k) {
    if (k % 1000 == 0)
      for (float& o : origin) o = anywhere(rng);
    const std::size_t j = k % 1000, cell[3] = {j % 10, (j / 10) % 10, j / 100};
    for (int a = 0; a < 3; ++a) xyz[3 * k + std::size_t(a)] = origin[a] + 0.01f * float(cell[a]) + shake(rng);
  }
  return xyz;
}

}  // namespace

TEST(ParticleCodec, Fixed16ZstdCarriesTheSameValuesInFewerBytes) {
  const auto xyz = fluid_blocks(100000, 5);
  v1::Particles plain, packed;
  wire::encode_positions(xyz.data(), 100000, nullptr, v1::PARTICLE_ENCODING_FIXED16, room(), plain);
  wire::encode_positions(xyz.data(), 100000, nullptr, v1::PARTICLE_ENCODING_FIXED16_ZSTD, room(), packed);
  EXPECT_EQ(wire::decode_positions(packed), wire::decode_positions(plain));  // lossless over fixed16
  const double per_particle = double(packed.positions().size()) / 100000.0;
  EXPECT_LT(per_particle, 5.0) << "bytes a particle";
  // Positions with no order at all do not compress, but cost no more than a few bytes a frame.
  const auto noise = random_positions(10000, 6);
  wire::encode_positions(noise.data(), 10000, nullptr, v1::PARTICLE_ENCODING_FIXED16_ZSTD, room(), packed);
  EXPECT_LT(packed.positions().size(), 10000u * 6 + 200);
  wire::encode_positions(noise.data(), 10000, nullptr, v1::PARTICLE_ENCODING_FIXED16, room(), plain);
  EXPECT_EQ(wire::decode_positions(packed), wire::decode_positions(plain));
  // No particles at all.
  wire::encode_positions(nullptr, 0, nullptr, v1::PARTICLE_ENCODING_FIXED16_ZSTD, room(), packed);
  EXPECT_TRUE(wire::decode_positions(packed).empty());
}

TEST(ParticleCodec, RefusesZstdFramesThatDoNotHoldTheirCount) {
  const auto xyz = fluid_blocks(2000, 7);
  v1::Particles p;
  wire::encode_positions(xyz.data(), 2000, nullptr, v1::PARTICLE_ENCODING_FIXED16_ZSTD, room(), p);
  p.set_count(4000000000u);  // a hostile count: refused from the frame's own size, nothing allocated
  const std::string refusal = decode_refusal(p);
  EXPECT_NE(refusal.find("a zstd frame of 12000 bytes"), std::string::npos) << "refusal: '" << refusal << "'";
  p.set_count(2000);
  std::string cut = p.positions();
  cut.resize(cut.size() / 2);
  p.set_positions(cut);
  EXPECT_THROW(wire::decode_positions(p), std::invalid_argument);  // truncated
  p.set_positions(std::string(64, 'x'));
  EXPECT_THROW(wire::decode_positions(p), std::invalid_argument);  // not zstd
}

TEST(ParticleCodec, RefusesMessagesWhoseSizesDisagreeBeforeAllocating) {
  v1::Particles p;
  p.set_count(4000000000u);  // a hostile count: must not allocate 48 GB
  p.set_encoding(v1::PARTICLE_ENCODING_FIXED16);
  p.set_positions(std::string(60, '\0'));
  const std::string refusal = decode_refusal(p);
  EXPECT_NE(refusal.find("particles.positions: 60 bytes"), std::string::npos) << "refusal: '" << refusal << "'";
  p.set_count(10);
  EXPECT_THROW(wire::decode_positions(p), std::invalid_argument);  // 60 bytes but no bounds
  p.set_encoding(v1::ParticleEncoding(7));
  EXPECT_THROW(wire::decode_positions(p), std::invalid_argument);
  v1::Particles q;
  const std::vector<float> one = {1, 2, 3};
  wire::encode_positions(one.data(), 1, nullptr, v1::PARTICLE_ENCODING_FLOAT32, room(), q);
  wire::RunBuilder two;
  two.add(1, v1::OBJECT_KIND_RIGID, false);
  two.add(2, v1::OBJECT_KIND_RIGID, false);
  two.finish(q);
  EXPECT_THROW(wire::decode_positions(q), std::invalid_argument);  // runs say 2, count says 1
  EXPECT_THROW(wire::object_ids(q), std::invalid_argument);
}

TEST(Protocol, EndpointsFromHostNames) {
  EXPECT_EQ(wire::tcp_endpoint("example.org", 7700), "tcp://example.org:7700");
  EXPECT_EQ(wire::tcp_endpoint("10.0.0.2:9000", 7700), "tcp://10.0.0.2:9000");
  EXPECT_EQ(wire::tcp_endpoint("[::1]", 7700), "tcp://[::1]:7700");
  EXPECT_EQ(wire::tcp_endpoint("[::1]:81", 7700), "tcp://[::1]:81");
  EXPECT_EQ(wire::tcp_endpoint("ipc:///tmp/x", 7700), "ipc:///tmp/x");
  EXPECT_THROW(wire::tcp_endpoint("host:99999", 7700), std::invalid_argument);
  EXPECT_THROW(wire::tcp_endpoint("host:", 7700), std::invalid_argument);
  EXPECT_THROW(wire::tcp_endpoint("::1", 7700), std::invalid_argument);
  EXPECT_THROW(wire::tcp_endpoint("", 7700), std::invalid_argument);
  const auto o = wire::client_options("server:8000");
  EXPECT_EQ(o.stream_endpoint, "tcp://server:8000");
  EXPECT_EQ(o.command_endpoint, "tcp://server:8001");
  EXPECT_EQ(wire::client_options("server").command_endpoint, "tcp://server:7701");
  EXPECT_THROW(wire::client_options("ipc:///tmp/x"), std::invalid_argument);
  for (wire::Topic t : wire::kAllTopics) EXPECT_EQ(wire::topic_from_name(wire::topic_name(t)), t);
  EXPECT_FALSE(wire::topic_from_name("stat"));
}

TEST(CurveKeys, GeneratedKeysRoundTripThroughTheirFiles) {
  const std::string dir = std::filesystem::temp_directory_path() / ("arsim-keys-" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  const auto keys = wire::generate_curve_keys();
  EXPECT_EQ(keys.public_key.size(), 40u);
  wire::write_curve_keys(dir, "alice", keys);
  const auto back = wire::read_curve_keys(dir + "/alice.key");
  EXPECT_EQ(back.public_key, keys.public_key);
  EXPECT_EQ(back.secret_key, keys.secret_key);
  const auto pub = wire::read_curve_keys(dir + "/alice.pub");
  EXPECT_EQ(pub.public_key, keys.public_key);
  EXPECT_TRUE(pub.secret_key.empty());
  EXPECT_EQ(std::filesystem::status(dir + "/alice.key").permissions() & std::filesystem::perms::others_read,
            std::filesystem::perms::none);
  EXPECT_THROW(wire::write_curve_keys(dir, "alice", keys), std::runtime_error);  // never overwrites
  EXPECT_EQ(wire::read_allowlist(dir), std::set<std::string>{keys.public_key});
  std::ofstream(dir + "/bad.pub") << "public = tooshort\n";
  try {
    wire::read_allowlist(dir);
    FAIL() << "accepted a bad key";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("bad.pub:1: the public key is not 40 Z85 characters"), std::string::npos)
        << e.what();
  }
  std::filesystem::remove_all(dir);
}
