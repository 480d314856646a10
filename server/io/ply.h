#pragma once
// Triangle meshes as binary little-endian PLY with per-vertex position,
// normal and colour (the layout MeshLab, CloudCompare and Open3D read).
#include <stdexcept>
#include <string>

#include "fusion/mesh.h"
#include "solver/solver.h"

namespace arsim::io {

struct PlyError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

void write_ply(const std::string& path, const Mesh& mesh);
// Reads what write_ply writes (and any binary little-endian PLY with float
// x/y/z, optional float normals, optional uchar colours, and uchar/int faces).
Mesh read_ply(const std::string& path);

// One frame's particles as binary little-endian PLY: float x, y, z, uchar
// phase (0 rigid, 1 cloth, 2 fluid), int object. Retired particles are left out.
void write_particles_ply(const std::string& path, const solver::ParticleSnapshot& s, double time_s);

}  // namespace arsim::io
