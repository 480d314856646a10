#include "eval/surface_error.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "core/stage_timer.h"

namespace arsim::eval {

SurfaceError mesh_surface_error(const Mesh& mesh, const synthetic::SceneDesc& scene, const Rigid3& T) {
  SurfaceError e;
  e.vertices = mesh.positions.size();
  if (e.vertices == 0) return e;
  std::vector<double> d(e.vertices);
#pragma omp parallel for
  for (long i = 0; i < long(e.vertices); ++i) d[i] = std::fabs(synthetic::scene_sdf(scene, T * mesh.positions[i]));
  double sum = 0, sq = 0;
  for (double v : d) sum += v, sq += v * v;
  e.mean_m = sum / double(d.size());
  e.rms_m = std::sqrt(sq / double(d.size()));
  e.median_m = median(d);
  e.p95_m = percentile(d, 0.95);
  return e;
}

}  // namespace arsim::eval
