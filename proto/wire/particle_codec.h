#pragma once
// Particle positions on the wire: float32 (12 bytes a particle), 16-bit
// fixed point over a box (6 bytes a particle, steps of box size / 65535:
// 0.06 mm over a 4 m room), or the same fixed point delta-coded and zstd
// compressed (the same values in fewer bytes); and the runs that give each
// particle its object.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "arsim.pb.h"

namespace arsim::wire {

struct Box {
  float min[3] = {0, 0, 0};
  float max[3] = {0, 0, 0};
};

// Fills out.count, encoding, positions (and quantisation_bounds for FIXED16)
// from n interleaved x y z. FIXED16 quantises over `bounds` grown to hold
// every particle that is not retired (retired ones, far away, are clamped),
// so a particle outside the scene costs precision, never its place.
// retired may be null (none retired).
void encode_positions(const float* xyz, std::size_t n, const uint8_t* retired, v1::ParticleEncoding encoding,
                      const Box& bounds, v1::Particles& out);

// FIXED16 from positions quantised elsewhere (on the device: the solver's
// quantised_positions): fixed16_box is `bounds` grown to hold the particles
// not retired, whose bounds are live_min, live_max (the box encode_positions
// quantises over), fixed16_scales its steps per metre, and encode_fixed16
// fills out from n x 3 steps over box b (encoding FIXED16 or FIXED16_ZSTD).
Box fixed16_box(const Box& bounds, const float live_min[3], const float live_max[3]);
void fixed16_scales(const Box& b, float scale[3]);
void encode_fixed16(const uint16_t* steps, std::size_t n, const Box& b, v1::ParticleEncoding encoding,
                    v1::Particles& out);

// The positions of a received message as n x 3 floats. Throws
// std::invalid_argument naming the field when sizes, encoding, bounds or runs
// do not agree.
std::vector<float> decode_positions(const v1::Particles& p);

// Builds the runs particle by particle (a run grows while the object, kind
// and retired flag stay the same), touching the message only where the label
// changes (a million particles are a few runs).
class RunBuilder {
 public:
  void add(uint32_t object_id, v1::ObjectKind kind, bool retired, uint32_t count = 1) {
    if (count == 0) return;
    if (count_ && object_id == object_ && kind == kind_ && retired == retired_) {
      count_ += count;
      return;
    }
    flush();
    object_ = object_id, kind_ = kind, retired_ = retired, count_ = count;
  }
  // Writes the runs into p (after those it has).
  void finish(v1::Particles& p) {
    flush();
    for (auto& r : done_) *p.add_runs() = std::move(r);
    done_.clear();
  }

 private:
  void flush() {
    if (!count_) return;
    v1::ParticleRun r;
    r.set_object_id(object_);
    r.set_kind(kind_);
    r.set_count(count_);
    r.set_retired(retired_);
    done_.push_back(std::move(r));
    count_ = 0;
  }
  uint32_t object_ = 0, count_ = 0;
  v1::ObjectKind kind_ = v1::OBJECT_KIND_UNSPECIFIED;
  bool retired_ = false;
  std::vector<v1::ParticleRun> done_;
};

// Per-particle object ids from the runs (checked against count).
std::vector<uint32_t> object_ids(const v1::Particles& p);

// Largest position error FIXED16 allows over a box: half a step on the longest axis.
float fixed16_resolution(const Box& b);

}  // namespace arsim::wire
