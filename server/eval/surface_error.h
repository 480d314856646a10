#pragma once
// Distance of reconstructed geometry to a synthetic scene's true surface.
#include "core/math.h"
#include "fusion/mesh.h"
#include "synthetic/scene.h"

namespace arsim::eval {

struct SurfaceError {
  std::size_t vertices = 0;
  double mean_m = 0, rms_m = 0, median_m = 0, p95_m = 0;
};

// |SDF| of every mesh vertex after mapping it by mesh_to_scene.
SurfaceError mesh_surface_error(const Mesh& mesh, const synthetic::SceneDesc& scene,
                                const Rigid3& mesh_to_scene = rigid_identity());

}  // namespace arsim::eval
