#include "io/ply.h"

#include <cstring>
#include <fstream>
#include <sstream>
#include <vector>

namespace arsim::io {

void write_ply(const std::string& path, const Mesh& m) {
  std::ofstream f(path, std::ios::binary);
  if (!f) throw PlyError(path + ": cannot write mesh");
  const bool normals = m.normals.size() == m.positions.size();
  const bool colors = m.colors.size() == m.positions.size();
  f << "ply\nformat binary_little_endian 1.0\ncomment written by arsim\n";
  f << "element vertex " << m.positions.size() << "\n";
  f << "property float x\nproperty float y\nproperty float z\n";
  if (normals) f << "property float nx\nproperty float ny\nproperty float nz\n";
  if (colors) f << "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  f << "element face " << m.triangle_count() << "\nproperty list uchar int vertex_indices\nend_header\n";
  std::vector<char> buf;
  const std::size_t stride = 12 + (normals ? 12 : 0) + (colors ? 3 : 0);
  buf.resize(m.positions.size() * stride);
  char* p = buf.data();
  for (std::size_t i = 0; i < m.positions.size(); ++i) {
    std::memcpy(p, &m.positions[i], 12), p += 12;
    if (normals) std::memcpy(p, &m.normals[i], 12), p += 12;
    if (colors) std::memcpy(p, &m.colors[i], 3), p += 3;
  }
  f.write(buf.data(), std::streamsize(buf.size()));
  buf.resize(m.triangle_count() * 13);
  p = buf.data();
  for (std::size_t t = 0; t < m.triangle_count(); ++t) {
    *p++ = 3;
    for (int k = 0; k < 3; ++k) {
      const int32_t idx = int32_t(m.indices[3 * t + k]);
      std::memcpy(p, &idx, 4), p += 4;
    }
  }
  f.write(buf.data(), std::streamsize(buf.size()));
  if (!f) throw PlyError(path + ": write failed");
}

Mesh read_ply(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw PlyError(path + ": cannot open mesh");
  std::string line;
  std::getline(f, line);
  if (line != "ply") throw PlyError(path + ": not a PLY file");
  std::size_t nv = 0, nf = 0;
  std::vector<std::string> vprops;
  std::string element;
  bool binary_le = false, face_uchar_int = false;
  while (std::getline(f, line)) {
    std::istringstream in(line);
    std::string w;
    in >> w;
    if (w == "format") {
      std::string fmt;
      in >> fmt;
      binary_le = fmt == "binary_little_endian";
    } else if (w == "element") {
      in >> element;
      if (element == "vertex") in >> nv;
      else if (element == "face") in >> nf;
    } else if (w == "property") {
      std::string type, name;
      in >> type;
      if (type == "list") {
        std::string count_t, index_t;
        in >> count_t >> index_t >> name;
        face_uchar_int = count_t == "uchar" && (index_t == "int" || index_t == "uint");
      } else {
        in >> name;
        if (element == "vertex") vprops.push_back(type + " " + name);
      }
    } else if (w == "end_header") {
      break;
    }
  }
  if (!binary_le) throw PlyError(path + ": only binary_little_endian PLY is supported");
  if (nf && !face_uchar_int) throw PlyError(path + ": faces must be 'list uchar int'");
  Mesh m;
  m.positions.resize(nv);
  bool has_n = false, has_c = false;
  std::size_t stride = 0;
  for (const auto& p : vprops) {
    if (p.rfind("float n", 0) == 0) has_n = true;
    if (p.rfind("uchar ", 0) == 0) has_c = true;
    stride += p.rfind("float", 0) == 0 ? 4 : 1;
  }
  if (vprops.size() < 3 || vprops[0] != "float x" || vprops[1] != "float y" || vprops[2] != "float z")
    throw PlyError(path + ": vertices must start with float x, y, z");
  if (has_n) m.normals.resize(nv);
  if (has_c) m.colors.resize(nv);
  std::vector<char> buf(nv * stride);
  f.read(buf.data(), std::streamsize(buf.size()));
  if (!f) throw PlyError(path + ": truncated vertex data");
  for (std::size_t i = 0; i < nv; ++i) {
    const char* p = buf.data() + i * stride;
    std::memcpy(&m.positions[i], p, 12);
    p += 12;
    if (has_n) std::memcpy(&m.normals[i], p, 12), p += 12;
    if (has_c) std::memcpy(&m.colors[i], p, 3);
  }
  m.indices.resize(nf * 3);
  for (std::size_t t = 0; t < nf; ++t) {
    unsigned char count = 0;
    f.read(reinterpret_cast<char*>(&count), 1);
    if (!f || count != 3) throw PlyError(path + ": face " + std::to_string(t) + " is not a triangle or is truncated");
    int32_t idx[3];
    f.read(reinterpret_cast<char*>(idx), 12);
    if (!f) throw PlyError(path + ": truncated face data");
    for (int k = 0; k < 3; ++k) {
      if (idx[k] < 0 || std::size_t(idx[k]) >= nv) throw PlyError(path + ": face index out of range");
      m.indices[3 * t + k] = uint32_t(idx[k]);
    }
  }
  return m;
}

void write_particles_ply(const std::string& path, const solver::ParticleSnapshot& s, double time_s) {
  std::size_t count = 0;
  for (uint32_t ph : s.phases)
    if (!(ph & solver::kPhaseRetired)) ++count;
  std::ofstream f(path, std::ios::binary);
  if (!f) throw PlyError(path + ": cannot write particles");
  f << "ply\nformat binary_little_endian 1.0\ncomment arsim particles, simulation time " << time_s
    << " s\nelement vertex " << count
    << "\nproperty float x\nproperty float y\nproperty float z\nproperty uchar phase\nproperty int object\nend_header\n";
  for (std::size_t i = 0; i < s.positions.size(); ++i) {
    const uint32_t ph = s.phases[i];
    if (ph & solver::kPhaseRetired) continue;
    const float xyz[3] = {s.positions[i].x, s.positions[i].y, s.positions[i].z};
    const uint8_t kind = (ph & solver::kPhaseFluid) ? 2 : (ph & solver::kPhaseCloth) ? 1 : 0;
    const int32_t object = int32_t(solver::phase_object(ph));
    f.write(reinterpret_cast<const char*>(xyz), sizeof xyz);
    f.write(reinterpret_cast<const char*>(&kind), 1);
    f.write(reinterpret_cast<const char*>(&object), sizeof object);
  }
  if (!f) throw PlyError(path + ": write failed");
}

}  // namespace arsim::io
