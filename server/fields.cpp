#include "fields.h"

#include <google/protobuf/descriptor.h>
#include <google/protobuf/message.h>

#include <cmath>

#include "config_error.h"

namespace arsim {
namespace {

using nlohmann::json;
namespace pb = google::protobuf;

std::string path(const std::string& where, const std::string& key) { return where.empty() ? key : where + "." + key; }

class JsonFields : public Fields {
 public:
  explicit JsonFields(const json& j) : j_(j) {}

  std::vector<std::string> keys() const override {
    std::vector<std::string> out;
    for (auto it = j_.begin(); it != j_.end(); ++it) out.push_back(it.key());
    return out;
  }
  bool has(const std::string& key) const override { return j_.contains(key); }
  double number(const std::string& key, const std::string& where) const override {
    return get<double>(j_.at(key), path(where, key));
  }
  int integer(const std::string& key, const std::string& where) const override {
    return get<int>(j_.at(key), path(where, key));
  }
  bool flag(const std::string& key, const std::string& where) const override {
    return get<bool>(j_.at(key), path(where, key));
  }
  std::string text(const std::string& key, const std::string& where) const override {
    return get<std::string>(j_.at(key), path(where, key));
  }
  bool is_text(const std::string& key) const override { return j_.contains(key) && j_.at(key).is_string(); }
  std::vector<double> numbers(const std::string& key, const std::string& where) const override {
    const json& a = j_.at(key);
    if (!a.is_array()) throw ConfigError(path(where, key), "wrong type (got " + a.dump() + ", expected an array)");
    std::vector<double> out;
    for (const json& v : a) out.push_back(get<double>(v, path(where, key)));
    return out;
  }
  std::vector<std::array<int, 2>> index_pairs(const std::string& key, const std::string& where) const override {
    const json& a = j_.at(key);
    const std::string field = path(where, key);
    if (!a.is_array()) throw ConfigError(field, "expected [[i, j], ...] grid positions");
    std::vector<std::array<int, 2>> out;
    for (const json& q : a) {
      if (!q.is_array() || q.size() != 2) throw ConfigError(field, "expected [[i, j], ...] grid positions");
      out.push_back({get<int>(q[0], field), get<int>(q[1], field)});
    }
    return out;
  }
  std::unique_ptr<Fields> record(const std::string& key, const std::string& where) const override {
    return json_fields(j_.at(key), path(where, key));
  }

 private:
  template <class T>
  static T get(const json& v, const std::string& field) {
    // A float where an integer is wanted is refused, not cut short.
    if constexpr (std::is_same_v<T, int>)
      if (v.is_number_float() && std::trunc(v.get<double>()) != v.get<double>())
        throw ConfigError(field, "wrong type (got " + v.dump() + ", expected an integer)");
    try {
      return v.get<T>();
    } catch (const json::exception&) {
      throw ConfigError(field, "wrong type (got " + v.dump() + ")");
    }
  }

  const json& j_;
};

class MessageFields : public Fields {
 public:
  MessageFields(const pb::Message& m, std::set<std::string> ignored)
      : m_(m), reflection_(*m.GetReflection()), ignored_(std::move(ignored)) {}

  std::vector<std::string> keys() const override {
    std::vector<const pb::FieldDescriptor*> set;
    reflection_.ListFields(m_, &set);
    std::vector<std::string> out;
    for (const auto* f : set)
      if (!ignored_.count(f->name())) out.push_back(f->name());
    return out;
  }
  bool has(const std::string& key) const override {
    const pb::FieldDescriptor* f = find(key);
    if (!f || ignored_.count(key)) return false;
    return f->is_repeated() ? reflection_.FieldSize(m_, f) > 0 : reflection_.HasField(m_, f);
  }
  double number(const std::string& key, const std::string& where) const override {
    const pb::FieldDescriptor* f = field(key, where);
    switch (f->cpp_type()) {
      case pb::FieldDescriptor::CPPTYPE_FLOAT:
        return reflection_.GetFloat(m_, f);
      case pb::FieldDescriptor::CPPTYPE_DOUBLE:
        return reflection_.GetDouble(m_, f);
      case pb::FieldDescriptor::CPPTYPE_INT32:
        return reflection_.GetInt32(m_, f);
      case pb::FieldDescriptor::CPPTYPE_UINT32:
        return reflection_.GetUInt32(m_, f);
      default:
        throw ConfigError(path(where, key), "not a number");
    }
  }
  int integer(const std::string& key, const std::string& where) const override {
    const double v = number(key, where);
    if (std::trunc(v) != v || !(std::fabs(v) < 2147483647.0))
      throw ConfigError(path(where, key), "wrong type (got " + std::to_string(v) + ", expected an integer)");
    return int(v);
  }
  bool flag(const std::string& key, const std::string& where) const override {
    const pb::FieldDescriptor* f = field(key, where);
    if (f->cpp_type() != pb::FieldDescriptor::CPPTYPE_BOOL) throw ConfigError(path(where, key), "not a flag");
    return reflection_.GetBool(m_, f);
  }
  std::string text(const std::string& key, const std::string& where) const override {
    const pb::FieldDescriptor* f = field(key, where);
    if (f->cpp_type() != pb::FieldDescriptor::CPPTYPE_STRING) throw ConfigError(path(where, key), "not text");
    return reflection_.GetString(m_, f);
  }
  bool is_text(const std::string& key) const override {
    const pb::FieldDescriptor* f = find(key);
    return f && f->cpp_type() == pb::FieldDescriptor::CPPTYPE_STRING;
  }
  std::vector<double> numbers(const std::string& key, const std::string& where) const override {
    const pb::FieldDescriptor* f = field(key, where);
    if (!f->is_repeated()) throw ConfigError(path(where, key), "not a list");
    std::vector<double> out;
    for (int i = 0; i < reflection_.FieldSize(m_, f); ++i) {
      switch (f->cpp_type()) {
        case pb::FieldDescriptor::CPPTYPE_FLOAT:
          out.push_back(reflection_.GetRepeatedFloat(m_, f, i));
          break;
        case pb::FieldDescriptor::CPPTYPE_INT32:
          out.push_back(reflection_.GetRepeatedInt32(m_, f, i));
          break;
        case pb::FieldDescriptor::CPPTYPE_UINT32:
          out.push_back(reflection_.GetRepeatedUInt32(m_, f, i));
          break;
        default:
          throw ConfigError(path(where, key), "not a list of numbers");
      }
    }
    return out;
  }
  std::vector<std::array<int, 2>> index_pairs(const std::string& key, const std::string& where) const override {
    const std::vector<double> flat = numbers(key, where);
    if (flat.size() % 2) throw ConfigError(path(where, key), "expected i j pairs (an even count)");
    std::vector<std::array<int, 2>> out;
    for (std::size_t k = 0; k < flat.size(); k += 2) out.push_back({int(flat[k]), int(flat[k + 1])});
    return out;
  }
  std::unique_ptr<Fields> record(const std::string& key, const std::string& where) const override {
    const pb::FieldDescriptor* f = field(key, where);
    if (f->cpp_type() != pb::FieldDescriptor::CPPTYPE_MESSAGE || f->is_repeated())
      throw ConfigError(path(where, key), "not a record");
    return message_fields(reflection_.GetMessage(m_, f));
  }

 private:
  const pb::FieldDescriptor* find(const std::string& key) const { return m_.GetDescriptor()->FindFieldByName(key); }
  const pb::FieldDescriptor* field(const std::string& key, const std::string& where) const {
    const pb::FieldDescriptor* f = find(key);
    if (!f) throw ConfigError(path(where, key), "no such field in " + m_.GetDescriptor()->full_name());
    return f;
  }

  const pb::Message& m_;
  const pb::Reflection& reflection_;
  std::set<std::string> ignored_;
};

}  // namespace

std::unique_ptr<Fields> json_fields(const json& object, const std::string& where) {
  if (!object.is_object()) throw ConfigError(where.empty() ? "configuration" : where, "expected an object");
  return std::make_unique<JsonFields>(object);
}

std::unique_ptr<Fields> message_fields(const pb::Message& message, std::set<std::string> ignored) {
  return std::make_unique<MessageFields>(message, std::move(ignored));
}

void check_keys(const Fields& fields, const std::string& where, const std::set<std::string>& known) {
  for (const std::string& key : fields.keys())
    if (!known.count(key)) throw ConfigError(path(where, key), "unknown key");
}

}  // namespace arsim
