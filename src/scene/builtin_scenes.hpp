#pragma once
// Built-in scenes: the text of scenes/*.json compiled into the library.
#include <string>
#include <vector>

namespace taut {

struct BuiltinScene {
  const char* name;
  const char* json;
};

const std::vector<BuiltinScene>& builtin_scenes();

}  // namespace taut
