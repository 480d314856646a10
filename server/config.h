#pragma once
// arsim-server's configuration: every parameter, its JSON form (the --config
// file, documented in docs/configuration.md) and its validation.
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>

#include "config_error.h"
#include "fusion/kinfu.h"
#include "source/source.h"

namespace arsim {

struct ServerConfig {
  std::string source = "synthetic:room";
  int frames = 0;  // 0 = until the source ends
  bool loop = false;
  // A recorded source replayed at its recorded pace, captured on its own
  // thread as a live one is (frames the pipeline is too busy for are dropped).
  bool realtime = false;
  std::string initial_pose = "identity";  // or "groundtruth"
  source::SourceOptions source_options;
  fusion::KinfuConfig fusion;
};

nlohmann::json to_json(const ServerConfig& c);
// Applies the keys present in j over c; unknown keys and bad values throw
// ConfigError naming the key (e.g. "volume.voxel_size_m: must be > 0").
void apply_json(ServerConfig& c, const nlohmann::json& j);
ServerConfig load_config_file(const std::string& path, const ServerConfig& base = {});
// Checks ranges after all overrides; throws ConfigError naming the field.
void validate(const ServerConfig& c);

}  // namespace arsim
