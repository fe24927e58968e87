#include "sweep_launch.hpp"

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <iostream>

#include <unistd.h>

namespace taut_cli {

namespace {

// The folder that holds the package taut/ (with _sweep.py) for this executable: build/python beside
// build/taut in a build tree, <prefix>/TAUT_PYTHON_SITE beside <prefix>/bin/taut once installed.
std::string module_dir() {
#ifdef TAUT_PYTHON_SITE
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (ec) return "";
  const fs::path dir = exe.parent_path();
  for (const fs::path& candidate : {dir / "python", dir.parent_path() / TAUT_PYTHON_SITE})
    if (fs::exists(candidate / "taut" / "_sweep.py", ec)) return candidate.string();
#endif
  return "";
}

}  // namespace

int exec_sweep(const SweepArgs& a) {
#ifndef TAUT_PYTHON_EXE
  std::cerr << "taut: error: taut sweep: this taut was built without the Python module taut (pybind11-dev, "
               "python3-dev, python3-numpy; scripts/install-deps.sh installs them)\n";
  return 2;
#else
  const std::string dir = module_dir();
  if (dir.empty()) {
    std::cerr << "taut: error: taut sweep: the Python module taut is not beside this executable (build/python or "
                 "the install prefix's " TAUT_PYTHON_SITE "); build it or make install\n";
    return 2;
  }
  const char* python = TAUT_PYTHON_EXE;
  if (access(python, X_OK) != 0) {
    std::cerr << "taut: error: taut sweep: " << python << ": " << std::strerror(errno)
              << " (taut sweep runs the Python module taut with it)\n";
    return 2;
  }
  const char* old = std::getenv("PYTHONPATH");
  const std::string path = dir + (old && *old ? std::string(":") + old : std::string());
  setenv("PYTHONPATH", path.c_str(), 1);

  std::vector<std::string> args = {python, "-m", "taut", "sweep", a.scene, "--out", a.out};
  for (const auto& p : a.params) args.insert(args.end(), {"--param", p});
  if (a.zip) args.push_back("--zip");
  if (a.frames) args.insert(args.end(), {"--frames", std::to_string(*a.frames)});
  if (a.scheduler) args.insert(args.end(), {"--scheduler", *a.scheduler});
  if (a.workers) args.insert(args.end(), {"--workers", std::to_string(*a.workers)});
  if (a.threads) args.insert(args.end(), {"--threads", std::to_string(*a.threads)});
  if (a.retries) args.insert(args.end(), {"--retries", std::to_string(*a.retries)});
  if (a.format) args.insert(args.end(), {"--format", *a.format});
  if (a.quiet) args.push_back("--quiet");
  std::vector<char*> argv;
  for (auto& s : args) argv.push_back(s.data());
  argv.push_back(nullptr);
  execv(python, argv.data());
  std::cerr << "taut: error: taut sweep: cannot run " << python << ": " << std::strerror(errno) << "\n";
  return 2;
#endif
}

}  // namespace taut_cli
