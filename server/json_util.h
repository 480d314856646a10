#pragma once
// Reading JSON configuration with errors that name the key: shared by the
// server configuration and the scene files.
#include <nlohmann/json.hpp>
#include <set>
#include <string>

#include "config_error.h"
#include "core/math.h"

namespace arsim::json_util {

template <class T>
T get(const nlohmann::json& j, const std::string& key) {
  try {
    return j.get<T>();
  } catch (const nlohmann::json::exception&) {
    throw ConfigError(key + ": wrong type (got " + j.dump() + ")");
  }
}

inline Vec3 get_vec3(const nlohmann::json& j, const std::string& key) {
  if (!j.is_array() || j.size() != 3) throw ConfigError(key + ": expected [x, y, z]");
  return Vec3{get<float>(j[0], key), get<float>(j[1], key), get<float>(j[2], key)};
}

// out = j[key] if j has it (where.key names it in errors); else out is kept.
template <class T>
void read_field(const nlohmann::json& j, const char* key, const std::string& where, T& out) {
  if (j.contains(key)) out = get<T>(j[key], where + "." + key);
}
inline void read_field(const nlohmann::json& j, const char* key, const std::string& where, Vec3& out) {
  if (j.contains(key)) out = get_vec3(j[key], where + "." + key);
}

// Throws naming the first key of j (an object) that is not in `known`.
inline void check_keys(const nlohmann::json& j, const std::string& where, const std::set<std::string>& known) {
  if (!j.is_object()) throw ConfigError((where.empty() ? std::string("configuration") : where) + ": expected an object");
  for (auto it = j.begin(); it != j.end(); ++it)
    if (!known.count(it.key())) throw ConfigError((where.empty() ? "" : where + ".") + it.key() + ": unknown key");
}

}  // namespace arsim::json_util
