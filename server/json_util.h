#pragma once
// Reading the server configuration's JSON with errors that name the key
// (the scene files and commands read theirs through fields.h).
#include <nlohmann/json.hpp>
#include <set>
#include <string>

#include "config_error.h"
#include "core/math.h"
#include "fields.h"

namespace arsim::json_util {

template <class T>
T get(const nlohmann::json& j, const std::string& key) {
  try {
    return j.get<T>();
  } catch (const nlohmann::json::exception&) {
    throw ConfigError(key, "wrong type (got " + j.dump() + ")");
  }
}

inline Vec3 get_vec3(const nlohmann::json& j, const std::string& key) {
  if (!j.is_array() || j.size() != 3) throw ConfigError(key, "expected [x, y, z]");
  return Vec3{get<float>(j[0], key), get<float>(j[1], key), get<float>(j[2], key)};
}

// Throws naming the first key of j (an object) that is not in `known`: the
// rules of fields.h, for JSON that only a file gives.
inline void check_keys(const nlohmann::json& j, const std::string& where, const std::set<std::string>& known) {
  arsim::check_keys(*json_fields(j, where), where, known);
}

}  // namespace arsim::json_util
