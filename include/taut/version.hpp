#pragma once
namespace taut {
/// Library version, "major.minor.patch".
inline constexpr const char* version() { return TAUT_VERSION; }
}  // namespace taut
