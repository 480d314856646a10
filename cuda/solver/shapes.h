#pragma once
// Rigid shapes as particle centres (body frame, metres): the solid is sampled
// on a cubic lattice of one particle diameter, so neighbouring particles just
// touch and the surface is covered without gaps.
#include <array>
#include <cstdint>
#include <vector>

#include "core/math.h"

namespace arsim::solver {

// The most particles a shape may have unless the caller says fewer (a
// solver's capacity is at most 2^26): the generators below refuse a larger
// shape, naming the field, before they allocate anything.
constexpr int kMaxShapeParticles = 1 << 26;

// Every lattice point inside the box of these half extents (at least one
// particle per axis, centred).
std::vector<Vec3> box_points(Vec3 half_extents, float spacing, int max_particles = kMaxShapeParticles);
// Lattice points inside the sphere.
std::vector<Vec3> sphere_points(float radius, float spacing, int max_particles = kMaxShapeParticles);
// Lattice points inside a closed triangle mesh (inside = an odd number of
// crossings along +x). Throws std::invalid_argument if the mesh is empty,
// non-finite or encloses no lattice point, and when the rays' tests of every
// triangle would take more than a few seconds (a mesh far too fine for the
// particle size).
std::vector<Vec3> mesh_points(const std::vector<Vec3>& vertices, const std::vector<std::array<int, 3>>& triangles,
                              float spacing, int max_particles = kMaxShapeParticles);

// Fluid particle centres on the cubic lattice of `spacing` filling the box
// [lo, hi], the first half a spacing in from lo (empty if it fits none).
std::vector<Vec3> fluid_block_points(Vec3 lo, Vec3 hi, float spacing, int max_particles = kMaxShapeParticles);

// Where each particle of a rigid shape lies relative to the shape's surface,
// the per-particle signed distance field of Macklin et al. 2014 (section 5.1):
// `depth` is how far the particle is below the outer layer of particles (0 on
// it), `normal` the body-frame direction out of the shape from there. A
// particle is on the outer layer unless it has a neighbour within 1.5 spacing
// on both sides of every body axis, so flat and collinear shapes are all
// surface; where out is either way (inside such a shape) the normal is zero. Contacts between two bodies use it to push deep overlap out the
// near way instead of along the directions of overlapping pairs, which cancel.
// `open_faces` marks the faces of the particle's lattice cell (the cube of
// one spacing around it) that have no face neighbour, so lie on the shape's
// surface: bit 2a for +a and 2a + 1 for -a along body axis a. Fluid meets
// the body there (body_cell_contact).
struct SurfacePoint {
  Vec3 normal;
  float depth;
  uint32_t open_faces = 0;
};
std::vector<SurfacePoint> rigid_surface(const std::vector<Vec3>& points, float spacing);

// A rigid shape's outside as triangles in its body frame, for drawing it
// (the solver itself only sees the particles). smooth: shade with normals
// averaged over the triangles at a vertex; otherwise each triangle is flat.
struct TriangleSurface {
  std::vector<Vec3> vertices;
  std::vector<std::array<int, 3>> triangles;
  bool smooth = false;
};
// The box [lo, hi], outward-facing triangles.
TriangleSurface box_surface(Vec3 lo, Vec3 hi);
// A sphere of latitude/longitude bands (segments around, segments / 2 from pole to pole).
TriangleSurface sphere_surface(Vec3 center, float radius, int segments = 24);
// What a box's particles cover: their lattice's bounds grown by the particle
// radius, which is where the box meets anything else.
TriangleSurface particle_box_surface(const std::vector<Vec3>& points, float particle_radius);

}  // namespace arsim::solver
