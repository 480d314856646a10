// Fusion's acceptance on the real recordings and the synthetic room: the
// numbers a user can reproduce with arsim-server. Every run uses the default
// configuration; a recording's file in deploy/configs sets only what the
// dataset itself defines (TUM fr2's depth scale).
#include <gtest/gtest.h>

#include "config.h"
#include "eval/ate.h"
#include "eval/depth_agreement.h"
#include "eval/surface_error.h"
#include "fusion_runner.h"
#include "io/ply.h"
#include "report.h"
#include "synthetic/room.h"
#include "test_util.h"

using namespace arsim;

namespace {

ServerConfig config_for(const std::string& name) {
  return load_config_file(std::string(ARSIM_CONFIG_DIR) + "/" + name);
}

// The default configuration on a source.
ServerConfig defaults_on(const std::string& source) {
  ServerConfig c;
  c.source = source;
  return c;
}

}  // namespace

TEST(FusionAcceptance, SyntheticRoomTrajectoryAndSurface) {
  ServerConfig c = defaults_on("synthetic:room");
  auto src = source::open_source(c.source, c.source_options);
  RunResult r = run_fusion(*src, c.fusion, {});
  EXPECT_EQ(r.lost, 0);
  const auto ate = eval::absolute_trajectory_error(r.trajectory, src->ground_truth());
  std::printf("synthetic:room ATE RMSE %.3f cm over %zu poses\n", ate.rmse_m * 100, ate.pairs);
  EXPECT_EQ(ate.pairs, 300u);
  EXPECT_LE(ate.rmse_m, 0.001);
  const Mesh m = r.fusion->volume().extract_mesh();
  const auto err = eval::mesh_surface_error(m, synthetic::room_scene().scene,
                                            eval::first_pose_alignment(r.trajectory, src->ground_truth()));
  const float voxel = r.fusion->volume().voxel_size();
  std::printf("mesh: %zu vertices, mean distance to the true surface %.2f mm (voxel %.1f mm)\n", err.vertices,
              err.mean_m * 1000, voxel * 1000);
  EXPECT_LE(err.mean_m, 0.5 * voxel);
}

TEST(FusionAcceptance, TumFr2DeskAte) {
  ARSIM_REQUIRE_DATASET(dir, "tum_fr2_desk_50");
  ServerConfig c = config_for("tum.json");
  c.source = "tum:" + dir;
  auto src = source::open_source(c.source, c.source_options);
  RunResult r = run_fusion(*src, c.fusion, {});
  EXPECT_EQ(r.processed, 50);
  EXPECT_EQ(r.lost, 0);
  const auto ate = eval::absolute_trajectory_error(r.trajectory, src->ground_truth());
  std::printf("TUM fr2/desk (50 frames) ATE RMSE %.3f cm over %zu poses\n", ate.rmse_m * 100, ate.pairs);
  EXPECT_EQ(ate.pairs, 50u);
  EXPECT_LE(ate.rmse_m, 0.0065);
}

// The dataset's poses come from the authors' own KinectFusion run, not from
// motion capture, and they are not free of faults: frame 122's pose is 3.6 cm
// and 1.4 degrees from frame 121's, where the depth of the two frames says the
// camera moved 0.6 cm. No continuous trajectory can follow such a step, so
// the test finds the faults from the depth as it fuses (where the dataset's
// step leaves less than half the depth within 1 cm that the tracker's step
// does), and holds each part between the faults to 1.3 cm and the whole
// run, fault included, to 2.1 cm.
TEST(FusionAcceptance, SevenScenesRedKitchenAteAndMesh) {
  ARSIM_REQUIRE_DATASET(dir, "7scenes_redkitchen_0000_0299");
  ServerConfig c = defaults_on("7scenes:" + dir);
  auto src = source::open_source(c.source, c.source_options);
  // Where the dataset's step between two frames disagrees with their depth and
  // the tracker's agrees, the dataset's poses break. Checked as the frames
  // are fused.
  std::vector<std::size_t> breaks;
  std::vector<float> previous;
  Rigid3 previous_truth, previous_tracked;
  std::size_t index = 0;
  FusionRun run(*src, c.fusion, {});
  source::RgbdFrame f;
  for (FusionRun::Step step; (step = run.read(f)) != FusionRun::Step::End;) {
    if (step != FusionRun::Step::Frame) continue;
    run.fuse(f);
    const fusion::KinectFusion& kf = *run.fusion();
    ASSERT_TRUE(f.ground_truth.has_value());
    if (index > 0) {
      const auto by_truth = eval::depth_agreement(previous, f.depth, f.intrinsics, previous_truth, *f.ground_truth);
      const auto by_tracker = eval::depth_agreement(previous, f.depth, f.intrinsics, previous_tracked, kf.pose());
      if (by_truth.inlier_fraction < 0.5 * by_tracker.inlier_fraction) {
        std::printf("dataset pose break at frame %zu: its step leaves %.0f%% of the depth within 1 cm "
                    "(median %.1f mm), the tracker's %.0f%% (median %.1f mm)\n",
                    index, 100 * by_truth.inlier_fraction, 1e3 * by_truth.median_residual_m,
                    100 * by_tracker.inlier_fraction, 1e3 * by_tracker.median_residual_m);
        breaks.push_back(index);
      }
    }
    previous = f.depth;
    previous_truth = *f.ground_truth;
    previous_tracked = kf.pose();
    ++index;
  }
  const RunResult r = run.finish();
  EXPECT_EQ(r.processed, 300);
  EXPECT_EQ(r.lost, 0);
  const auto truth = src->ground_truth();
  const auto ate = eval::absolute_trajectory_error(r.trajectory, truth);
  std::printf("7-Scenes redkitchen 0-299 ATE RMSE %.3f cm over %zu poses\n", ate.rmse_m * 100, ate.pairs);
  ASSERT_EQ(ate.pairs, 300u);
  ASSERT_EQ(r.trajectory.size(), 300u);
  EXPECT_LE(ate.rmse_m, 0.021);
  // The parts must stay long enough for their ATE to mean something: a
  // detector that cut the run everywhere would let any trajectory pass.
  constexpr std::size_t kShortestPart = 50;
  breaks.push_back(r.trajectory.size());
  std::size_t begin = 0;
  for (std::size_t end : breaks) {
    const std::vector<io::StampedPose> est(r.trajectory.begin() + std::ptrdiff_t(begin),
                                           r.trajectory.begin() + std::ptrdiff_t(end));
    const auto part = eval::absolute_trajectory_error(est, truth);
    std::printf("frames %zu-%zu: ATE RMSE %.3f cm over %zu poses\n", begin, end - 1, part.rmse_m * 100, part.pairs);
    EXPECT_EQ(part.pairs, end - begin);
    EXPECT_GE(end - begin, kShortestPart) << "a part of the run between two detected pose faults is too short";
    EXPECT_LE(part.rmse_m, 0.013);
    begin = end;
  }

  const Mesh m = r.fusion->volume().extract_mesh();
  // More than 5 m^2 of the kitchen's counters and cupboards (two triangles a
  // square centimetre at 1 cm voxels) inside the default 3.84 m volume.
  EXPECT_GT(m.triangle_count(), 100000u);
  test::TempDir tmp;
  io::write_ply(tmp.file("kitchen.ply"), m);
  EXPECT_EQ(io::read_ply(tmp.file("kitchen.ply")).triangle_count(), m.triangle_count());
}

TEST(FusionAcceptance, FakenectTrackedAndIntegratedThroughout) {
  ARSIM_REQUIRE_DATASET(dir, "fakenect_planes");
  ServerConfig c = defaults_on("fakenect:" + dir);
  auto src = source::open_source(c.source, c.source_options);
  RunResult r = run_fusion(*src, c.fusion, {});
  EXPECT_EQ(r.read, 36);
  EXPECT_EQ(r.skipped, 0);
  EXPECT_EQ(r.processed, 36);
  int integrated = 0;
  for (const auto& f : r.frames) integrated += f.report.integrated;
  std::printf("fakenect_planes: %d of %d depth frames integrated, %d tracked\n", integrated, r.processed, r.tracked);
  EXPECT_EQ(integrated, 36);
  EXPECT_EQ(r.tracked, 36);  // the first frame and 35 tracked ones
  EXPECT_EQ(r.lost, 0);
  EXPECT_GT(r.fusion->volume().extract_mesh().triangle_count(), 10000u);
}

namespace {

// Drops `count` frames from `first` on (a fast motion as the tracker sees it)
// and checks that tracking recovers within 30 frames, that the recovery is in
// the stats, and that the trajectory after it is as good as `max_ate_m`.
void check_recovery_after_a_drop(const ServerConfig& c, int frames, int first, int count, double max_ate_m) {
  auto src = source::open_source(c.source, c.source_options);
  RunOptions o;
  o.max_frames = frames;
  o.drop_first = first;
  o.drop_count = count;
  RunResult r = run_fusion(*src, c.fusion, o);
  EXPECT_EQ(r.dropped, count);
  EXPECT_EQ(r.processed, frames - count);
  int lost_before = 0, first_tracked_after = -1;
  for (const auto& f : r.frames) {
    const bool lost = f.report.state == fusion::TrackState::Lost || f.report.state == fusion::TrackState::Reset;
    if (f.index < first) lost_before += lost;
    if (f.index >= first + count && !lost && first_tracked_after < 0) first_tracked_after = f.index;
  }
  EXPECT_EQ(lost_before, 0);
  ASSERT_GE(first_tracked_after, 0) << "never tracked again after the drop";
  const int frames_to_recover = first_tracked_after - (first + count);
  std::printf("%s: %d frames dropped from %d; tracked again %d frames after the gap (%zu lost episodes, %d resets)\n",
              c.source.c_str(), count, first, frames_to_recover, r.lost_episodes.size(), r.resets);
  EXPECT_LE(frames_to_recover, 30);
  EXPECT_EQ(r.resets, 0);  // the map is kept
  for (const auto& e : r.lost_episodes) {
    EXPECT_TRUE(e.recovered) << "lost from frame " << e.first_index;
    EXPECT_LE(e.frames, 30);
  }
  // The stats a user reads say the same.
  const nlohmann::json stats = stats_json(r, {}, {});
  EXPECT_EQ(stats["frames"]["dropped"].get<int>(), count);
  EXPECT_EQ(stats["tracking"]["lost_episodes"].size(), r.lost_episodes.size());
  EXPECT_EQ(stats["tracking"]["recoveries"].get<int>(), int(r.lost_episodes.size()));
  // Recovered onto the right pose, not only onto some pose.
  const auto ate = eval::absolute_trajectory_error(r.trajectory, src->ground_truth());
  std::printf("  ATE RMSE %.3f cm over %zu poses\n", ate.rmse_m * 100, ate.pairs);
  EXPECT_LE(ate.rmse_m, max_ate_m);
}

}  // namespace

TEST(FusionAcceptance, TumFr2DeskRecoversFromTenDroppedFrames) {
  ARSIM_REQUIRE_DATASET(dir, "tum_fr2_desk_50");
  ServerConfig c = config_for("tum.json");
  c.source = "tum:" + dir;
  check_recovery_after_a_drop(c, 50, 20, 10, 0.0065);
}

// Frames 0-121, before the dataset's pose fault (see above), held to the
// same bound as each part of the full run.
TEST(FusionAcceptance, SevenScenesRedKitchenRecoversFromTenDroppedFrames) {
  ARSIM_REQUIRE_DATASET(dir, "7scenes_redkitchen_0000_0299");
  check_recovery_after_a_drop(defaults_on("7scenes:" + dir), 122, 50, 10, 0.013);
}
