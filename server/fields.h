#pragma once
// A record of named values as the scene rules read it (scene_file.h): an
// entry of a scene file (JSON) or a command a client sent (a protobuf
// message), each through its own front end. The rules are written once, so
// a file and a command refuse the same things with the same field paths.
// Paths in errors are the caller's (`where`) joined with the key.
#include <array>
#include <memory>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <vector>

namespace google::protobuf {
class Message;
}

namespace arsim {

class Fields {
 public:
  virtual ~Fields() = default;
  // The keys given (in a file) or set (on a message).
  virtual std::vector<std::string> keys() const = 0;
  virtual bool has(const std::string& key) const = 0;
  // Each throws ConfigError naming where.key where the value is not of its kind.
  virtual double number(const std::string& key, const std::string& where) const = 0;
  virtual int integer(const std::string& key, const std::string& where) const = 0;
  virtual bool flag(const std::string& key, const std::string& where) const = 0;
  virtual std::string text(const std::string& key, const std::string& where) const = 0;
  virtual bool is_text(const std::string& key) const = 0;
  virtual std::vector<double> numbers(const std::string& key, const std::string& where) const = 0;
  // Grid positions [[i, j], ...] (a file) or i j pairs in a flat list (a message).
  virtual std::vector<std::array<int, 2>> index_pairs(const std::string& key, const std::string& where) const = 0;
  virtual std::unique_ptr<Fields> record(const std::string& key, const std::string& where) const = 0;
};

// A JSON object; where names it in the error if it is not one.
std::unique_ptr<Fields> json_fields(const nlohmann::json& object, const std::string& where);
// A protobuf message's set fields, by their names; `ignored` are left out
// (what the command, not the rules, reads).
std::unique_ptr<Fields> message_fields(const google::protobuf::Message& message, std::set<std::string> ignored = {});

// Throws naming the first key that is not in `known` ("where.key: unknown key").
void check_keys(const Fields& fields, const std::string& where, const std::set<std::string>& known);

}  // namespace arsim
