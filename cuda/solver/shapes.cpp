#include "solver/shapes.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace arsim::solver {

namespace {

// Lattice positions along one axis covering [-half, half], centred.
std::vector<float> axis_samples(float half, float spacing) {
  // k particles of diameter `spacing` fit in the extent 2 * half.
  const int k = std::max(1, int(std::floor(2.0f * half / spacing + 1e-4f)));
  std::vector<float> out;
  const float start = -0.5f * spacing * float(k - 1);
  for (int i = 0; i < k; ++i) out.push_back(start + spacing * float(i));
  return out;
}

}  // namespace

std::vector<Vec3> box_points(Vec3 half, float spacing) {
  if (!(spacing > 0.0f)) throw std::invalid_argument("box: spacing must be > 0");
  if (!(half.x > 0.0f && half.y > 0.0f && half.z > 0.0f) || !std::isfinite(half.x + half.y + half.z))
    throw std::invalid_argument("box.half_extents: must be finite and > 0");
  std::vector<Vec3> out;
  for (float z : axis_samples(half.z, spacing))
    for (float y : axis_samples(half.y, spacing))
      for (float x : axis_samples(half.x, spacing)) out.push_back(Vec3{x, y, z});
  return out;
}

std::vector<Vec3> sphere_points(float radius, float spacing) {
  if (!(spacing > 0.0f)) throw std::invalid_argument("sphere: spacing must be > 0");
  if (!(radius > 0.0f) || !std::isfinite(radius)) throw std::invalid_argument("sphere.radius: must be finite and > 0");
  std::vector<Vec3> out;
  const int k = int(std::ceil(radius / spacing));
  for (int z = -k; z <= k; ++z)
    for (int y = -k; y <= k; ++y)
      for (int x = -k; x <= k; ++x) {
        const Vec3 p{x * spacing, y * spacing, z * spacing};
        if (norm(p) <= radius - 0.5f * spacing + 1e-6f || (x == 0 && y == 0 && z == 0)) out.push_back(p);
      }
  return out;
}

std::vector<Vec3> mesh_points(const std::vector<Vec3>& v, const std::vector<std::array<int, 3>>& t, float spacing) {
  if (!(spacing > 0.0f)) throw std::invalid_argument("mesh: spacing must be > 0");
  if (v.empty() || t.empty()) throw std::invalid_argument("mesh: has no triangles");
  Vec3 lo{1e30f, 1e30f, 1e30f}, hi{-1e30f, -1e30f, -1e30f};
  for (const Vec3& p : v) {
    if (!is_finite(p)) throw std::invalid_argument("mesh: vertex coordinates must be finite");
    lo = vmin(lo, p), hi = vmax(hi, p);
  }
  for (const auto& tri : t)
    for (int i : tri)
      if (i < 0 || i >= int(v.size()))
        throw std::invalid_argument("mesh: triangle refers to vertex " + std::to_string(i) + " of " +
                                    std::to_string(v.size()));
  const Vec3 c = (lo + hi) * 0.5f;
  const Vec3 ext = hi - lo;
  // Particles of diameter `spacing` that fit across the extent, centred (as
  // for boxes), so none sits exactly on the surface.
  auto fit = [&](float e) { return std::max(1, int(std::floor(e / spacing + 1e-4f))); };
  const int nx = fit(ext.x), ny = fit(ext.y), nz = fit(ext.z);
  if (double(nx) * ny * nz > 64.0e6) throw std::invalid_argument("mesh: too large for this particle size");
  const Vec3 start = c - Vec3{0.5f * spacing * (nx - 1), 0.5f * spacing * (ny - 1), 0.5f * spacing * (nz - 1)};
  std::vector<Vec3> out;
  std::vector<float> hits;
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j) {
      // Crossings of the +x ray through this row with every triangle (a
      // slight offset keeps the ray off shared edges and vertices).
      const float y = start.y + spacing * j + 1.3e-5f * spacing, z = start.z + spacing * k + 0.7e-5f * spacing;
      hits.clear();
      for (const auto& tri : t) {
        const Vec3 a = v[std::size_t(tri[0])], b = v[std::size_t(tri[1])], cc = v[std::size_t(tri[2])];
        // Barycentric test in the y-z plane, then the x of the crossing.
        const float d = (b.y - a.y) * (cc.z - a.z) - (cc.y - a.y) * (b.z - a.z);
        if (std::fabs(d) < 1e-20f) continue;
        const float u = ((y - a.y) * (cc.z - a.z) - (cc.y - a.y) * (z - a.z)) / d;
        const float w = ((b.y - a.y) * (z - a.z) - (y - a.y) * (b.z - a.z)) / d;
        if (u < 0.0f || w < 0.0f || u + w > 1.0f) continue;
        hits.push_back(a.x + u * (b.x - a.x) + w * (cc.x - a.x));
      }
      std::sort(hits.begin(), hits.end());
      for (int i = 0; i < nx; ++i) {
        const float x = start.x + spacing * i;
        const std::size_t before = std::size_t(std::upper_bound(hits.begin(), hits.end(), x) - hits.begin());
        if (before % 2 == 1) out.push_back(Vec3{x, start.y + spacing * j, start.z + spacing * k});
      }
    }
  if (out.empty()) throw std::invalid_argument("mesh: encloses no particle at this particle size (is it closed?)");
  return out;
}

}  // namespace arsim::solver
