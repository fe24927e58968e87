#include "scene/json_override.hpp"

#include <taut/error.hpp>

#include <charconv>

namespace taut {

namespace {

bool parse_index(const std::string& s, std::size_t& out) {
  if (s.empty()) return false;
  auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), out);
  return ec == std::errc() && p == s.data() + s.size();
}

}  // namespace

void apply_override(nlohmann::json& scene, const std::string& assignment) {
  const auto eq = assignment.find('=');
  if (eq == std::string::npos || eq == 0)
    throw InputError("--set " + assignment, "expected PATH=VALUE");
  const std::string path = assignment.substr(0, eq);
  const std::string text = assignment.substr(eq + 1);
  const std::string where = "--set " + path;

  nlohmann::json value = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (value.is_discarded()) value = text;  // not JSON: a string

  nlohmann::json* node = &scene;
  std::size_t begin = 0;
  while (true) {
    const auto dot = path.find('.', begin);
    const std::string key = path.substr(begin, dot == std::string::npos ? std::string::npos : dot - begin);
    if (key.empty()) throw InputError(where, "empty path component");
    std::size_t index = 0;
    nlohmann::json* child = nullptr;
    if (node->is_array()) {
      if (!parse_index(key, index))
        throw InputError(where, "'" + key + "' is not an array index");
      if (index >= node->size())
        throw InputError(where, "index " + key + " is out of range (size " +
                                    std::to_string(node->size()) + ")");
      child = &(*node)[index];
    } else if (node->is_object() || node->is_null()) {
      child = &(*node)[key];
    } else {
      throw InputError(where, "'" + key + "' is inside a value that is not an object or array");
    }
    if (dot == std::string::npos) {
      *child = value;
      return;
    }
    node = child;
    begin = dot + 1;
  }
}

}  // namespace taut
