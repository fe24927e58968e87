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
