#pragma once
// The one error a bad configuration, scene file or command gives: the field
// it is about ("volume.voxel_size_m", "objects[2].half_extents") and what is
// wrong with it; what() is "field: message".
#include <stdexcept>
#include <string>

namespace arsim {

class ConfigError : public std::runtime_error {
 public:
  ConfigError(const std::string& field, const std::string& message)
      : std::runtime_error(field.empty() ? message : field + ": " + message), field_(field), message_(message) {}
  // A message already in the "field: message" form (the solver's checks
  // give theirs so), or one that names no single field.
  explicit ConfigError(const std::string& what) : std::runtime_error(what), message_(what) {
    const auto colon = what.find(": ");
    if (colon != std::string::npos && colon > 0 && what.find(' ') > colon) {
      field_ = what.substr(0, colon);
      message_ = what.substr(colon + 2);
    }
  }
  const std::string& field() const { return field_; }
  const std::string& message() const { return message_; }
  // The same error found in a file: what() names the file first.
  ConfigError in_file(const std::string& path) const {
    ConfigError e(*this);
    static_cast<std::runtime_error&>(e) = std::runtime_error(path + ": " + what());
    return e;
  }

 private:
  std::string field_, message_;
};

}  // namespace arsim
