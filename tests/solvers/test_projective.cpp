// Projective dynamics and quasi-Newton (L-BFGS with the PD matrix) against Newton's step from
// the same start state, on spring, corotated, StVK, neo-Hookean and bending scenes.
#include "solvers/reference_step.hpp"
#include "test_util.hpp"

#include "solvers/newton/newton_solver.hpp"
#include "solvers/projective/projective_solver.hpp"
#include "solvers/quasi_newton/quasi_newton_solver.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <vector>

using namespace taut;

namespace {

using namespace taut::test;

// Hanging cloth of springs only (bending "none"), pinned at its two top corners.
const char* spring_cloth = R"({"dt": 0.016666666666666666, "frames": 1,
  "solver": {"name": "projective", "iterations": 500},
  "objects": [{"type": "cloth", "size": 1, "resolution": 12, "bending": "none",
    "material": {"young": 1e6, "thickness": 1e-3, "density": 0.2},
    "pin": {"indices": [132, 143]}}]})";

std::string box_scene(const std::string& material, double poisson) {
  char json[1024];
  std::snprintf(json, sizeof json, R"({"dt": 0.016666666666666666, "frames": 1,
    "solver": {"name": "quasi-newton", "iterations": 200, "tolerance": 1e-10},
    "objects": [{"type": "box", "size": [0.3, 0.3, 0.3], "cells": [2, 2, 2],
      "material": {"model": "%s", "young": 1e5, "poisson": %.17g},
      "pin": {"box_min": [-1, 0.149, -1], "box_max": [1, 0.151, 1]}}]})",
                material.c_str(), poisson);
  return json;
}

}  // namespace

// PD on springs is x <- x - S^-1 grad G: near x* a linear iteration, error ~ rho^k with rho the
// spectral radius of I - S^-1 H(x*). The test measures rho on iterations 20..100 (0.909 on this
// cloth) and asserts rho < 0.95; then 400 more iterations shrink the error by rho^400 < 1e-8, so
// from the start error (< 1, checked) 500 iterations are at round-off and 1e-8 relative to
// |x* - y| is a safe bound (measured 3.5e-11). G never increases: PD is block-coordinate
// descent on G_PD and G_PD = G at the projections; round-off allowance 1e-13 |G|.
TEST(Projective, SpringClothConvergesToNewtonStepMonotonically) {
  const SceneDesc scene = test::scene_from_json(spring_cloth);
  const Model model = build_model(scene);
  const State start = moving_state(model, scene, 10);
  const auto reference = newton_step(model, start, scene.dt);
  ProjectiveSolver pd(scene.solver, model);
  const Trace t = trace_step(pd, model, start, scene.dt, 500, reference);
  ASSERT_EQ(t.error.size(), 501u);
  ASSERT_LT(t.error[0], 1.0);
  const Real rho = rate(t, 20, 100);
  std::printf("projective spring cloth: error %.3g after 0, %.3g after 10, %.3g after 100, %.3g after 500; rate %.4f\n",
              t.error[0], t.error[10], t.error[100], t.error[500], rho);
  EXPECT_LT(rho, 0.95);
  EXPECT_LT(t.error[500], 1e-8);
  for (std::size_t k = 1; k < t.G.size(); ++k)
    ASSERT_LE(t.G[k], t.G[k - 1] + 1e-13 * std::abs(t.G[k - 1])) << "G increased at iteration " << k;
  EXPECT_LT(t.G.back(), t.G.front());
}

// Corotated with nu = 0 (lambda = 0) is ARAP, PD's own tetrahedron; with nu = 0.3 the volume
// term enters through the projection onto tr(R^T P) = 3 (projective_solver.hpp). Both are the
// model's exact energy, so PD converges to Newton's step.
TEST(Projective, CorotatedTetsConvergeToNewtonStep) {
  for (double poisson : {0.0, 0.3}) {
    const SceneDesc scene = test::scene_from_json(box_scene("corotated", poisson));
    const Model model = build_model(scene);
    const State start = moving_state(model, scene, 10);
    const auto reference = newton_step(model, start, scene.dt);
    ProjectiveSolver pd(scene.solver, model);
    const Trace t = trace_step(pd, model, start, scene.dt, 500, reference);
    std::printf("projective corotated nu=%.1f: error %.3g after 0, %.3g after 20, %.3g after 500; rate %.4f\n",
                poisson, t.error[0], t.error[20], t.error[500], rate(t, 2, 20));
    EXPECT_LT(t.error[500], 1e-8) << "poisson " << poisson;
    for (std::size_t k = 1; k < t.G.size(); ++k)
      ASSERT_LE(t.G[k], t.G[k - 1] + 1e-13 * std::abs(t.G[k - 1])) << "poisson " << poisson << " iteration " << k;
  }
}

// L-BFGS on the true G reaches Newton's step for every material and for dihedral bending.
TEST(QuasiNewton, ConvergesToNewtonStep) {
  struct Case {
    std::string name, json;
  };
  std::vector<Case> cases;
  for (const char* m : {"stvk", "neo-hookean", "corotated"}) cases.push_back({m, box_scene(m, 0.3)});
  cases.push_back({"cloth-bending", R"({"dt": 0.016666666666666666, "frames": 1,
    "solver": {"name": "quasi-newton", "iterations": 500, "tolerance": 1e-10},
    "objects": [{"type": "cloth", "size": 1, "resolution": 12,
      "material": {"young": 1e6, "thickness": 1e-3, "density": 0.2},
      "pin": {"indices": [132, 143]}}]})"});
  for (const auto& c : cases) {
    const SceneDesc scene = test::scene_from_json(c.json);
    const Model model = build_model(scene);
    const State start = moving_state(model, scene, 10);
    const auto reference = newton_step(model, start, scene.dt);
    QuasiNewtonSolver qn(scene.solver, model);
    const Trace t = trace_step(qn, model, start, scene.dt, scene.solver.iterations, reference);
    std::printf("quasi-newton %s: %d iterations, %d gradient evaluations, error %.3g; 1e-6 after %d\n", c.name.c_str(),
                qn.last_iterations(), qn.last_evaluations(), t.error.back(), t.iterations_to(1e-6));
    EXPECT_LT(t.error.back(), 1e-6) << c.name;
    EXPECT_LT(qn.last_iterations(), scene.solver.iterations) << c.name << ": tolerance not reached";
  }
}

// On the spring cloth, PD is x <- x - S^-1 grad G, exactly L-BFGS's step with no history; the
// curvature pairs can only add information (Liu et al. 2017, fig. 5: several times fewer
// iterations). Measured claim: quasi-Newton reaches 1e-6 relative error in fewer iterations.
TEST(QuasiNewton, FewerIterationsThanProjectiveOnSprings) {
  const SceneDesc scene = test::scene_from_json(spring_cloth);
  const Model model = build_model(scene);
  const State start = moving_state(model, scene, 10);
  const auto reference = newton_step(model, start, scene.dt);
  ProjectiveSolver pd(scene.solver, model);
  SolverDesc desc = scene.solver;
  desc.tolerance = 1e-12;
  QuasiNewtonSolver qn(desc, model);
  const Trace tp = trace_step(pd, model, start, scene.dt, 500, reference);
  const Trace tq = trace_step(qn, model, start, scene.dt, 500, reference);
  const int np = tp.iterations_to(1e-6), nq = tq.iterations_to(1e-6);
  std::printf("1e-6 relative error on the spring cloth: projective %d iterations, quasi-newton %d\n", np, nq);
  ASSERT_GT(np, 0);
  ASSERT_GT(nq, 0);
  EXPECT_LT(nq, np);
}

// Both solvers start a substep from whichever of x_n and y has the lower G (docs/solvers.md,
// "Start point"): y for a rope falling from rest, x_n for the cloth hanging near equilibrium.
TEST(Projective, StartsFromTheLowerPotentialOfPreviousPositionAndInertialTarget) {
  const char* rope = R"({"dt": 0.016666666666666666, "objects": [{"type": "rope", "start": [0, 2, 0], "end": [1, 2, 0],
    "segments": 20, "material": {"density": 0.1, "young": 1e5, "radius": 0.005}, "pin": {"indices": [0]}}]})";
  std::vector<bool> from_y;
  for (const auto& [scene_json, frames] : {std::pair<const char*, int>{rope, 0}, {spring_cloth, 10}}) {
    const char* json = scene_json;  // clang 14 cannot capture a structured binding (P1091)
    const SceneDesc scene = test::scene_from_json(json);
    const Model model = build_model(scene);
    const State start = moving_state(model, scene, frames);
    IncrementalPotential G(model);
    G.set_step(start, scene.dt);
    const Real G_x = G.value(start.position), G_y = G.value(G.inertial_target());
    ASSERT_NE(G_x, G_y);
    from_y.push_back(G_y < G_x);
    auto check = [&](auto& solver) {
      Real G0 = 0;
      solver.set_observer([&](int k, const std::vector<Vec3>& x) {
        if (k == 0) G0 = G.value(x);
      });
      State s = start;
      StepOptions options;
      options.dt = scene.dt;
      options.iterations = 1;
      solver.step(model, s, options);
      EXPECT_EQ(G0, std::min(G_x, G_y)) << solver.name() << " " << json;
    };
    ProjectiveSolver pd(scene.solver, model);
    QuasiNewtonSolver qn(scene.solver, model);
    check(pd);
    check(qn);
  }
  EXPECT_TRUE(from_y[0]) << "the falling rope starts from y";
  EXPECT_FALSE(from_y[1]) << "the hanging cloth starts from x_n";
}

// Energies that are not of projective form are refused, not ignored.
TEST(Projective, RefusesEnergiesNotOfProjectiveForm) {
  auto refuses = [](const std::string& json, const std::string& name) {
    const SceneDesc scene = test::scene_from_json(json);
    const Model model = build_model(scene);
    SolverDesc desc = scene.solver;
    desc.name = name;
    try {
      make_solver(desc, model);
    } catch (const InputError& e) {
      EXPECT_EQ(e.where(), "solver.name");
      return true;
    }
    return false;
  };
  // Dihedral bending, StVK, neo-Hookean.
  EXPECT_TRUE(refuses(R"({"objects": [{"type": "cloth", "material": {"young": 1e6, "thickness": 1e-3}}]})", "projective"));
  EXPECT_TRUE(refuses(box_scene("stvk", 0.3), "projective"));
  EXPECT_TRUE(refuses(box_scene("neo-hookean", 0.3), "projective"));
  EXPECT_FALSE(refuses(box_scene("corotated", 0.3), "projective"));
  // Hard constraints (an inextensible rope) for both.
  const std::string rope = R"({"objects": [{"type": "rope", "pin": {"indices": [0]}}]})";
  EXPECT_TRUE(refuses(rope, "projective"));
  EXPECT_TRUE(refuses(rope, "quasi-newton"));
  EXPECT_FALSE(refuses(box_scene("stvk", 0.3), "quasi-newton"));
}
