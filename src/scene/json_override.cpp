#include "scene/json_override.hpp"

#include <taut/error.hpp>

#include <charconv>
#include <cstdio>

namespace taut {

namespace {

bool parse_index(const std::string& s, std::size_t& out) {
  if (s.empty()) return false;
  auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), out);
  return ec == std::errc() && p == s.data() + s.size();
}

// Offset of the first byte that is not part of well-formed UTF-8 (RFC 3629: no overlong
// forms, no surrogates, nothing above U+10FFFF), or npos. JSON text is UTF-8, and nlohmann's
// dump() throws type_error 316 on anything else, so a string that is not must be refused here.
std::size_t invalid_utf8_at(const std::string& s) {
  std::size_t i = 0;
  while (i < s.size()) {
    const auto c = static_cast<unsigned char>(s[i]);
    std::size_t n = 0;
    unsigned lo = 0x80, hi = 0xBF;  // the range of the second byte
    if (c < 0x80) { ++i; continue; }
    if (c >= 0xC2 && c <= 0xDF) n = 1;
    else if (c == 0xE0) { n = 2; lo = 0xA0; }
    else if (c == 0xED) { n = 2; hi = 0x9F; }
    else if (c >= 0xE1 && c <= 0xEF) n = 2;
    else if (c == 0xF0) { n = 3; lo = 0x90; }
    else if (c >= 0xF1 && c <= 0xF3) n = 3;
    else if (c == 0xF4) { n = 3; hi = 0x8F; }
    else return i;
    if (i + n >= s.size()) return i;  // truncated: bytes i+1..i+n must exist
    for (std::size_t k = 1; k <= n; ++k) {
      const auto b = static_cast<unsigned char>(s[i + k]);
      if (b < (k == 1 ? lo : 0x80) || b > (k == 1 ? hi : 0xBF)) return i;
    }
    i += n + 1;
  }
  return std::string::npos;
}

}  // namespace

void apply_override(nlohmann::json& scene, const std::string& assignment) {
  const auto eq = assignment.find('=');
  if (eq == std::string::npos || eq == 0)
    throw InputError("--set " + assignment, "expected PATH=VALUE");
  const std::string path = assignment.substr(0, eq);
  const std::string text = assignment.substr(eq + 1);
  const std::string where = "--set " + path;
  if (const std::size_t bad = invalid_utf8_at(assignment); bad != std::string::npos) {
    char hex[8];
    std::snprintf(hex, sizeof hex, "0x%02X", static_cast<unsigned char>(assignment[bad]));
    throw InputError(bad < eq ? "--set" : where, std::string("not valid UTF-8 (byte ") + hex + " at offset " +
                                                     std::to_string(bad) + "); scene text is UTF-8");
  }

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
