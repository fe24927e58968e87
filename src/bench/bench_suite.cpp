#include <taut/bench.hpp>
#include <taut/io.hpp>
#include <taut/taut.hpp>

#include "elements/lane_math.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <omp.h>

namespace taut {

std::vector<BenchCase> default_bench_suite() {
  std::vector<BenchCase> suite;
  for (int n : {64, 100, 256, 1024}) {
    BenchCase c;
    c.name = "bench_cloth N=" + std::to_string(n);
    c.scene = "bench_cloth";
    c.overrides = {"objects.0.resolution=[" + std::to_string(n) + "," + std::to_string(n) + "]"};
    c.frames = n >= 1024 ? 12 : n >= 256 ? 40 : 120;
    c.warmup = n >= 1024 ? 2 : 5;
    suite.push_back(c);
  }
  BenchCase rope;
  rope.name = "rope 1000 segments";
  rope.scene = "rope";
  // Long chains need substeps (Macklin et al. 2019): 10 substeps x 2 iterations.
  rope.overrides = {"objects.0.segments=1000", "solver.iterations=2", "solver.substeps=10",
                    "solver.scheme=\"colored-gauss-seidel\""};
  rope.frames = 120;
  suite.push_back(rope);
  BenchCase beam;
  beam.name = "tet beam (corotated)";
  beam.scene = "beam";
  beam.frames = 60;
  suite.push_back(beam);
  BenchCase jelly;
  jelly.name = "tet jelly dropped (NH)";
  jelly.scene = "jelly";
  jelly.frames = 60;
  suite.push_back(jelly);
  return suite;
}

BenchResult run_bench_case(const BenchCase& bench, int threads) {
  const SceneDesc scene = load_scene(bench.scene, bench.overrides);
  const Model model = build_model(scene, &tetrahedralize);
  auto solver = make_solver(scene.solver, model);
  State state = initial_state(model);
  const StepOptions options = step_options(scene, threads);
  std::vector<double> ms;
  StepReport report;
  for (int f = 1; f <= bench.frames; ++f) {
    const auto t0 = std::chrono::steady_clock::now();
    report = solver->step(model, state, options);
    const auto t1 = std::chrono::steady_clock::now();
    state.frame = f;
    if (f > bench.warmup) ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
  }
  solver->residuals(model, state, report);
  const FrameDiagnostics d = compute_diagnostics(model, state, report);
  BenchResult r;
  r.bench = bench;
  r.particles = model.particle_count();
  r.constraints = model.distance.size() + model.bending.size() + model.isometric_bending.size() + model.pins.size() +
                  model.volume.size();
  for (const auto& t : model.tets) r.constraints += t.size();
  r.iterations = options.iterations;
  r.substeps = report.substeps > 0 ? report.substeps : options.substeps;  // the last step's (adaptive: its count)
  r.threads = threads > 0 ? threads : omp_get_max_threads();
  std::sort(ms.begin(), ms.end());
  r.ms_per_step = ms.empty() ? 0 : ms[ms.size() / 2];
  r.ms_per_step_min = ms.empty() ? 0 : ms.front();
  r.ms_per_step_max = ms.empty() ? 0 : ms.back();
  r.projections_per_s = r.ms_per_step > 0 ? double(r.constraints) * r.iterations * r.substeps / (r.ms_per_step / 1000) : 0;
  r.mean_edge_strain = d.mean_edge_strain;
  r.max_violation = d.max_violation;
  return r;
}

namespace {

double stream_triad_gb_per_s() {
  const std::size_t n = std::size_t(1) << 24;  // 3 x 128 MiB: far past any cache
  std::vector<double> a(n, 0.0), b(n, 1.0), c(n, 2.0);
  const double scalar = 3.0;
  double best = 1e30;
  for (int rep = 0; rep < 5; ++rep) {
    const auto t0 = std::chrono::steady_clock::now();
    double* __restrict pa = a.data();
    const double* __restrict pb = b.data();
    const double* __restrict pc = c.data();
    for (std::size_t i = 0; i < n; ++i) pa[i] = pb[i] + scalar * pc[i];
    const auto t1 = std::chrono::steady_clock::now();
    best = std::min(best, std::chrono::duration<double>(t1 - t0).count());
  }
  volatile double sink = a[n / 2];
  (void)sink;
  return 24.0 * double(n) / best / 1e9;
}

double peak_gflops() {
  using L = elements::RealLanes;
  constexpr int chains = 8;
  L acc[chains];
  for (int k = 0; k < chains; ++k) acc[k] = L(1.0 + 1e-9 * k);
  const L mul(1.0000001), add(1e-9);
  const long rounds = 20'000'000;
  const auto t0 = std::chrono::steady_clock::now();
  for (long r = 0; r < rounds; ++r)
    for (int k = 0; k < chains; ++k) acc[k] = acc[k] * mul + add;
  const auto t1 = std::chrono::steady_clock::now();
  double sink = 0;
  for (int k = 0; k < chains; ++k) sink += acc[k][0];
  volatile double keep = sink;
  (void)keep;
  const double flops = 2.0 * double(rounds) * chains * double(L::size());
  return flops / std::chrono::duration<double>(t1 - t0).count() / 1e9;
}

}  // namespace

MachineBounds measure_machine_bounds() {
  MachineBounds m;
  m.triad_gb_per_s = stream_triad_gb_per_s();
  m.peak_gflops = peak_gflops();
  return m;
}

std::string bench_json(const std::vector<BenchResult>& results, const MachineBounds& bounds, const std::string& machine) {
  using nlohmann::json;
  json cases = json::array();
  for (const auto& r : results) {
    cases.push_back({{"name", r.bench.name},
                     {"scene", r.bench.scene},
                     {"overrides", r.bench.overrides},
                     {"particles", r.particles},
                     {"constraints", r.constraints},
                     {"iterations", r.iterations},
                     {"substeps", r.substeps},
                     {"threads", r.threads},
                     {"frames", r.bench.frames},
                     {"ms_per_step_median", r.ms_per_step},
                     {"ms_per_step_min", r.ms_per_step_min},
                     {"ms_per_step_max", r.ms_per_step_max},
                     {"projections_per_s", r.projections_per_s},
                     {"mean_edge_strain", r.mean_edge_strain},
                     {"max_violation", r.max_violation}});
    if (r.peer)
      cases.back()["peer"] = {{"engine", r.peer->engine},
                              {"particles", r.peer->particles},
                              {"constraints", r.peer->constraints},
                              {"iterations", r.peer->iterations},
                              {"ms_per_step_median", r.peer->ms_per_step},
                              {"ms_per_step_min", r.peer->ms_per_step_min},
                              {"ms_per_step_max", r.peer->ms_per_step_max},
                              {"mean_edge_strain", r.peer->mean_edge_strain},
                              {"peer_over_taut_ms", r.ms_per_step > 0 ? r.peer->ms_per_step / r.ms_per_step : 0.0}};
  }
  json j = {{"machine", machine},
            {"version", version()},
            {"triad_gb_per_s", bounds.triad_gb_per_s},
            {"peak_gflops_one_core", bounds.peak_gflops},
            {"xpbd_distance_bandwidth_bound_per_s", bounds.bandwidth_bound_per_s()},
            {"xpbd_distance_arithmetic_bound_per_s", bounds.arithmetic_bound_per_s()},
            {"cases", cases}};
  return j.dump(2) + "\n";
}

}  // namespace taut
