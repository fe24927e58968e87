// Soft solids against closed forms: a bar's elongation under its own weight, the Poisson
// effect, and neo-Hookean recovering from inversion.
#include "test_util.hpp"

#include <gtest/gtest.h>

using namespace taut;

namespace {


std::string bar_scene(const std::string& material, double poisson, const std::string& cells) {
  char json[1024];
  std::snprintf(json, sizeof json, R"({"dt": 1000, "frames": 1,
    "solver": {"name": "newton", "iterations": 60, "tolerance": 1e-11},
    "objects": [{"name": "bar", "type": "box", "size": [0.1, 1, 0.1], "cells": %s, "center": [0, -0.5, 0],
      "material": {"model": "%s", "young": 4.905e6, "poisson": %.17g, "density": 1000},
      "pin": {"box_min": [-1, -0.001, -1], "box_max": [1, 0.001, 1]}}]})",
                cells.c_str(), material.c_str(), poisson);
  return json;
}

}  // namespace

// A bar of length L hanging from its top face elongates by rho g L^2 / (2 Y) (nu = 0: the
// uniaxial state is exact, no clamped-face effect). Linear tets with lumped loads reproduce the
// 1-D bar's nodal displacements, so the remaining error is geometric nonlinearity, of the order
// of the largest strain rho g L / Y = 0.2 %: tolerance 0.5 %.
TEST(Solids, HangingBarElongation) {
  const double expected = 1000 * 9.81 * 1.0 / (2 * 4.905e6);  // 1 mm
  for (const char* material : {"stvk", "neo-hookean", "corotated"}) {
    const State s = test::static_solve(test::scene_from_json(bar_scene(material, 0.0, "[2, 20, 2]")));
    double bottom = 0;
    for (const Vec3& x : s.position) bottom = std::min(bottom, x[1]);
    EXPECT_NEAR(-bottom - 1.0, expected, 0.005 * expected) << material;
  }
}

// Uniaxial stretch by 1 % (both end faces held, one moved): at mid-length, far (5 widths) from the
// clamped ends, the cross-section contracts by nu times the axial strain. Tolerance 5 %: the
// strain is 1 %, so finite-strain terms are ~1 % of the contraction, and Saint-Venant decay of
// the end effects over 5 widths is far below that.
TEST(Solids, PoissonContraction) {
  const double nu = 0.3, strain = 0.01;
  for (const char* material : {"stvk", "neo-hookean", "corotated"}) {
    char json[1024];
    std::snprintf(json, sizeof json, R"({"dt": 1000, "frames": 1, "gravity": [0, 0, 0],
      "solver": {"name": "newton", "iterations": 60, "tolerance": 1e-11},
      "objects": [{"name": "bar", "type": "box", "size": [0.1, 1, 0.1], "cells": [4, 40, 4],
        "material": {"model": "%s", "young": 1e6, "poisson": %.17g},
        "pin": [{"box_min": [-1, -0.501, -1], "box_max": [1, -0.499, 1]},
                {"box_min": [-1, 0.499, -1], "box_max": [1, 0.501, 1], "offset": [0, %.17g, 0]}]}]})",
                  material, nu, strain);
    const State s = test::static_solve(test::scene_from_json(json));
    // The nodes of the mid-length cross-section (rest y = 0).
    const Model model = build_model(test::scene_from_json(json));
    double lo = 1e9, hi = -1e9;
    for (std::size_t i = 0; i < s.position.size(); ++i)
      if (std::abs(model.rest_position[i][1]) < 1e-9) {
        lo = std::min(lo, s.position[i][0]);
        hi = std::max(hi, s.position[i][0]);
      }
    ASSERT_LT(lo, hi);
    const double lateral = (hi - lo) / 0.1 - 1;
    EXPECT_NEAR(-lateral / strain, nu, 0.05 * nu) << material;
  }
}

// A tetrahedron turned inside out (one vertex pushed through the opposite face) recovers its
// rest volume with stable neo-Hookean under XPBD (Macklin & Mueller 2021): the hydrostatic
// constraint det F - gamma is smooth through J = 0, unlike log-barrier neo-Hookean.
TEST(Solids, NeoHookeanRecoversFromInversion) {
  // A 1-cell box is 5 tets; pushing a corner through makes its corner tet inverted.
  SceneDesc scene = test::scene_from_json(R"({"dt": 0.01, "frames": 200, "gravity": [0, 0, 0], "damping": 5,
    "solver": {"name": "xpbd", "iterations": 20, "substeps": 2},
    "objects": [{"name": "cube", "type": "box", "size": [1, 1, 1], "cells": [1, 1, 1],
      "material": {"model": "neo-hookean", "young": 1e4, "poisson": 0.3, "density": 100}}]})");
  Model model = build_model(scene);
  State state = initial_state(model);
  // Corner 0 at (-0.5, -0.5, -0.5): move it past the centre of the cube.
  state.position[0] = Vec3(0.3, 0.3, 0.3);
  auto volume_of = [&](const std::array<Index, 4>& t) {
    const auto& x = state.position;
    return (x[t[1]] - x[t[0]]).dot((x[t[2]] - x[t[0]]).cross(x[t[3]] - x[t[0]])) / 6;
  };
  int inverted = 0;
  for (const auto& t : model.tets[0].particles) inverted += volume_of(t) < 0;
  ASSERT_GT(inverted, 0) << "the test must start from an inverted element";
  auto solver = make_solver(scene.solver, model);
  StepOptions options;
  options.dt = scene.dt;
  options.substeps = 2;
  options.iterations = 20;
  for (int f = 0; f < scene.frames; ++f) solver->step(model, state, options);
  for (std::size_t j = 0; j < model.tets[0].size(); ++j) {
    const double v = volume_of(model.tets[0].particles[j]);
    EXPECT_NEAR(v, model.tets[0].rest_volume[j], 0.05 * model.tets[0].rest_volume[j]) << "tet " << j;
  }
  // Rest shape up to a rigid motion: every edge of the cube back to its length within 2 %.
  for (Index a = 0; a < 8; ++a)
    for (Index b = a + 1; b < 8; ++b) {
      const double rest = (model.rest_position[a] - model.rest_position[b]).norm();
      EXPECT_NEAR((state.position[a] - state.position[b]).norm(), rest, 0.02 * rest) << a << "-" << b;
    }
}

// Neo-Hookean under XPBD (issue 12): the hanging bar of the issue, 0.1 x 1 x 0.1 m, 2 x 20 x 2
// cells, Y = 1e6 Pa, rho = 1000, 20 substeps x 20 iterations, settled by velocity damping
// (20/s over 1.5 s: the first axial mode, c / 4L = 7.9 Hz, decays by e^-30). Theory:
// rho g L^2 / (2 Y) = 4.905 mm. The issue's target is 5 % at nu = 0, 0.3 and 0.45; Newton's
// static answer on this mesh is itself 1.0 % and 4.3 % short at nu = 0.3 and 0.45 (the clamped
// face and the linear tets' volumetric stiffening, docs/solvers.md), so XPBD is held to 5 % of
// theory and, the sharper check, to 2 % of Newton's answer on the same mesh (its
// non-convergence after 20 iterations per substep, from a state already near equilibrium).
TEST(Solids, NeoHookeanXpbdHangingBarMatchesTheory) {
  const double theory = 1000 * 9.81 * 1.0 / (2 * 1e6);
  for (double nu : {0.0, 0.3, 0.45}) {
    char json[1024];
    std::snprintf(json, sizeof json, R"({"dt": 0.016666666666666666, "frames": 90, "damping": 20,
      "solver": {"name": "xpbd", "iterations": 20, "substeps": 20},
      "objects": [{"name": "bar", "type": "box", "size": [0.1, 1, 0.1], "cells": [2, 20, 2], "center": [0, -0.5, 0],
        "material": {"model": "neo-hookean", "young": 1e6, "poisson": %.17g, "density": 1000},
        "pin": {"box_min": [-1, -0.001, -1], "box_max": [1, 0.001, 1]}}]})",
                  nu);
    auto elongation = [](const State& s) {
      double bottom = 0;
      for (const Vec3& x : s.position) bottom = std::min(bottom, x[1]);
      return -bottom - 1.0;
    };
    const double xpbd = elongation(test::simulate(test::scene_from_json(json)));
    const double newton = elongation(test::static_solve(test::scene_from_json(json, {"solver.name=\"newton\"", "dt=1000",
                                                                                      "frames=1", "damping=0",
                                                                                      "solver.iterations=60"})));
    std::printf("nu %.2f: xpbd %.4f mm, newton %.4f mm, theory %.4f mm\n", nu, 1e3 * xpbd, 1e3 * newton, 1e3 * theory);
    EXPECT_NEAR(xpbd, theory, 0.05 * theory) << "nu " << nu << ": xpbd " << xpbd << " m, newton " << newton << " m";
    EXPECT_NEAR(xpbd, newton, 0.02 * newton) << "nu " << nu << ": xpbd " << xpbd << " m, newton " << newton << " m";
  }
}

// The issue's dropped body: a neo-Hookean cube at nu = 0.45 (the `jelly` scene's, 4^3 cells) at
// 10 substeps x 5 iterations keeps its volume within 5 % in every frame through the impact and
// the rebound (the issue measured a 30 % loss with the Macklin-Mueller pair). Y = 1e6 Pa: the
// impact speed sqrt(2 g 0.4 m) = 2.8 m/s is then 4.5 % of the P-wave speed
// sqrt((lambda + 2 mu) / rho) = 62 m/s, the strain an elastic impact makes (the jelly's own
// 2e4 Pa has 32 %: its physical answer loses volume in the impact; docs/solvers.md has both).
TEST(Solids, NeoHookeanXpbdDroppedCubeKeepsItsVolume) {
  const SceneDesc scene = load_scene("jelly", {"solver.substeps=10", "solver.iterations=5", "frames=60",
                                               "objects.0.material.young=1e6", "objects.0.cells=[4,4,4]"});
  double lo = 1, hi = 1;
  test::simulate(scene, [&](const Model& model, const State& s) {
    double volume = 0, rest_volume = 0;
    for (const auto& batch : model.tets)
      for (std::size_t j = 0; j < batch.size(); ++j) {
        const auto& t = batch.particles[j];
        const auto& x = s.position;
        volume += (x[t[1]] - x[t[0]]).dot((x[t[2]] - x[t[0]]).cross(x[t[3]] - x[t[0]])) / 6;
        rest_volume += batch.rest_volume[j];
      }
    lo = std::min(lo, volume / rest_volume);
    hi = std::max(hi, volume / rest_volume);
  });
  EXPECT_GT(lo, 0.95);
  EXPECT_LT(hi, 1.05);
}
