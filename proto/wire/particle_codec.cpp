#include "wire/particle_codec.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>
#include <stdexcept>
#include <string>

#include <zstd.h>

#include "core/fixed16.h"

namespace arsim::wire {
namespace {

static_assert(sizeof(float) == 4, "float32 on the wire");
#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "the wire format is little-endian; add byte swapping for this host"
#endif

// b grown to hold the finite bounds lo, hi of the particles present.
Box grown(Box b, const float lo[3], const float hi[3]) {
  for (int a = 0; a < 3; ++a) {
    // An infinite coordinate (a diverged particle) would take every step: it
    // is clamped instead, as retired ones are.
    if (std::isfinite(lo[a]) && lo[a] < b.min[a]) b.min[a] = lo[a];
    if (std::isfinite(hi[a]) && hi[a] > b.max[a]) b.max[a] = hi[a];
  }
  return b;
}

Box grown_to_hold(Box b, const float* xyz, std::size_t n, const uint8_t* retired) {
  // Comparisons pass over NaN (they are false) and compile to min/max
  // instructions, where std::fmin is a library call; the loop vectorises.
  float lo[3] = {b.min[0], b.min[1], b.min[2]}, hi[3] = {b.max[0], b.max[1], b.max[2]};
  for (std::size_t i = 0; i < n; ++i) {
    if (retired && retired[i]) continue;
    for (int a = 0; a < 3; ++a) {
      const float v = xyz[3 * i + a];
      lo[a] = v < lo[a] ? v : lo[a];
      hi[a] = v > hi[a] ? v : hi[a];
    }
  }
  return grown(b, lo, hi);
}

// FIXED16_ZSTD's layout: differences from the previous particle, in byte planes.
std::string delta_planes(const uint16_t* q, std::size_t n) {
  std::string planes(n * 6, '\0');
  for (int a = 0; a < 3; ++a) {
    char* lo = &planes[std::size_t(2 * a) * n];
    char* hi = lo + n;
    uint16_t prev = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const uint16_t d = uint16_t(q[3 * i + std::size_t(a)] - prev);
      prev = q[3 * i + std::size_t(a)];
      lo[i] = char(d & 0xff);
      hi[i] = char(d >> 8);
    }
  }
  return planes;
}

void undo_delta_planes(const std::string& planes, std::size_t n, uint16_t* q) {
  for (int a = 0; a < 3; ++a) {
    const auto* lo = reinterpret_cast<const uint8_t*>(&planes[std::size_t(2 * a) * n]);
    const auto* hi = lo + n;
    uint16_t v = 0;
    for (std::size_t i = 0; i < n; ++i) {
      v = uint16_t(v + uint16_t(lo[i] | (hi[i] << 8)));
      q[3 * i + std::size_t(a)] = v;
    }
  }
}

void check_vec3(const v1::Vec3& v, const char* field) {
  if (!std::isfinite(v.x()) || !std::isfinite(v.y()) || !std::isfinite(v.z()))
    throw std::invalid_argument(std::string("particles.quantisation_bounds.") + field + ": not finite");
}

}  // namespace

namespace {

void set_fixed16(const Box& b, std::size_t n, v1::ParticleEncoding encoding, v1::Particles& out) {
  out.set_count(uint32_t(n));
  out.set_encoding(encoding);
  auto* qb = out.mutable_quantisation_bounds();
  qb->mutable_min()->set_x(b.min[0]);
  qb->mutable_min()->set_y(b.min[1]);
  qb->mutable_min()->set_z(b.min[2]);
  qb->mutable_max()->set_x(b.max[0]);
  qb->mutable_max()->set_y(b.max[1]);
  qb->mutable_max()->set_z(b.max[2]);
}

// FIXED16_ZSTD: the steps as delta planes, compressed into bytes (which q
// may point into: the planes are made first).
void compress_steps(const uint16_t* q, std::size_t n, std::string* bytes) {
  const std::string planes = delta_planes(q, n);
  bytes->resize(ZSTD_compressBound(planes.size()));
  // Level 1: the fastest; the planes do the work.
  thread_local std::unique_ptr<ZSTD_CCtx, size_t (*)(ZSTD_CCtx*)> cctx(ZSTD_createCCtx(), ZSTD_freeCCtx);
  const std::size_t z = ZSTD_compressCCtx(cctx.get(), bytes->data(), bytes->size(), planes.data(), planes.size(), 1);
  if (ZSTD_isError(z)) throw std::runtime_error(std::string("particle positions: zstd: ") + ZSTD_getErrorName(z));
  bytes->resize(z);
}

}  // namespace

void encode_positions(const float* xyz, std::size_t n, const uint8_t* retired, v1::ParticleEncoding encoding,
                      const Box& bounds, v1::Particles& out) {
  std::string* bytes = out.mutable_positions();
  if (encoding == v1::PARTICLE_ENCODING_FLOAT32) {
    out.set_count(uint32_t(n));
    out.set_encoding(encoding);
    out.clear_quantisation_bounds();
    bytes->resize(n * 12);
    std::memcpy(bytes->data(), xyz, n * 12);
    return;
  }
  if (encoding != v1::PARTICLE_ENCODING_FIXED16 && encoding != v1::PARTICLE_ENCODING_FIXED16_ZSTD)
    throw std::invalid_argument("particle encoding: unspecified");
  const Box b = grown_to_hold(bounds, xyz, n, retired);
  set_fixed16(b, n, encoding, out);
  float scale[3];
  fixed16_scales(b, scale);
  bytes->resize(n * 6);
  auto* q = reinterpret_cast<uint16_t*>(bytes->data());
  const float lo0 = b.min[0], lo1 = b.min[1], lo2 = b.min[2];
  const float s0 = scale[0], s1 = scale[1], s2 = scale[2];
  for (std::size_t i = 0; i < n; ++i) {
    q[3 * i] = fixed16_step(xyz[3 * i], lo0, s0);
    q[3 * i + 1] = fixed16_step(xyz[3 * i + 1], lo1, s1);
    q[3 * i + 2] = fixed16_step(xyz[3 * i + 2], lo2, s2);
  }
  if (encoding == v1::PARTICLE_ENCODING_FIXED16_ZSTD) compress_steps(q, n, bytes);
}

Box fixed16_box(const Box& bounds, const float live_min[3], const float live_max[3]) {
  return grown(bounds, live_min, live_max);
}

void fixed16_scales(const Box& b, float scale[3]) {
  for (int a = 0; a < 3; ++a) scale[a] = b.max[a] > b.min[a] ? kFixed16Steps / (b.max[a] - b.min[a]) : 0.0f;
}

void encode_fixed16(const uint16_t* steps, std::size_t n, const Box& b, v1::ParticleEncoding encoding,
                    v1::Particles& out) {
  if (encoding != v1::PARTICLE_ENCODING_FIXED16 && encoding != v1::PARTICLE_ENCODING_FIXED16_ZSTD)
    throw std::invalid_argument("particle encoding: not a FIXED16 encoding");
  set_fixed16(b, n, encoding, out);
  std::string* bytes = out.mutable_positions();
  if (encoding == v1::PARTICLE_ENCODING_FIXED16_ZSTD) return compress_steps(steps, n, bytes);
  bytes->resize(n * 6);
  std::memcpy(bytes->data(), steps, n * 6);
}

std::vector<float> decode_positions(const v1::Particles& p) {
  const std::size_t n = p.count();
  std::uint64_t run_total = 0;
  for (const auto& r : p.runs()) run_total += r.count();
  if (!p.runs().empty() && run_total != n)
    throw std::invalid_argument("particles.runs: counts sum to " + std::to_string(run_total) + ", count is " +
                                std::to_string(n));
  // Sizes are checked before anything is allocated: count comes off the wire.
  const std::string& bytes = p.positions();
  if (p.encoding() == v1::PARTICLE_ENCODING_FLOAT32) {
    if (bytes.size() != n * 12)
      throw std::invalid_argument("particles.positions: " + std::to_string(bytes.size()) + " bytes for " +
                                  std::to_string(n) + " float32 particles (expected " + std::to_string(n * 12) + ")");
    std::vector<float> xyz(3 * n);
    std::memcpy(xyz.data(), bytes.data(), bytes.size());
    return xyz;
  }
  if (p.encoding() != v1::PARTICLE_ENCODING_FIXED16 && p.encoding() != v1::PARTICLE_ENCODING_FIXED16_ZSTD)
    throw std::invalid_argument("particles.encoding: " + std::to_string(int(p.encoding())) + " is not one this client knows");
  const bool zstd = p.encoding() == v1::PARTICLE_ENCODING_FIXED16_ZSTD;
  std::string unpacked;
  if (zstd) {
    // The frame says what it holds before anything is allocated for it.
    const unsigned long long size = ZSTD_getFrameContentSize(bytes.data(), bytes.size());
    if (size != n * 6)
      throw std::invalid_argument("particles.positions: a zstd frame of " +
                                  (size == ZSTD_CONTENTSIZE_ERROR || size == ZSTD_CONTENTSIZE_UNKNOWN
                                       ? std::string("no known size")
                                       : std::to_string(size) + " bytes") +
                                  " for " + std::to_string(n) + " fixed16 particles (expected " + std::to_string(n * 6) + ")");
    std::string planes(n * 6, '\0');
    const std::size_t got = ZSTD_decompress(planes.data(), planes.size(), bytes.data(), bytes.size());
    if (ZSTD_isError(got) || got != planes.size())
      throw std::invalid_argument("particles.positions: the zstd frame does not decompress" +
                                  (ZSTD_isError(got) ? std::string(" (") + ZSTD_getErrorName(got) + ")" : std::string()));
    unpacked.resize(n * 6);
    undo_delta_planes(planes, n, reinterpret_cast<uint16_t*>(unpacked.data()));
  } else if (bytes.size() != n * 6) {
    throw std::invalid_argument("particles.positions: " + std::to_string(bytes.size()) + " bytes for " +
                                std::to_string(n) + " fixed16 particles (expected " + std::to_string(n * 6) + ")");
  }
  if (!p.has_quantisation_bounds()) throw std::invalid_argument("particles.quantisation_bounds: required for FIXED16");
  const auto& qb = p.quantisation_bounds();
  check_vec3(qb.min(), "min");
  check_vec3(qb.max(), "max");
  const float lo[3] = {qb.min().x(), qb.min().y(), qb.min().z()};
  const float hi[3] = {qb.max().x(), qb.max().y(), qb.max().z()};
  float step[3];
  for (int a = 0; a < 3; ++a) {
    if (hi[a] < lo[a]) throw std::invalid_argument("particles.quantisation_bounds: max below min");
    step[a] = (hi[a] - lo[a]) / kFixed16Steps;
  }
  std::vector<float> xyz(3 * n);
  const char* src = zstd ? unpacked.data() : bytes.data();  // not necessarily aligned for uint16_t: memcpy, which compiles to loads
  for (std::size_t i = 0; i < n; ++i) {
    uint16_t q[3];
    std::memcpy(q, src + 6 * i, 6);
    xyz[3 * i] = lo[0] + float(q[0]) * step[0];
    xyz[3 * i + 1] = lo[1] + float(q[1]) * step[1];
    xyz[3 * i + 2] = lo[2] + float(q[2]) * step[2];
  }
  return xyz;
}

std::vector<uint32_t> object_ids(const v1::Particles& p) {
  std::vector<uint32_t> ids;
  ids.reserve(p.count());
  for (const auto& r : p.runs()) {
    if (ids.size() + r.count() > p.count()) throw std::invalid_argument("particles.runs: more particles than count");
    ids.insert(ids.end(), r.count(), r.object_id());
  }
  if (ids.size() != p.count()) throw std::invalid_argument("particles.runs: fewer particles than count");
  return ids;
}

float fixed16_resolution(const Box& b) {
  float longest = 0;
  for (int a = 0; a < 3; ++a) longest = std::max(longest, b.max[a] - b.min[a]);
  return 0.5f * longest / kFixed16Steps;
}

}  // namespace arsim::wire
