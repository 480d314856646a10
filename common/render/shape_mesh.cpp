#include "render/shape_mesh.h"

#include <cmath>
#include <stdexcept>
#include <string>

namespace arsim::render {
namespace {

Vec3f sub(const float* a, const float* b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
Vec3f cross(const Vec3f& u, const Vec3f& v) {
  return {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
}
Vec3f normalized(const Vec3f& v) {
  const float n = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  return n > 0 ? Vec3f{v[0] / n, v[1] / n, v[2] / n} : Vec3f{0, 0, 0};
}

}  // namespace

ShapeMesh shape_mesh(const float* v, std::size_t nv, const uint32_t* t, std::size_t nt, bool smooth) {
  for (std::size_t i = 0; i < 3 * nt; ++i)
    if (t[i] >= nv)
      throw std::invalid_argument("shape: triangle index " + std::to_string(t[i]) + " is not one of its " +
                                  std::to_string(nv) + " vertices");
  ShapeMesh m;
  if (smooth) {
    std::vector<float> acc(3 * nv, 0.0f);
    for (std::size_t k = 0; k < nt; ++k) {
      const uint32_t* tri = t + 3 * k;
      const Vec3f n = cross(sub(v + 3 * tri[1], v + 3 * tri[0]), sub(v + 3 * tri[2], v + 3 * tri[0]));
      for (int c = 0; c < 3; ++c)
        for (int a = 0; a < 3; ++a) acc[3 * tri[c] + std::size_t(a)] += n[std::size_t(a)];
    }
    m.positions.assign(v, v + 3 * nv);
    for (std::size_t i = 0; i < nv; ++i) {
      const Vec3f n = normalized({acc[3 * i], acc[3 * i + 1], acc[3 * i + 2]});
      m.normals.insert(m.normals.end(), n.begin(), n.end());
    }
    m.indices.assign(t, t + 3 * nt);
    return m;
  }
  for (std::size_t k = 0; k < nt; ++k) {
    const uint32_t* tri = t + 3 * k;
    const Vec3f n = normalized(cross(sub(v + 3 * tri[1], v + 3 * tri[0]), sub(v + 3 * tri[2], v + 3 * tri[0])));
    for (int c = 0; c < 3; ++c) {
      m.indices.push_back(uint32_t(m.positions.size() / 3));
      m.positions.insert(m.positions.end(), v + 3 * tri[c], v + 3 * tri[c] + 3);
      m.normals.insert(m.normals.end(), n.begin(), n.end());
    }
  }
  return m;
}

}  // namespace arsim::render
