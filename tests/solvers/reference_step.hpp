#pragma once
// Newton's step as the reference for the other solvers' tests: a start state in motion, the
// converged Newton step from it, and per-iteration traces of error and G.
#include "test_util.hpp"

#include "solvers/newton/newton_solver.hpp"

#include <cmath>
#include <vector>

namespace taut::test {

// A start state in motion: `frames` Newton frames from rest.
inline State moving_state(const Model& model, const SceneDesc& scene, int frames) {
  SolverDesc newton = scene.solver;
  newton.name = "newton";
  newton.iterations = 50;
  newton.tolerance = 1e-10;
  auto solver = make_solver(newton, model);
  State state = initial_state(model);
  StepOptions options;
  options.dt = scene.dt;
  options.iterations = newton.iterations;
  for (int f = 0; f < frames; ++f) solver->step(model, state, options);
  return state;
}

// Newton's step x* from `start`, converged to round-off.
inline std::vector<Vec3> newton_step(const Model& model, const State& start, Real dt) {
  SolverDesc desc;
  desc.name = "newton";
  desc.iterations = 100;
  desc.tolerance = 1e-15;  // |g| <= 1e-15 |g0|, or until a full step no longer halves |g|
  NewtonSolver newton(desc, model);
  State s = start;
  StepOptions options;
  options.dt = dt;
  options.iterations = desc.iterations;
  newton.step(model, s, options);
  return s.position;
}

inline Real distance(const std::vector<Vec3>& a, const std::vector<Vec3>& b) {
  Real d2 = 0;
  for (std::size_t i = 0; i < a.size(); ++i) d2 += (a[i] - b[i]).squaredNorm();
  return std::sqrt(d2);
}

// One step of a solver with an observer from `start`: per iteration the error
// |x_k - x*| / |x* - y| and G(x_k).
struct Trace {
  std::vector<Real> error, G;
  // First iteration whose error is <= e (-1: never).
  int iterations_to(Real e) const {
    for (std::size_t k = 0; k < error.size(); ++k)
      if (error[k] <= e) return int(k);
    return -1;
  }
};

template <class S>
inline Trace trace_step(S& solver, const Model& model, const State& start, Real dt, int iterations,
                 const std::vector<Vec3>& reference) {
  IncrementalPotential G(model);
  G.set_step(start, dt);
  const Real scale = distance(reference, G.inertial_target());
  Trace t;
  solver.set_observer([&](int, const std::vector<Vec3>& x) {
    t.error.push_back(distance(x, reference) / scale);
    t.G.push_back(G.value(x));
  });
  State s = start;
  StepOptions options;
  options.dt = dt;
  options.iterations = iterations;
  solver.step(model, s, options);
  return t;
}

// The observed linear rate: geometric mean of error ratios over iterations [a, b).
inline Real rate(const Trace& t, int a, int b) { return std::pow(t.error[b] / t.error[a], 1.0 / (b - a)); }

}  // namespace taut::test
