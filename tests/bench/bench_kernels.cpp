// Google Benchmark timings of the fusion kernels on one 640x480 synthetic
// frame and a 512^3 volume (4 m at 8 mm): the per-kernel view behind
// arsim-bench-fusion's per-stage numbers, and the tuned CUDA ICP reduction
// against its portable reference.
#include <benchmark/benchmark.h>

#include <memory>

#include "core/backend.h"
#include "fusion/icp.h"
#include "fusion/preprocess.h"
#include "fusion/volume.h"
#include "synthetic/render.h"
#include "synthetic/room.h"

using namespace arsim;
using namespace arsim::fusion;

namespace {

struct Fixture {
  Intrinsics k{525.0f, 525.0f, 319.5f, 239.5f, 640, 480};
  Rigid3 pose = synthetic::room_scene().camera_pose(3.0);
  DeviceImage<float> clean{640, 480}, depth{640, 480}, filtered{640, 480};
  DeviceImage<Vec3> scratch_n{640, 480}, vertices{640, 480}, normals{640, 480}, model_v{640, 480}, model_n{640, 480};
  DeviceImage<Rgb8> color{640, 480};
  std::unique_ptr<TsdfVolume> volume;

  Fixture() {
    synthetic::KinectNoise noise;
    synthetic::render_kinect_frame(synthetic::room_scene().scene, k, pose, noise, 1, 0,
                                   {clean.view(), scratch_n.view(), depth.view(), color.view()});
    VolumeConfig c;
    c.dims = Int3{512, 512, 512};
    c.voxel_size_m = 0.008f;
    c.integration.truncation_m = 0.024f;
    const Vec3 centre = pose * Vec3{0, 0, 2.0f};
    c.origin = centre - Vec3{2.048f, 2.048f, 2.048f};
    volume = make_volume(c);
    bilateral_filter(depth.view(), filtered.view(), BilateralParams{});
    vertex_map(filtered.view(), k, vertices.view());
    normal_map(vertices.view(), normals.view(), 0.05f);
    volume->integrate(depth.view(), color.view(), k, pose);
    volume->raycast(k, pose, model_v.view(), model_n.view(), ImageView<Rgb8>{}, depth.view());
  }
};

Fixture& fixture() {
  static Fixture f;
  return f;
}

void BM_Bilateral(benchmark::State& s) {
  Fixture& f = fixture();
  for (auto _ : s) {
    bilateral_filter(f.depth.view(), f.filtered.view(), BilateralParams{});
    backend::synchronize();
  }
}

template <bool Tuned>
void BM_IcpLinearise(benchmark::State& s) {
  Fixture& f = fixture();
  const Rigid3 estimate{f.pose.R, f.pose.t + Vec3{0.003f, 0, 0}};
  for (auto _ : s) {
    const IcpSystem sys = Tuned ? icp_linearise(f.vertices.view(), f.normals.view(), f.model_v.view(), f.model_n.view(),
                                                f.k, estimate, f.pose, IcpParams{})
                                : icp_linearise_reference(f.vertices.view(), f.normals.view(), f.model_v.view(),
                                                          f.model_n.view(), f.k, estimate, f.pose, IcpParams{});
    benchmark::DoNotOptimize(sys.inliers);
  }
}

void BM_Integrate512(benchmark::State& s) {
  Fixture& f = fixture();
  for (auto _ : s) {
    f.volume->integrate(f.depth.view(), f.color.view(), f.k, f.pose);
    backend::synchronize();
  }
}

void BM_Raycast512(benchmark::State& s) {
  Fixture& f = fixture();
  for (auto _ : s) {
    f.volume->raycast(f.k, f.pose, f.model_v.view(), f.model_n.view(), ImageView<Rgb8>{}, f.depth.view());
    backend::synchronize();
  }
}

}  // namespace

BENCHMARK(BM_Bilateral)->Unit(benchmark::kMicrosecond)->UseRealTime();
BENCHMARK(BM_IcpLinearise<true>)->Name("BM_IcpLinearise/tuned")->Unit(benchmark::kMicrosecond)->UseRealTime();
BENCHMARK(BM_IcpLinearise<false>)->Name("BM_IcpLinearise/portable")->Unit(benchmark::kMicrosecond)->UseRealTime();
BENCHMARK(BM_Integrate512)->Unit(benchmark::kMicrosecond)->UseRealTime();
BENCHMARK(BM_Raycast512)->Unit(benchmark::kMicrosecond)->UseRealTime();

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (!backend::device_available()) {
    std::fprintf(stderr, "bench_kernels: no CUDA device for the CUDA backend\n");
    return 1;
  }
  benchmark::AddCustomContext("arsim_backend", backend::name());
  benchmark::AddCustomContext("arsim_device", backend::device_description());
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
