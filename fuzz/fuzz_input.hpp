#pragma once
// What the libFuzzer harnesses share (docs/reliability.md, "Fuzzing"): the readers take paths,
// so an input is written to a file in a private temporary directory and the real reader opens
// it; an input that holds several files (scene + --set lines, .node + .ele) is split at a
// marker line. Only InputError is an expected outcome: any other exception escapes and
// libFuzzer reports it (bad input must be exit 2, one line, INTERFACE.md).
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>
#include <unistd.h>
#include <vector>

namespace taut_fuzz {

// A directory of this process's own, removed at exit (libFuzzer's -fork/-jobs run several
// processes at once; each gets its own). The static's destructor removes it: an atexit handler
// registered while the static is being built would run after the static is destroyed.
struct TempDir {
  std::string path = (std::filesystem::temp_directory_path() / "taut_fuzz_XXXXXX").string();
  TempDir() {
    if (!mkdtemp(path.data())) {
      std::perror("taut fuzz: mkdtemp");
      std::abort();
    }
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path, ec);
  }
};

inline const std::string& temp_dir() {
  static const TempDir dir;
  return dir.path;
}

// Writes `text` to temp_dir()/name and returns the path.
inline std::string write_file(const std::string& name, std::string_view text) {
  const std::string path = temp_dir() + "/" + name;
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(text.data(), static_cast<std::streamsize>(text.size()));
  if (!f) {
    std::perror(path.c_str());
    std::abort();
  }
  return path;
}

// Splits `text` at the first line equal to `marker`: (before, after); after is empty when the
// marker is absent.
inline std::pair<std::string_view, std::string_view> split_at_line(std::string_view text, std::string_view marker) {
  std::size_t at = 0;
  while (at <= text.size()) {
    const std::size_t end = text.find('\n', at);
    const std::string_view line = text.substr(at, end == std::string_view::npos ? std::string_view::npos : end - at);
    if (line == marker)
      return {text.substr(0, at), end == std::string_view::npos ? std::string_view{} : text.substr(end + 1)};
    if (end == std::string_view::npos) break;
    at = end + 1;
  }
  return {text, {}};
}

inline std::vector<std::string> lines(std::string_view text) {
  std::vector<std::string> out;
  std::size_t at = 0;
  while (at < text.size()) {
    std::size_t end = text.find('\n', at);
    if (end == std::string_view::npos) end = text.size();
    out.emplace_back(text.substr(at, end - at));
    at = end + 1;
  }
  return out;
}

// A property the reader promises and the input broke: a bug, reported as a crash.
[[noreturn]] inline void violated(const char* what) {
  std::fprintf(stderr, "taut fuzz: property violated: %s\n", what);
  std::abort();
}

}  // namespace taut_fuzz
