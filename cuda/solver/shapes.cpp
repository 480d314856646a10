#include "solver/shapes.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <unordered_map>

namespace arsim::solver {

namespace {

// Larger requests are refused before anything is allocated.
void check_count(double n, const char* what, int max_particles) {
  if (!(n <= double(max_particles)))
    throw std::invalid_argument(std::string(what) + ": " + std::to_string(int64_t(std::min(n, 1e18))) +
                                " particles at this particle size, more than the " + std::to_string(max_particles) +
                                " the solver holds");
}

double fitting(float extent, float spacing) { return std::max(1.0, std::floor(double(extent) / spacing + 1e-4)); }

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

std::vector<Vec3> box_points(Vec3 half, float spacing, int max_particles) {
  if (!(spacing > 0.0f)) throw std::invalid_argument("box: spacing must be > 0");
  if (!(half.x > 0.0f && half.y > 0.0f && half.z > 0.0f) || !std::isfinite(half.x + half.y + half.z))
    throw std::invalid_argument("box.half_extents: must be finite and > 0");
  check_count(fitting(2 * half.x, spacing) * fitting(2 * half.y, spacing) * fitting(2 * half.z, spacing),
              "box.half_extents", max_particles);
  std::vector<Vec3> out;
  for (float z : axis_samples(half.z, spacing))
    for (float y : axis_samples(half.y, spacing))
      for (float x : axis_samples(half.x, spacing)) out.push_back(Vec3{x, y, z});
  return out;
}

std::vector<Vec3> sphere_points(float radius, float spacing, int max_particles) {
  if (!(spacing > 0.0f)) throw std::invalid_argument("sphere: spacing must be > 0");
  if (!(radius > 0.0f) || !std::isfinite(radius)) throw std::invalid_argument("sphere.radius: must be finite and > 0");
  // The ball holds about pi / 6 of its cube's lattice points: a cube of more
  // than twice the limit cannot fit; the points are counted as they come.
  const double cube = std::pow(2.0 * std::ceil(double(radius) / spacing) + 1.0, 3.0);
  if (cube > 2.0 * max_particles) check_count(cube * (M_PI / 6.0), "sphere.radius", max_particles);
  std::vector<Vec3> out;
  const int k = int(std::ceil(radius / spacing));
  for (int z = -k; z <= k; ++z)
    for (int y = -k; y <= k; ++y)
      for (int x = -k; x <= k; ++x) {
        const Vec3 p{x * spacing, y * spacing, z * spacing};
        if (norm(p) <= radius - 0.5f * spacing + 1e-6f || (x == 0 && y == 0 && z == 0)) out.push_back(p);
      }
  if (out.size() > std::size_t(max_particles)) check_count(double(out.size()), "sphere.radius", max_particles);
  return out;
}

std::vector<Vec3> mesh_points(const std::vector<Vec3>& v, const std::vector<std::array<int, 3>>& t, float spacing,
                              int max_particles) {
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
  // Each lattice row tests every triangle: a bound on that work, so that no
  // one request (a spawn command's inline mesh) holds the server for long.
  if (double(ny) * nz * double(t.size()) > 2.0e9)
    throw std::invalid_argument("mesh: " + std::to_string(t.size()) + " triangles over " +
                                std::to_string(int64_t(ny) * nz) + " lattice rows: too fine for this particle size");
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
      if (out.size() > std::size_t(max_particles)) check_count(double(out.size()), "mesh", max_particles);
    }
  if (out.empty()) throw std::invalid_argument("mesh: encloses no particle at this particle size (is it closed?)");
  return out;
}

}  // namespace arsim::solver

namespace arsim::solver {

std::vector<Vec3> fluid_block_points(Vec3 lo, Vec3 hi, float spacing, int max_particles) {
  if (!(spacing > 0.0f)) throw std::invalid_argument("fluid block: spacing must be > 0");
  // Far from the origin a float step of one spacing stops advancing: a
  // kilometre is beyond any room.
  for (float c : {lo.x, lo.y, lo.z, hi.x, hi.y, hi.z})
    if (!(std::fabs(c) <= 1000.0f)) throw std::invalid_argument("fluid block: corners must be finite and within 1 km");
  double n = 1;
  for (float e : {hi.x - lo.x, hi.y - lo.y, hi.z - lo.z}) n *= std::max(0.0, std::ceil(double(e) / spacing));
  check_count(n, "fluid block", max_particles);
  std::vector<Vec3> out;
  for (float z = lo.z + 0.5f * spacing; z < hi.z; z += spacing)
    for (float y = lo.y + 0.5f * spacing; y < hi.y; y += spacing)
      for (float x = lo.x + 0.5f * spacing; x < hi.x; x += spacing) out.push_back(Vec3{x, y, z});
  return out;
}

std::vector<SurfacePoint> rigid_surface(const std::vector<Vec3>& points, float spacing) {
  if (!(spacing > 0.0f)) throw std::invalid_argument("rigid surface: spacing must be > 0");
  const std::size_t n = points.size();
  // Neighbours through a hash of lattice cells one spacing wide.
  auto cell = [&](Vec3 q) {
    return std::array<long, 3>{long(std::floor(q.x / spacing)), long(std::floor(q.y / spacing)),
                               long(std::floor(q.z / spacing))};
  };
  auto key = [](const std::array<long, 3>& c) {
    return (uint64_t(c[0] & 0x1fffff) << 42) | (uint64_t(c[1] & 0x1fffff) << 21) | uint64_t(c[2] & 0x1fffff);
  };
  std::unordered_map<uint64_t, std::vector<int>> cells;
  for (std::size_t i = 0; i < n; ++i) cells[key(cell(points[i]))].push_back(int(i));
  const float reach = 1.5f * spacing;
  std::vector<SurfacePoint> out(n, SurfacePoint{Vec3{0, 0, 0}, 0.0f});
  std::vector<int> outer;
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3 q = points[i];
    const std::array<long, 3> c = cell(q);
    bool side[6] = {false, false, false, false, false, false};
    Vec3 mean{0, 0, 0};
    int count = 0;
    uint32_t face_neighbour = 0;
    for (long dz = -2; dz <= 2; ++dz)
      for (long dy = -2; dy <= 2; ++dy)
        for (long dx = -2; dx <= 2; ++dx) {
          const auto it = cells.find(key({c[0] + dx, c[1] + dy, c[2] + dz}));
          if (it == cells.end()) continue;
          for (int j : it->second) {
            const Vec3 d = points[std::size_t(j)] - q;
            if (j == int(i) || dot(d, d) > reach * reach) continue;
            mean += d;
            ++count;
            const float a[3] = {d.x, d.y, d.z};
            for (int axis = 0; axis < 3; ++axis) {
              if (a[axis] > 0.5f * spacing) side[2 * axis] = true;
              if (a[axis] < -0.5f * spacing) side[2 * axis + 1] = true;
            }
            // A face neighbour: one spacing along one axis, on the lattice.
            for (int axis = 0; axis < 3; ++axis) {
              const float off = std::fabs(a[(axis + 1) % 3]) + std::fabs(a[(axis + 2) % 3]);
              if (off < 0.25f * spacing && std::fabs(std::fabs(a[axis]) - spacing) < 0.25f * spacing)
                face_neighbour |= 1u << (2 * axis + (a[axis] > 0.0f ? 0 : 1));
            }
          }
        }
    out[i].open_faces = ~face_neighbour & 0x3fu;
    const bool inner = side[0] && side[1] && side[2] && side[3] && side[4] && side[5];
    if (inner) continue;
    outer.push_back(int(i));
    // Out of the shape is away from the neighbours. Where they surround the
    // particle evenly (inside a flat or collinear shape, or alone) either
    // side is out: no normal, and contacts there use the pair direction.
    const Vec3 nrm = count > 0 ? mean * (-1.0f / float(count)) : Vec3{0, 0, 0};
    if (norm(nrm) < 0.1f * spacing) continue;
    out[i].normal = normalized(nrm);
  }
  if (outer.empty()) throw std::invalid_argument("rigid surface: the shape has no outer particles");
  // Inner particles: the way out is towards the nearest outer particle.
  std::vector<char> is_outer(n, 0);
  for (int i : outer) is_outer[std::size_t(i)] = 1;
  for (std::size_t i = 0; i < n; ++i) {
    if (is_outer[i]) continue;
    float best = 1e30f;
    int nearest = outer.front();
    for (int j : outer) {
      const Vec3 d = points[std::size_t(j)] - points[i];
      const float d2 = dot(d, d);
      if (d2 < best) best = d2, nearest = j;
    }
    out[i].depth = std::sqrt(best);
    out[i].normal = normalized(points[std::size_t(nearest)] - points[i]);
  }
  return out;
}

TriangleSurface box_surface(Vec3 lo, Vec3 hi) {
  TriangleSurface s;
  for (int i = 0; i < 8; ++i) s.vertices.push_back(Vec3{i & 1 ? hi.x : lo.x, i & 2 ? hi.y : lo.y, i & 4 ? hi.z : lo.z});
  // Corners by bits (x = 1, y = 2, z = 4); each face wound counter-clockwise seen from outside.
  s.triangles = {{0, 4, 6}, {0, 6, 2}, {1, 3, 7}, {1, 7, 5},   // -x, +x
                 {0, 1, 5}, {0, 5, 4}, {2, 6, 7}, {2, 7, 3},   // -y, +y
                 {0, 2, 3}, {0, 3, 1}, {4, 5, 7}, {4, 7, 6}};  // -z, +z
  return s;
}

TriangleSurface sphere_surface(Vec3 center, float radius, int segments) {
  TriangleSurface s;
  s.smooth = true;
  const int around = std::max(segments, 6), bands = std::max(around / 2, 3);
  const float pi = 3.14159265f;
  for (int b = 0; b <= bands; ++b) {
    const float theta = pi * float(b) / float(bands);
    for (int a = 0; a <= around; ++a) {
      const float phi = 2.0f * pi * float(a) / float(around);
      s.vertices.push_back(center + radius * Vec3{std::sin(theta) * std::cos(phi), std::cos(theta),
                                                  std::sin(theta) * std::sin(phi)});
    }
  }
  const int row = around + 1;
  for (int b = 0; b < bands; ++b)
    for (int a = 0; a < around; ++a) {
      const int i = b * row + a, j = i + row;
      if (b > 0) s.triangles.push_back({i, i + 1, j});
      if (b + 1 < bands) s.triangles.push_back({i + 1, j + 1, j});
    }
  return s;
}

TriangleSurface particle_box_surface(const std::vector<Vec3>& points, float particle_radius) {
  Vec3 lo{1e30f, 1e30f, 1e30f}, hi{-1e30f, -1e30f, -1e30f};
  for (const Vec3& p : points) {
    lo = Vec3{std::min(lo.x, p.x), std::min(lo.y, p.y), std::min(lo.z, p.z)};
    hi = Vec3{std::max(hi.x, p.x), std::max(hi.y, p.y), std::max(hi.z, p.z)};
  }
  const Vec3 r{particle_radius, particle_radius, particle_radius};
  return points.empty() ? TriangleSurface{} : box_surface(lo - r, hi + r);
}

}  // namespace arsim::solver
