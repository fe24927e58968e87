// Google Benchmark: one solver iteration over an N x N cloth (stretch + dihedral bending) for
// each solver and scheme, in constraint projections per second; and the kernels alone.
#include <taut/taut.hpp>

#include "elements/bending.hpp"
#include "elements/distance.hpp"
#include "solvers/pbd/position_based_solver.hpp"

#include <benchmark/benchmark.h>

namespace {

taut::SceneDesc cloth_scene(int n, const std::string& solver, const std::string& scheme) {
  return taut::load_scene("bench_cloth", {"objects.0.resolution=[" + std::to_string(n) + "," + std::to_string(n) + "]",
                                          "solver.name=\"" + solver + "\"", "solver.scheme=\"" + scheme + "\""});
}

void BM_Iteration(benchmark::State& st, std::string solver, std::string scheme) {
  const int n = int(st.range(0));
  const taut::SceneDesc scene = cloth_scene(n, solver, scheme);
  const taut::Model model = taut::build_model(scene);
  auto base = taut::make_solver(scene.solver, model);
  auto& pbs = dynamic_cast<taut::PositionBasedSolver&>(*base);
  taut::State state = taut::initial_state(model);
  taut::StepOptions options;
  options.dt = scene.dt;
  options.iterations = 1;
  for (int k = 0; k < 10; ++k) pbs.step(model, state, options);  // a deformed, moving state
  const double h = scene.dt;
  for (auto _ : st) {
    pbs.iterate(model, state.position, h, 1);
    benchmark::ClobberMemory();
  }
  const double projections = double(model.distance.size() + model.bending.size());
  st.counters["projections/s"] = benchmark::Counter(projections, benchmark::Counter::kIsIterationInvariantRate);
  st.counters["particles"] = double(model.particle_count());
}

// Kernels alone over a flat array (data in cache): the arithmetic cost of one projection.
void BM_DistanceKernel(benchmark::State& st) {
  const taut::Model model = taut::build_model(cloth_scene(int(st.range(0)), "xpbd", "gauss-seidel"));
  std::vector<taut::Vec3> x = model.rest_position;
  for (std::size_t i = 0; i < x.size(); ++i) x[i][1] += 1e-3 * double(i % 7);
  std::vector<taut::Real> lambda(model.distance.size(), 0);
  const auto& d = model.distance;
  for (auto _ : st) {
    for (std::size_t j = 0; j < d.size(); ++j) {
      const auto a = d.particles[j][0], b = d.particles[j][1];
      taut::Vec3 dxa, dxb;
      lambda[j] += taut::elements::Distance::project(x[a], x[b], model.inverse_mass[a], model.inverse_mass[b],
                                                     d.rest_length[j], 1e-6, lambda[j], dxa, dxb);
      x[a] += dxa;
      x[b] += dxb;
    }
    benchmark::ClobberMemory();
  }
  st.counters["projections/s"] = benchmark::Counter(double(d.size()), benchmark::Counter::kIsIterationInvariantRate);
}

void BM_BendingKernel(benchmark::State& st) {
  const taut::Model model = taut::build_model(cloth_scene(int(st.range(0)), "xpbd", "gauss-seidel"));
  std::vector<taut::Vec3> x = model.rest_position;
  for (std::size_t i = 0; i < x.size(); ++i) x[i][1] += 1e-3 * double(i % 7);
  std::vector<taut::Real> lambda(model.bending.size(), 0);
  const auto& b = model.bending;
  const auto& w = model.inverse_mass;
  for (auto _ : st) {
    for (std::size_t j = 0; j < b.size(); ++j) {
      const auto& p = b.particles[j];
      taut::Vec3 dx[4];
      lambda[j] += taut::elements::Bending::project(x[p[0]], x[p[1]], x[p[2]], x[p[3]], w[p[0]], w[p[1]], w[p[2]],
                                                    w[p[3]], b.rest_angle[j], 1e-3, lambda[j], dx[0], dx[1], dx[2], dx[3]);
      for (int k = 0; k < 4; ++k) x[p[k]] += dx[k];
    }
    benchmark::ClobberMemory();
  }
  st.counters["projections/s"] = benchmark::Counter(double(b.size()), benchmark::Counter::kIsIterationInvariantRate);
}

// One XPBD iteration over the tetrahedra of a 20 x 20 x 20-cell box (40 000 tets), per material
// and scheme, in tetrahedron projections per second.
void BM_TetIteration(benchmark::State& st, std::string material, std::string scheme) {
  const taut::SceneDesc scene = taut::load_scene(
      "jelly", {"objects.0.cells=[20,20,20]", "objects.0.material.model=\"" + material + "\"",
                "solver.scheme=\"" + scheme + "\"", "colliders=[]"});
  const taut::Model model = taut::build_model(scene);
  auto base = taut::make_solver(scene.solver, model);
  auto& pbs = dynamic_cast<taut::PositionBasedSolver&>(*base);
  taut::State state = taut::initial_state(model);
  taut::StepOptions options;
  options.dt = scene.dt;
  options.iterations = 1;
  options.threads = 1;
  for (int k = 0; k < 3; ++k) pbs.step(model, state, options);
  for (auto _ : st) {
    pbs.iterate(model, state.position, scene.dt, 1);
    benchmark::ClobberMemory();
  }
  st.counters["tets/s"] = benchmark::Counter(double(model.tets[0].size()), benchmark::Counter::kIsIterationInvariantRate);
}

}  // namespace

BENCHMARK_CAPTURE(BM_TetIteration, stvk_gauss_seidel, "stvk", "gauss-seidel")->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_TetIteration, neo_hookean_gauss_seidel, "neo-hookean", "gauss-seidel")->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_TetIteration, corotated_gauss_seidel, "corotated", "gauss-seidel")->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_TetIteration, neo_hookean_jacobi, "neo-hookean", "jacobi")->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_TetIteration, neo_hookean_symmetric, "neo-hookean", "symmetric-gauss-seidel")->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Iteration, xpbd_gauss_seidel, "xpbd", "gauss-seidel")->Arg(32)->Arg(128)->Arg(512)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Iteration, xpbd_jacobi, "xpbd", "jacobi")->Arg(32)->Arg(128)->Arg(512)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Iteration, pbd_gauss_seidel, "pbd", "gauss-seidel")->Arg(32)->Arg(128)->Arg(512)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Iteration, pbd_jacobi, "pbd", "jacobi")->Arg(32)->Arg(128)->Arg(512)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_DistanceKernel)->Arg(128)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_BendingKernel)->Arg(128)->Unit(benchmark::kMicrosecond);
BENCHMARK_MAIN();
