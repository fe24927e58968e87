#pragma once
// `--set PATH=VALUE`: edits scene JSON before validation, so overrides are checked exactly
// like the file itself.
#include <nlohmann/json.hpp>

#include <string>

namespace taut {

/// Applies one `PATH=VALUE` override (PATH dot-separated, numbers index arrays; VALUE read as
/// JSON, else as a string). Throws InputError naming `--set PATH`.
void apply_override(nlohmann::json& scene, const std::string& assignment);

}  // namespace taut
