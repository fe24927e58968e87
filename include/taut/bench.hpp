#pragma once
// The fixed benchmark suite behind `taut bench`: per case, milliseconds per step (median over
// steps), projections per second and the state after settling; plus this machine's memory
// bandwidth (STREAM triad) and arithmetic peak, and the bounds they put on XPBD projections.
#include <optional>
#include <string>
#include <vector>

namespace taut {

struct BenchCase {
  std::string name;        // e.g. "bench_cloth N=100"
  std::string scene;       // built-in scene
  std::vector<std::string> overrides;
  int frames = 60;         // steps simulated; the first `warmup` are not timed
  int warmup = 5;
};

/// Another engine timed on the same problem in the same run (`taut bench --peer`).
struct PeerTiming {
  std::string engine;              // e.g. "bullet 3.24 soft body"
  std::size_t particles = 0, constraints = 0;
  int iterations = 0;
  double ms_per_step = 0, ms_per_step_min = 0, ms_per_step_max = 0;
  double mean_edge_strain = 0;
};

struct BenchResult {
  BenchCase bench;
  std::size_t particles = 0, constraints = 0;
  int iterations = 0, substeps = 0, threads = 0;
  double ms_per_step = 0;          // median over timed steps
  double ms_per_step_min = 0, ms_per_step_max = 0;
  double projections_per_s = 0;    // constraints x iterations x substeps / step time
  double mean_edge_strain = 0;     // after the last frame
  double max_violation = 0;
  std::optional<PeerTiming> peer;  // set by the CLI for --peer
};

struct MachineBounds {
  double triad_gb_per_s = 0;       // STREAM triad a = b + s c, best of repeats (24 bytes/element)
  double peak_gflops = 0;          // independent FMA chains on SIMD registers, one core
  static constexpr double xpbd_distance_bytes = 88;  // 2 positions + 2 inverse masses read and
                                                     // written, rest, compliance, lambda, indices
  static constexpr double xpbd_distance_flops = 33;
  double bandwidth_bound_per_s() const { return triad_gb_per_s * 1e9 / xpbd_distance_bytes; }
  double arithmetic_bound_per_s() const { return peak_gflops * 1e9 / xpbd_distance_flops; }
};

/// The default suite: bench_cloth at N = 64, 100, 256, 1024 and a 1000-segment rope.
std::vector<BenchCase> default_bench_suite();

BenchResult run_bench_case(const BenchCase& bench, int threads);

MachineBounds measure_machine_bounds();

/// The suite's results as JSON text.
std::string bench_json(const std::vector<BenchResult>& results, const MachineBounds& bounds,
                       const std::string& machine);

}  // namespace taut
