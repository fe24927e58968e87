// Newton's static solve (solver.static, issue 12): the equilibrium of the loads with no inertia
// term, load stepping, against closed-form mechanics.
#include "solvers/newton/newton_solver.hpp"
#include "test_util.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

using namespace taut;

namespace {

constexpr double kG = 9.81;

struct StaticRun {
  State state;
  StepReport report;
};

// `frames` static frames of a scene, the last frame's report.
StaticRun run_static(const SceneDesc& scene, int frames = 1) {
  const Model model = build_model(scene, &tetrahedralize);
  auto solver = make_solver(scene.solver, model);
  StaticRun r{initial_state(model), {}};
  const StepOptions options = step_options(scene);
  for (int f = 0; f < frames; ++f) r.report = solver->step(model, r.state, options);
  return r;
}

double lowest(const State& s) {
  double y = INFINITY;
  for (const Vec3& x : s.position) y = std::min(y, x.y());
  return y;
}

// A cantilever box beam L x b x b along x, clamped over its x = 0 face, under its own weight.
std::string cantilever_json(int nx, int nyz, double young, const std::string& solver_extra) {
  char json[1024];
  std::snprintf(json, sizeof json, R"({"frames": 1, "gravity": [0, -9.81, 0],
    "solver": {"name": "newton", "static": true, "iterations": 30, "tolerance": 1e-10%s},
    "objects": [{"name": "beam", "type": "box", "size": [1, 0.1, 0.1], "cells": [%d, %d, %d], "center": [0.5, 0, 0],
      "material": {"model": "stvk", "young": %.17g, "poisson": 0, "density": 1000},
      "pin": {"box_min": [-1, -1, -1], "box_max": [1e-6, 1, 1]}}]})",
                solver_extra.c_str(), nx, nyz, nyz, young);
  return json;
}

}  // namespace

// The hanging bar of issue 12 in ONE static frame: 0.1 x 1 x 0.1 m, E = 1e6 Pa, nu = 0.3,
// rho = 1000 kg/m^3, top face pinned. A 1-D bar lengthens by rho g L^2 / (2E) = 4.905 mm.
// Tolerance 3 %, from the two effects the 1-D theory leaves out (linear tets with lumped loads
// reproduce the 1-D bar's nodal displacements themselves): the pinned face stops the Poisson
// contraction, which stiffens the bar by up to (1 - nu) / ((1 + nu)(1 - 2 nu)) = 1.35 over about
// one width (0.1 L) next to it, where the strain is largest: at most 0.1 * 2 * (1 - 1/1.35) =
// 5 % of the elongation at the axis, less over the section (neo-Hookean on this mesh: 1.0 %
// short, docs/solvers.md); and geometric nonlinearity, of the order of the largest strain
// rho g L / E = 1 % (StVK's stress grows with the Green strain, so it is stiffer in tension).
// Measured: 4.791 mm, 2.3 % short. The static frame must also match the huge-dt dynamic step it replaces
// (dt = 1000 s: M/h^2 is 2.5e-12 of the stiffness): 1e-7 relative, Newton's tolerance 1e-10 times
// the condition number of the bar's stiffness (about (L/dx)^2 = 400) with margin.
TEST(Static, HangingBarElongatesInOneFrame) {
  const std::string json = R"({"frames": 1,
    "solver": {"name": "newton", "static": true, "iterations": 30, "tolerance": 1e-10},
    "objects": [{"name": "bar", "type": "box", "size": [0.1, 1, 0.1], "cells": [2, 20, 2], "center": [0, -0.5, 0],
      "material": {"model": "stvk", "young": 1e6, "poisson": 0.3, "density": 1000},
      "pin": {"box_min": [-1, -0.001, -1], "box_max": [1, 0.001, 1]}}]})";
  const double theory = 1000 * kG * 1.0 / (2 * 1e6);
  const StaticRun r = run_static(test::scene_from_json(json));
  const double elongation = -lowest(r.state) - 1.0;
  std::printf("  hanging bar: %.4f mm in one static frame (theory %.4f mm), %d Newton iterations\n", 1e3 * elongation,
              1e3 * theory, r.report.iterations);
  EXPECT_NEAR(elongation, theory, 0.03 * theory);
  EXPECT_EQ(r.report.load_steps, 1);  // the full load converged at once
  EXPECT_EQ(r.report.load_halvings, 0);
  EXPECT_EQ(r.report.load_fraction, 1.0);
  EXPECT_EQ(r.report.warnings & warning_not_converged, 0u);
  for (const Vec3& v : r.state.velocity) ASSERT_EQ(v, Vec3::Zero());  // a static frame ends at rest
  const State dynamic =
      test::static_solve(test::scene_from_json(json, {"solver.static=false", "dt=1000", "solver.iterations=60"}));
  EXPECT_NEAR(elongation, -lowest(dynamic) - 1.0, 1e-7 * theory);
}

// A cantilever (linear StVK regime: tip deflection 1.5e-3 of the length) against beam theory:
// Euler-Bernoulli w = q L^4 / (8 E I), with Timoshenko's shear term q L^2 / (2 kappa G A)
// (kappa = 5/6, G = E/2 at nu = 0): 1 + (2/3)(b/L)^2 / kappa = 1.008 times it. Linear tets lock
// in bending (their constant strain cannot represent the linear bending strain across the
// section), so the coarse meshes are far too stiff: the test is the convergence trend, the error
// shrinking with each refinement, and the finest mesh (4 cells across) within 13 % of Timoshenko.
// The bound is a measured regression value (locking has no closed form on this 5-tet box mesh:
// 0.3245, 0.6420, 0.8769 of Timoshenko on 1, 2, 4 cells across, 17 December 2026), and each
// halving of the cell must remove at least a third of the error (measured: 0.53 and 0.34 of it
// remain), the first-order rate's 1/2 with room for the pre-asymptotic meshes.
TEST(Static, CantileverConvergesToTimoshenko) {
  const double E = 1e9, b = 0.1, L = 1, q = 1000 * kG * b * b, I = b * b * b * b / 12;
  const double euler_bernoulli = q * std::pow(L, 4) / (8 * E * I);
  const double timoshenko = euler_bernoulli + q * L * L / (2 * (5.0 / 6) * (E / 2) * b * b);
  double previous = INFINITY;
  for (const int nyz : {1, 2, 4}) {
    const StaticRun r = run_static(test::scene_from_json(cantilever_json(10 * nyz, nyz, E, "")));
    // The tip: the mean deflection of the x = L face's nodes.
    const Model model = build_model(test::scene_from_json(cantilever_json(10 * nyz, nyz, E, "")));
    double tip = 0;
    int nodes = 0;
    for (std::size_t i = 0; i < model.rest_position.size(); ++i)
      if (model.rest_position[i].x() > L - 1e-9) {
        tip += model.rest_position[i].y() - r.state.position[i].y();
        ++nodes;
      }
    tip /= nodes;
    const double error = std::abs(tip / timoshenko - 1);
    std::printf("  cantilever %d x %d x %d cells: tip %.5f mm, Timoshenko %.5f mm (Euler-Bernoulli %.5f), ratio %.4f\n",
                10 * nyz, nyz, nyz, 1e3 * tip, 1e3 * timoshenko, 1e3 * euler_bernoulli, tip / timoshenko);
    EXPECT_LT(tip, timoshenko * 1.01) << nyz;  // locking only stiffens; 1 %: the clamp's and round-off's slack
    EXPECT_LT(error, previous * (2.0 / 3)) << nyz << " cells across";
    previous = error;
  }
  EXPECT_LT(previous, 0.13);
}

// Load stepping: a soft cantilever (E = 5e6 Pa: the tip sags 0.18 of the length, where linear
// theory says 0.3) whose full load from the straight beam Newton does not bring to
// |grad Pi| <= 1e-8 |f| within 12 iterations (it needs 13 to 20: the PSD-projected Hessian of the
// compressed fibres makes it linear there); the increments halve until each converges (measured:
// 10 halvings, 138 increments), and the frame ends at the equilibrium that one Newton solve given
// 200 iterations reaches. Both stop at |grad Pi| <= 1e-8 |f|; the equilibrium branch is unique (a
// cantilever under its weight does not buckle), so they agree to that residual over the smallest
// stiffness, the beam's bending stiffness 3 E I / L^3 = 125 N/m: 1e-8 * 7 N / 125 N/m = 6e-10 m;
// the bound 1e-7 m leaves the condition of the rest of the spectrum room (measured 6e-11 m).
TEST(Static, LoadSteppingReachesTheEquilibriumTheFullLoadMisses) {
  const std::vector<std::string> soft = {"objects.0.material.young=5e6", "solver.tolerance=1e-8"};
  auto with = [&](const std::string& iterations) {
    auto o = soft;
    o.push_back("solver.iterations=" + iterations);
    return test::scene_from_json(cantilever_json(20, 2, 5e6, ""), o);
  };
  const SceneDesc capped = with("12");
  const StaticRun stepped = run_static(capped);
  const StaticRun reference = run_static(with("200"));
  std::printf("  load stepping: %d increments, %d halvings, %d iterations; one solve: %d iterations, tip %.4f m\n",
              stepped.report.load_steps, stepped.report.load_halvings, stepped.report.iterations,
              reference.report.iterations, -lowest(reference.state));
  ASSERT_EQ(reference.report.load_steps, 1);
  ASSERT_GT(reference.report.iterations, 12) << "the full load must need more than the capped run's iterations";
  EXPECT_GT(stepped.report.load_halvings, 0);
  EXPECT_GT(stepped.report.load_steps, 1);
  EXPECT_EQ(stepped.report.load_fraction, 1.0);
  EXPECT_EQ(stepped.report.warnings & warning_not_converged, 0u);
  // The residual at the end, against the load |f| = |M g|.
  const Model model = build_model(capped);
  double weight = 0;
  for (std::size_t i = 0; i < model.mass.size(); ++i)
    if (model.inverse_mass[i] > 0) weight += model.mass[i] * model.mass[i];
  weight = kG * std::sqrt(weight);
  EXPECT_LE(stepped.report.primal_residual, 1e-8 * weight);
  ASSERT_GT(-lowest(reference.state) - 0.05, 0.15) << "the test needs a large deflection";
  for (std::size_t i = 0; i < model.mass.size(); ++i)
    ASSERT_LT((stepped.state.position[i] - reference.state.position[i]).norm(), 1e-7) << i;
}

// With the halvings exhausted, the step says so: not converged, the fraction reached below 1, and
// positions where the last converged increment left them (finite).
TEST(Static, ExhaustedHalvingsAreReported) {
  const StaticRun r = run_static(test::scene_from_json(cantilever_json(20, 2, 2e5, ""), {"solver.iterations=1"}));
  EXPECT_NE(r.report.warnings & warning_not_converged, 0u);
  EXPECT_GE(r.report.load_halvings, NewtonSolver::max_load_halvings);
  EXPECT_LT(r.report.load_fraction, 1.0);
  for (const Vec3& x : r.state.position) ASSERT_TRUE(x.allFinite());
}

// No load (no gravity, pins where they are): nothing moves, frame after frame, below 1e-12 m.
TEST(Static, AtRestNothingMoves) {
  for (const char* model : {"stvk", "corotated", "neo-hookean"}) {
    const SceneDesc scene = test::scene_from_json(cantilever_json(10, 1, 1e6, ""),
                                                  {"gravity=[0,0,0]", std::string("objects.0.material.model=\"") + model + "\""});
    const StaticRun r = run_static(scene, 5);
    const Model m = build_model(scene);
    double moved = 0;
    for (std::size_t i = 0; i < m.rest_position.size(); ++i) moved = std::max(moved, (r.state.position[i] - m.rest_position[i]).norm());
    EXPECT_LT(moved, 1e-12) << model;
    EXPECT_EQ(r.report.warnings & warning_not_converged, 0u) << model;
  }
}

// Refused with exit 2 naming the key: static with another solver, and a body no pin or collider
// holds (its rigid motions make the static problem singular).
TEST(Static, RefusedWhereItCannotApply) {
  try {
    test::scene_from_json(cantilever_json(10, 1, 1e6, ""), {"solver.name=\"xpbd\""});
    FAIL() << "static with xpbd must be refused";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("solver.static"), std::string::npos) << e.what();
  }
  const SceneDesc free_body = test::scene_from_json(R"({"solver": {"name": "newton", "static": true},
    "objects": [{"name": "block", "type": "box", "size": [1, 0.1, 0.1], "cells": [4, 1, 1],
      "material": {"model": "stvk", "young": 1e6, "density": 1000}}]})");
  const Model model = build_model(free_body);
  try {
    make_solver(free_body.solver, model);
    FAIL() << "a free body's static solve must be refused";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("solver.static"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("singular"), std::string::npos) << e.what();
  }
}
