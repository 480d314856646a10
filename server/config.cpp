#include "config.h"
#include "json_util.h"
#include "fusion/tsdf_update.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <set>

namespace arsim {

using nlohmann::json;

namespace {

// Floats printed through double show their binary tails (0.029999999...);
// seven significant digits are what a float holds.
json tidy_floats(const json& j) {
  if (j.is_number_float()) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.7g", j.get<double>());
    return std::strtod(buf, nullptr);
  }
  if (j.is_object() || j.is_array()) {
    json out = j;
    for (auto it = out.begin(); it != out.end(); ++it) *it = tidy_floats(*it);
    return out;
  }
  return j;
}

json vec3_json(Vec3 v) { return json::array({v.x, v.y, v.z}); }

using json_util::check_keys;
using json_util::get;
using json_util::get_vec3;

std::string tracking_recovery(fusion::RecoveryPolicy p) { return fusion::to_string(p); }

std::string robust_loss_name(fusion::RobustLoss l) {
  switch (l) {
    case fusion::RobustLoss::Huber: return "huber";
    case fusion::RobustLoss::Tukey: return "tukey";
    case fusion::RobustLoss::None: break;
  }
  return "none";
}

// A name where every level has the same loss, else [fine, middle, coarse].
json robust_loss_json(const std::array<fusion::RobustLoss, fusion::kPyramidLevels>& losses) {
  if (losses[0] == losses[1] && losses[1] == losses[2]) return robust_loss_name(losses[0]);
  json a = json::array();
  for (fusion::RobustLoss l : losses) a.push_back(robust_loss_name(l));
  return a;
}

}  // namespace

json to_json(const ServerConfig& c) {
  const auto& f = c.fusion;
  const auto& v = f.volume;
  const auto& t = f.tracking;
  json j;
  j["source"] = c.source;
  j["frames"] = c.frames;
  j["loop"] = c.loop;
  j["realtime"] = c.realtime;
  j["initial_pose"] = c.initial_pose;
  j["depth_units_per_metre"] = c.source_options.depth_units_per_metre ? json(*c.source_options.depth_units_per_metre) : json();
  if (c.source_options.intrinsics) {
    const auto& k = *c.source_options.intrinsics;
    j["intrinsics"] = json::array({k.fx, k.fy, k.cx, k.cy, k.width, k.height});
  } else {
    j["intrinsics"] = json();
  }
  j["tum_camera"] = c.source_options.tum_camera;
  j["freenect_library"] = c.source_options.freenect_library;
  j["synthetic"] = {{"frames", c.source_options.synthetic_frames},
                    {"seed", c.source_options.synthetic_seed},
                    {"noise", c.source_options.synthetic_noise}};
  j["volume"] = {{"kind", fusion::to_string(v.kind)},
                 {"dims", json::array({v.dims.x, v.dims.y, v.dims.z})},
                 {"voxel_size_m", v.voxel_size_m},
                 {"center_in_first_camera_m", vec3_json(f.volume_center_in_first_camera)},
                 {"truncation_m", v.integration.truncation_m},
                 {"max_weight", v.integration.max_weight},
                 {"depth_noise_weighting", v.integration.depth_noise_weighting},
                 {"min_depth_m", v.integration.min_depth_m},
                 {"max_depth_m", v.integration.max_depth_m},
                 {"perpendicular_sdf", v.integration.perpendicular_sdf},
                 {"min_incidence_cos", v.integration.min_incidence_cos},
                 {"skip_free_bricks", v.skip_free_bricks},
                 {"smooth_collision_field", v.smooth_collision_field},
                 {"block_capacity", v.hash.block_capacity},
                 {"hash_buckets", v.hash.bucket_count},
                 {"hash_overflow", v.hash.overflow_capacity}};
  j["bilateral"] = {{"sigma_space_px", f.bilateral.sigma_space_px},
                    {"sigma_depth_m", f.bilateral.sigma_depth_m},
                    {"radius_px", f.bilateral.radius_px}};
  j["tracking"] = {{"iterations", json::array({t.iterations[0], t.iterations[1], t.iterations[2]})},
                   {"convergence", t.convergence},
                   {"max_distance_m", t.icp.max_distance_m},
                   {"max_angle_deg", t.icp.max_angle_deg},
                   {"huber_delta_m", t.icp.huber_delta_m},
                   {"depth_noise_weighting", t.icp.depth_noise_weighting},
                   {"incidence_weighting", t.icp.incidence_weighting},
                   {"min_inlier_ratio", t.min_inlier_ratio},
                   {"min_inlier_fraction", t.min_inlier_fraction},
                   {"max_rmse_m", t.max_rmse_m},
                   {"max_seen_through_ratio", t.max_seen_through_ratio},
                   {"max_condition", t.max_condition},
                   {"max_translation_m", t.max_translation_m},
                   {"max_rotation_deg", t.max_rotation_deg},
                   {"constant_velocity", t.constant_velocity},
                   {"max_depth_m", t.max_depth_m},
                   {"model_depth_noise_weighting", t.model_depth_noise_weighting},
                   {"robust_loss", robust_loss_json(t.robust_loss)},
                   {"photometric_weight", t.icp.photometric_weight},
                   {"robust_min_sigma_m", t.robust_min_sigma_m},
                   {"robust_noise_floor", t.robust_noise_floor},
                   {"degenerate_fallback", t.degenerate_fallback},
                   {"relocalise_widening", t.relocalise_widening},
                   {"recovery", tracking_recovery(f.recovery)},
                   {"reset_after_lost", f.reset_after_lost}};
  return tidy_floats(j);
}

void apply_json(ServerConfig& c, const json& j) {
  check_keys(j, "", {"source", "frames", "loop", "realtime", "initial_pose", "depth_units_per_metre", "intrinsics", "tum_camera",
                     "freenect_library", "synthetic", "volume", "bilateral", "tracking"});
  auto& f = c.fusion;
  if (j.contains("source")) c.source = get<std::string>(j["source"], "source");
  if (j.contains("frames")) c.frames = get<int>(j["frames"], "frames");
  if (j.contains("loop")) c.loop = get<bool>(j["loop"], "loop");
  if (j.contains("realtime")) c.realtime = get<bool>(j["realtime"], "realtime");
  if (j.contains("initial_pose")) c.initial_pose = get<std::string>(j["initial_pose"], "initial_pose");
  if (j.contains("depth_units_per_metre")) {
    if (j["depth_units_per_metre"].is_null()) c.source_options.depth_units_per_metre.reset();
    else c.source_options.depth_units_per_metre = get<double>(j["depth_units_per_metre"], "depth_units_per_metre");
  }
  if (j.contains("intrinsics")) {
    const json& k = j["intrinsics"];
    if (k.is_null()) {
      c.source_options.intrinsics.reset();
    } else {
      if (!k.is_array() || (k.size() != 4 && k.size() != 6))
        throw ConfigError("intrinsics: expected [fx, fy, cx, cy] or [fx, fy, cx, cy, width, height]");
      Intrinsics in{get<float>(k[0], "intrinsics"), get<float>(k[1], "intrinsics"), get<float>(k[2], "intrinsics"),
                    get<float>(k[3], "intrinsics"), 640, 480};
      if (k.size() == 6) in.width = get<int>(k[4], "intrinsics"), in.height = get<int>(k[5], "intrinsics");
      c.source_options.intrinsics = in;
    }
  }
  if (j.contains("tum_camera")) c.source_options.tum_camera = get<std::string>(j["tum_camera"], "tum_camera");
  if (j.contains("freenect_library"))
    c.source_options.freenect_library = get<std::string>(j["freenect_library"], "freenect_library");
  if (j.contains("synthetic")) {
    const json& s = j["synthetic"];
    check_keys(s, "synthetic", {"frames", "seed", "noise"});
    if (s.contains("frames")) c.source_options.synthetic_frames = get<int>(s["frames"], "synthetic.frames");
    if (s.contains("seed")) c.source_options.synthetic_seed = get<uint32_t>(s["seed"], "synthetic.seed");
    if (s.contains("noise")) c.source_options.synthetic_noise = get<bool>(s["noise"], "synthetic.noise");
  }
  if (j.contains("volume")) {
    const json& v = j["volume"];
    check_keys(v, "volume", {"kind", "dims", "voxel_size_m", "center_in_first_camera_m", "truncation_m", "max_weight", "depth_noise_weighting",
                             "min_depth_m", "max_depth_m", "perpendicular_sdf", "min_incidence_cos",
                             "skip_free_bricks", "smooth_collision_field", "block_capacity", "hash_buckets",
                             "hash_overflow"});
    auto& vc = f.volume;
    if (v.contains("kind")) {
      const std::string kind = get<std::string>(v["kind"], "volume.kind");
      if (kind == "dense") vc.kind = fusion::VolumeKind::Dense;
      else if (kind == "hashed") vc.kind = fusion::VolumeKind::Hashed;
      else throw ConfigError("volume.kind: \"" + kind + "\" is not one of dense, hashed");
    }
    if (v.contains("dims")) {
      const json& d = v["dims"];
      if (d.is_number_integer()) {
        const int n = get<int>(d, "volume.dims");
        vc.dims = Int3{n, n, n};
      } else {
        if (!d.is_array() || d.size() != 3) throw ConfigError("volume.dims: expected N or [X, Y, Z]");
        vc.dims = Int3{get<int>(d[0], "volume.dims"), get<int>(d[1], "volume.dims"), get<int>(d[2], "volume.dims")};
      }
    }
    if (v.contains("voxel_size_m")) vc.voxel_size_m = get<float>(v["voxel_size_m"], "volume.voxel_size_m");
    if (v.contains("center_in_first_camera_m"))
      f.volume_center_in_first_camera = get_vec3(v["center_in_first_camera_m"], "volume.center_in_first_camera_m");
    if (v.contains("truncation_m")) vc.integration.truncation_m = get<float>(v["truncation_m"], "volume.truncation_m");
    if (v.contains("max_weight")) vc.integration.max_weight = get<int>(v["max_weight"], "volume.max_weight");
    if (v.contains("depth_noise_weighting"))
      vc.integration.depth_noise_weighting = get<bool>(v["depth_noise_weighting"], "volume.depth_noise_weighting");
    if (v.contains("min_depth_m")) vc.integration.min_depth_m = get<float>(v["min_depth_m"], "volume.min_depth_m");
    if (v.contains("max_depth_m")) vc.integration.max_depth_m = get<float>(v["max_depth_m"], "volume.max_depth_m");
    if (v.contains("perpendicular_sdf"))
      vc.integration.perpendicular_sdf = get<bool>(v["perpendicular_sdf"], "volume.perpendicular_sdf");
    if (v.contains("min_incidence_cos"))
      vc.integration.min_incidence_cos = get<float>(v["min_incidence_cos"], "volume.min_incidence_cos");
    if (v.contains("skip_free_bricks")) vc.skip_free_bricks = get<bool>(v["skip_free_bricks"], "volume.skip_free_bricks");
    if (v.contains("smooth_collision_field"))
      vc.smooth_collision_field = get<bool>(v["smooth_collision_field"], "volume.smooth_collision_field");
    if (v.contains("block_capacity")) vc.hash.block_capacity = get<int>(v["block_capacity"], "volume.block_capacity");
    if (v.contains("hash_buckets")) vc.hash.bucket_count = get<int>(v["hash_buckets"], "volume.hash_buckets");
    if (v.contains("hash_overflow")) vc.hash.overflow_capacity = get<int>(v["hash_overflow"], "volume.hash_overflow");
  }
  if (j.contains("bilateral")) {
    const json& b = j["bilateral"];
    check_keys(b, "bilateral", {"sigma_space_px", "sigma_depth_m", "radius_px"});
    if (b.contains("sigma_space_px")) f.bilateral.sigma_space_px = get<float>(b["sigma_space_px"], "bilateral.sigma_space_px");
    if (b.contains("sigma_depth_m")) f.bilateral.sigma_depth_m = get<float>(b["sigma_depth_m"], "bilateral.sigma_depth_m");
    if (b.contains("radius_px")) f.bilateral.radius_px = get<int>(b["radius_px"], "bilateral.radius_px");
  }
  if (j.contains("tracking")) {
    const json& t = j["tracking"];
    check_keys(t, "tracking", {"iterations", "convergence", "max_distance_m", "max_angle_deg", "huber_delta_m", "depth_noise_weighting", "incidence_weighting", "min_inlier_ratio", "min_inlier_fraction",
                               "max_rmse_m", "max_seen_through_ratio", "max_condition", "max_translation_m", "max_rotation_deg", "constant_velocity", "max_depth_m", "model_depth_noise_weighting", "recovery",
                               "reset_after_lost", "robust_loss", "robust_min_sigma_m", "robust_noise_floor", "photometric_weight", "degenerate_fallback",
                               "relocalise_widening"});
    auto& tp = f.tracking;
    if (t.contains("iterations")) {
      const json& it = t["iterations"];
      if (!it.is_array() || it.size() != 3) throw ConfigError("tracking.iterations: expected [fine, middle, coarse]");
      for (int i = 0; i < 3; ++i) tp.iterations[i] = get<int>(it[i], "tracking.iterations");
    }
    if (t.contains("convergence")) tp.convergence = get<double>(t["convergence"], "tracking.convergence");
    if (t.contains("max_distance_m")) tp.icp.max_distance_m = get<float>(t["max_distance_m"], "tracking.max_distance_m");
    if (t.contains("max_angle_deg")) tp.icp.max_angle_deg = get<float>(t["max_angle_deg"], "tracking.max_angle_deg");
    if (t.contains("huber_delta_m")) tp.icp.huber_delta_m = get<float>(t["huber_delta_m"], "tracking.huber_delta_m");
    if (t.contains("min_inlier_ratio")) tp.min_inlier_ratio = get<float>(t["min_inlier_ratio"], "tracking.min_inlier_ratio");
    if (t.contains("depth_noise_weighting"))
      tp.icp.depth_noise_weighting = get<bool>(t["depth_noise_weighting"], "tracking.depth_noise_weighting");
    if (t.contains("incidence_weighting"))
      tp.icp.incidence_weighting = get<bool>(t["incidence_weighting"], "tracking.incidence_weighting");
    if (t.contains("min_inlier_fraction"))
      tp.min_inlier_fraction = get<float>(t["min_inlier_fraction"], "tracking.min_inlier_fraction");
    if (t.contains("max_rmse_m")) tp.max_rmse_m = get<float>(t["max_rmse_m"], "tracking.max_rmse_m");
    if (t.contains("max_seen_through_ratio"))
      tp.max_seen_through_ratio = get<float>(t["max_seen_through_ratio"], "tracking.max_seen_through_ratio");
    if (t.contains("max_condition")) tp.max_condition = get<double>(t["max_condition"], "tracking.max_condition");
    if (t.contains("max_translation_m")) tp.max_translation_m = get<float>(t["max_translation_m"], "tracking.max_translation_m");
    if (t.contains("max_rotation_deg")) tp.max_rotation_deg = get<float>(t["max_rotation_deg"], "tracking.max_rotation_deg");
    if (t.contains("constant_velocity"))
      tp.constant_velocity = get<bool>(t["constant_velocity"], "tracking.constant_velocity");
    if (t.contains("max_depth_m")) tp.max_depth_m = get<float>(t["max_depth_m"], "tracking.max_depth_m");
    if (t.contains("model_depth_noise_weighting"))
      tp.model_depth_noise_weighting = get<bool>(t["model_depth_noise_weighting"], "tracking.model_depth_noise_weighting");
    if (t.contains("robust_loss")) {
      // One name for every level, or [fine, middle, coarse] as for iterations.
      const json& rl = t["robust_loss"];
      auto parse = [](const json& v) {
        const std::string r = get<std::string>(v, "tracking.robust_loss");
        if (r == "none") return fusion::RobustLoss::None;
        if (r == "huber") return fusion::RobustLoss::Huber;
        if (r == "tukey") return fusion::RobustLoss::Tukey;
        throw ConfigError("tracking.robust_loss: expected none, huber or tukey, got '" + r + "'");
      };
      if (rl.is_array()) {
        if (rl.size() != 3) throw ConfigError("tracking.robust_loss: expected a name or [fine, middle, coarse]");
        for (int i = 0; i < 3; ++i) tp.robust_loss[i] = parse(rl[i]);
      } else {
        tp.robust_loss.fill(parse(rl));
      }
    }
    if (t.contains("robust_min_sigma_m"))
      tp.robust_min_sigma_m = get<float>(t["robust_min_sigma_m"], "tracking.robust_min_sigma_m");
    if (t.contains("robust_noise_floor"))
      tp.robust_noise_floor = get<bool>(t["robust_noise_floor"], "tracking.robust_noise_floor");
    if (t.contains("photometric_weight"))
      tp.icp.photometric_weight = get<float>(t["photometric_weight"], "tracking.photometric_weight");
    if (t.contains("degenerate_fallback"))
      tp.degenerate_fallback = get<bool>(t["degenerate_fallback"], "tracking.degenerate_fallback");
    if (t.contains("relocalise_widening"))
      tp.relocalise_widening = get<float>(t["relocalise_widening"], "tracking.relocalise_widening");
    if (t.contains("recovery")) {
      const std::string r = get<std::string>(t["recovery"], "tracking.recovery");
      if (r == "keep-last-good") f.recovery = fusion::RecoveryPolicy::KeepLastGood;
      else if (r == "reset") f.recovery = fusion::RecoveryPolicy::Reset;
      else throw ConfigError("tracking.recovery: expected keep-last-good or reset, got '" + r + "'");
    }
    if (t.contains("reset_after_lost")) f.reset_after_lost = get<int>(t["reset_after_lost"], "tracking.reset_after_lost");
  }
}

ServerConfig load_config_file(const std::string& path, const ServerConfig& base) {
  std::ifstream f(path);
  if (!f) throw ConfigError(path + ": cannot open configuration file");
  json j;
  try {
    f >> j;
  } catch (const json::parse_error& e) {
    throw ConfigError(path + ": not valid JSON (" + e.what() + ")");
  }
  ServerConfig c = base;
  try {
    apply_json(c, j);
  } catch (const ConfigError& e) {
    throw ConfigError(path + ": " + e.what());
  }
  return c;
}

void validate(const ServerConfig& c) {
  const auto& f = c.fusion;
  const auto& v = f.volume;
  auto require = [](bool ok, const std::string& what) {
    if (!ok) throw ConfigError(what);
  };
  require(c.frames >= 0, "frames: must be >= 0");
  require(c.initial_pose == "identity" || c.initial_pose == "groundtruth",
          "initial_pose: expected identity or groundtruth, got '" + c.initial_pose + "'");
  if (c.source_options.depth_units_per_metre)
    require(*c.source_options.depth_units_per_metre > 0, "depth_units_per_metre: must be > 0");
  if (c.source_options.intrinsics) {
    const auto& k = *c.source_options.intrinsics;
    require(k.fx > 0 && k.fy > 0 && std::isfinite(k.cx) && std::isfinite(k.cy), "intrinsics: fx, fy must be > 0");
    require(k.width > 0 && k.height > 0 && k.width % 4 == 0 && k.height % 4 == 0,
            "intrinsics: width and height must be positive multiples of 4");
  }
  require(c.source_options.synthetic_frames >= 0, "synthetic.frames: must be >= 0");
  require(v.dims.x >= 8 && v.dims.y >= 8 && v.dims.z >= 8, "volume.dims: at least 8 voxels per axis");
  require(double(v.dims.x) * v.dims.y * v.dims.z <= 2.0e9, "volume.dims: at most 2e9 voxels");
  require(v.voxel_size_m > 0 && std::isfinite(v.voxel_size_m), "volume.voxel_size_m: must be > 0");
  require(v.integration.truncation_m >= v.voxel_size_m, "volume.truncation_m: must be at least one voxel");
  require(v.integration.max_weight >= 1 && v.integration.max_weight <= 65535, "volume.max_weight: 1 to 65535");
  require(!v.integration.depth_noise_weighting || v.integration.max_weight <= 65535 / fusion::kNoiseWeightUnit,
          "volume.max_weight: at most 255 with volume.depth_noise_weighting (weights count in 1/256 of an observation)");
  require(v.integration.min_depth_m >= 0 && v.integration.max_depth_m > v.integration.min_depth_m,
          "volume.max_depth_m: must exceed volume.min_depth_m");
  require(v.integration.min_incidence_cos >= 0 && v.integration.min_incidence_cos < 1,
          "volume.min_incidence_cos: 0 to below 1");
  require(v.hash.block_capacity >= 1 && v.hash.block_capacity <= (1 << 22), "volume.block_capacity: 1 to 4194304 blocks");
  require(v.hash.bucket_count >= 1 && v.hash.bucket_count <= (1 << 26) && (v.hash.bucket_count & (v.hash.bucket_count - 1)) == 0,
          "volume.hash_buckets: a power of two, 1 to 67108864");
  require(v.hash.overflow_capacity >= 0 && v.hash.overflow_capacity <= (1 << 24),
          "volume.hash_overflow: 0 to 16777216 entries");
  require(f.bilateral.sigma_space_px > 0, "bilateral.sigma_space_px: must be > 0");
  require(f.bilateral.sigma_depth_m > 0, "bilateral.sigma_depth_m: must be > 0");
  require(f.bilateral.radius_px >= 0 && f.bilateral.radius_px <= 15, "bilateral.radius_px: 0 to 15");
  for (int i = 0; i < 3; ++i) require(f.tracking.iterations[i] >= 0 && f.tracking.iterations[i] <= 100,
                                      "tracking.iterations: each 0 to 100");
  require(f.tracking.iterations[0] + f.tracking.iterations[1] + f.tracking.iterations[2] > 0,
          "tracking.iterations: at least one iteration");
  require(f.tracking.convergence >= 0 && f.tracking.convergence < 1, "tracking.convergence: 0 to below 1");
  require(f.tracking.icp.max_distance_m > 0, "tracking.max_distance_m: must be > 0");
  require(f.tracking.max_depth_m == 0 || f.tracking.max_depth_m > v.integration.min_depth_m,
          "tracking.max_depth_m: 0 (the volume's range) or beyond volume.min_depth_m");
  require(!f.tracking.model_depth_noise_weighting || v.integration.max_weight <= 65535 / fusion::kNoiseWeightUnit,
          "volume.max_weight: at most 255 with tracking.model_depth_noise_weighting (weights count in 1/256 of an "
          "observation)");
  require(f.tracking.icp.max_angle_deg > 0 && f.tracking.icp.max_angle_deg <= 90, "tracking.max_angle_deg: (0, 90]");
  require(f.tracking.icp.huber_delta_m >= 0, "tracking.huber_delta_m: must be >= 0");
  require(f.tracking.max_seen_through_ratio >= 0 && f.tracking.max_seen_through_ratio <= 1,
          "tracking.max_seen_through_ratio: 0 to 1 (1: never lost for it)");
  require(f.tracking.icp.huber_delta_m == 0 || !f.tracking.any_robust_loss(),
          "tracking.huber_delta_m: a fixed Huber threshold and tracking.robust_loss (whose threshold follows the "
          "residuals) cannot both be set");
  require(f.tracking.icp.photometric_weight >= 0 && std::isfinite(f.tracking.icp.photometric_weight),
          "tracking.photometric_weight: must be >= 0");
  require(f.tracking.robust_min_sigma_m > 0 && f.tracking.robust_min_sigma_m < 0.1f,
          "tracking.robust_min_sigma_m: must be in (0, 0.1) metres");
  require(f.tracking.relocalise_widening >= 1 && f.tracking.relocalise_widening <= 10,
          "tracking.relocalise_widening: 1 to 10");
  require(f.reset_after_lost >= 1, "tracking.reset_after_lost: must be >= 1");
}

}  // namespace arsim
