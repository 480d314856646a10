#include <gtest/gtest.h>

#include "config.h"
#include "test_util.h"

using namespace arsim;

namespace {
std::string error_of(const nlohmann::json& j) {
  try {
    ServerConfig c;
    apply_json(c, j);
    validate(c);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(Config, RoundTripsThroughJson) {
  ServerConfig c;
  c.source = "tum:/data/x";
  c.fusion.volume.dims = Int3{128, 256, 64};
  c.fusion.volume.voxel_size_m = 0.004f;
  c.fusion.tracking.iterations = {3, 2, 1};
  c.fusion.recovery = fusion::RecoveryPolicy::Reset;
  ServerConfig d;
  apply_json(d, to_json(c));
  EXPECT_EQ(to_json(d), to_json(c));
  EXPECT_EQ(d.fusion.volume.dims.y, 256);
  EXPECT_EQ(d.fusion.tracking.iterations[2], 1);
  EXPECT_EQ(to_json(c)["volume"]["voxel_size_m"].get<double>(), 0.004);  // tidy, not 0.0040000002
}

TEST(Config, ErrorsNameTheField) {
  EXPECT_NE(error_of({{"volume", {{"voxel_size_m", -1}}}}).find("volume.voxel_size_m"), std::string::npos);
  EXPECT_NE(error_of({{"volume", {{"voxels", 5}}}}).find("volume.voxels: unknown key"), std::string::npos);
  EXPECT_NE(error_of({{"tracking", {{"iterations", {1, 2}}}}}).find("tracking.iterations"), std::string::npos);
  EXPECT_NE(error_of({{"tracking", {{"recovery", "pray"}}}}).find("tracking.recovery"), std::string::npos);
  EXPECT_NE(error_of({{"frames", "many"}}).find("frames: wrong type"), std::string::npos);
  EXPECT_NE(error_of({{"initial_pose", "somewhere"}}).find("initial_pose"), std::string::npos);
  EXPECT_NE(error_of({{"volume", {{"truncation_m", 0.001}}}}).find("volume.truncation_m"), std::string::npos);
  EXPECT_EQ(error_of({{"volume", {{"dims", 64}}}}), "");
}

TEST(Config, RobustLossPerPyramidLevel) {
  ServerConfig c;
  apply_json(c, {{"tracking", {{"robust_loss", {"tukey", "huber", "none"}}}}});
  validate(c);
  EXPECT_EQ(c.fusion.tracking.robust_loss[0], fusion::RobustLoss::Tukey);
  EXPECT_EQ(c.fusion.tracking.robust_loss[1], fusion::RobustLoss::Huber);
  EXPECT_EQ(c.fusion.tracking.robust_loss[2], fusion::RobustLoss::None);
  EXPECT_EQ(to_json(c)["tracking"]["robust_loss"], nlohmann::json({"tukey", "huber", "none"}));
  // One name is every level, and prints back as one name.
  apply_json(c, {{"tracking", {{"robust_loss", "huber"}}}});
  EXPECT_EQ(c.fusion.tracking.robust_loss[2], fusion::RobustLoss::Huber);
  EXPECT_EQ(to_json(c)["tracking"]["robust_loss"], "huber");
  EXPECT_NE(error_of({{"tracking", {{"robust_loss", {"tukey", "huber"}}}}}).find("tracking.robust_loss: expected a name or [fine, middle, coarse]"),
            std::string::npos);
  EXPECT_NE(error_of({{"tracking", {{"robust_loss", {"tukey", "cauchy", "huber"}}}}}).find("got 'cauchy'"), std::string::npos);
  // A fixed Huber threshold and a robust loss on any level do not mix.
  EXPECT_NE(error_of({{"tracking", {{"robust_loss", {"none", "none", "huber"}}, {"huber_delta_m", 0.01}}}})
                .find("tracking.huber_delta_m"),
            std::string::npos);
}

TEST(Config, SeenThroughTestNoiseWeightingAndTrackingRangeAreChecked) {
  EXPECT_EQ(error_of({{"tracking", {{"max_seen_through_ratio", 1.0}}}}), "");
  EXPECT_NE(error_of({{"tracking", {{"max_seen_through_ratio", 1.5}}}}).find("tracking.max_seen_through_ratio"),
            std::string::npos);
  EXPECT_EQ(error_of({{"volume", {{"depth_noise_weighting", true}}}}), "");
  // Weights count in 1/256 of an observation then: 255 observations fit 16 bits.
  EXPECT_NE(error_of({{"volume", {{"depth_noise_weighting", true}, {"max_weight", 300}}}}).find("volume.max_weight"),
            std::string::npos);
  // The default tracking model is noise-weighted: the same limit holds there.
  EXPECT_NE(error_of({{"volume", {{"max_weight", 300}}}}).find("tracking.model_depth_noise_weighting"),
            std::string::npos);
  EXPECT_EQ(error_of({{"volume", {{"max_weight", 300}}}, {"tracking", {{"model_depth_noise_weighting", false}}}}), "");
  EXPECT_NE(error_of({{"tracking", {{"max_depth_m", 0.2}}}}).find("tracking.max_depth_m"), std::string::npos);
  EXPECT_EQ(error_of({{"tracking", {{"max_depth_m", 0}}}}), "");
}

TEST(Config, FileErrorsNameTheFile) {
  test::TempDir tmp;
  test::write_text(tmp.file("bad.json"), "{ \"volume\": ");
  try {
    load_config_file(tmp.file("bad.json"));
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("bad.json"), std::string::npos);
  }
  EXPECT_THROW(load_config_file(tmp.file("absent.json")), ConfigError);
}

TEST(Config, TheVolumesKindAndAHashedVolumesStorageAreChecked) {
  ServerConfig c;
  apply_json(c, {{"volume", {{"kind", "hashed"}, {"block_capacity", 200000}, {"hash_buckets", 131072}}}});
  validate(c);
  EXPECT_EQ(c.fusion.volume.kind, fusion::VolumeKind::Hashed);
  EXPECT_EQ(c.fusion.volume.hash.block_capacity, 200000);
  EXPECT_EQ(to_json(c)["volume"]["kind"], "hashed");
  ServerConfig d;
  apply_json(d, to_json(c));
  EXPECT_EQ(to_json(d), to_json(c));
  EXPECT_EQ(error_of({{"volume", {{"kind", "octree"}}}}), "volume.kind: \"octree\" is not one of dense, hashed");
  EXPECT_NE(error_of({{"volume", {{"block_capacity", 0}}}}).find("volume.block_capacity: 1 to"), std::string::npos);
  EXPECT_NE(error_of({{"volume", {{"hash_buckets", 100000}}}}).find("volume.hash_buckets: a power of two"),
            std::string::npos);
  EXPECT_NE(error_of({{"volume", {{"hash_overflow", -1}}}}).find("volume.hash_overflow"), std::string::npos);
}
