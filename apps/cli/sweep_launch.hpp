// `taut sweep`: the command line hands the sweep to the Python module (python3 -m taut sweep: taut/_sweep.py), which runs it on
// Dask distributed (docs/python.md "Sweeps"). The arguments are parsed by CLI11 in main.cpp first.
#pragma once

#include <optional>
#include <string>
#include <vector>

namespace taut_cli {

struct SweepArgs {
  std::string scene;
  std::vector<std::string> params;
  bool zip = false;
  std::optional<int> frames, workers, threads, retries;
  std::optional<std::string> scheduler, format;
  std::string out;
  bool quiet = false;
};

/// Execs /usr/bin/python3 -m taut sweep ... with the module's folder on PYTHONPATH; returns only when
/// that cannot happen (the module or the interpreter missing), after one error line: exit 2.
int exec_sweep(const SweepArgs& args);

}  // namespace taut_cli
