// Cloth with St. Venant-Kirchhoff membranes ("stretch": "membrane") against closed forms: a strip
// hanging under its own weight, the in-plane Poisson effect (which edge springs cannot show),
// and XPBD's membrane constraints converging to Newton's step.
#include "test_util.hpp"

#include <taut/potential.hpp>

#include <gtest/gtest.h>

using namespace taut;

// A strip of length L (in the x-y plane) hanging from its top edge elongates by
// rho_A g L^2 / (2 Y t) (nu = 0: uniaxial stress is exact, the clamped edge does not matter).
// Linear triangles with lumped loads give the 1-D bar's nodal values; what remains is geometric
// nonlinearity of the order of the largest strain rho_A g L / (Y t) = 0.2 %: tolerance 0.5 %.
TEST(MembraneCloth, HangingStripElongation) {
  const double rho = 0.2, young = 1e6, thickness = 1e-3, length = 1.0;
  const std::string json = R"({"dt": 1000, "frames": 1,
    "solver": {"name": "newton", "iterations": 60, "tolerance": 1e-12},
    "objects": [{"name": "strip", "type": "cloth", "size": [0.1, 1], "resolution": [3, 41],
      "center": [0, -0.5, 0], "normal": [0, 0, 1], "bending": "none",
      "material": {"stretch": "membrane", "young": 1e6, "poisson": 0, "thickness": 1e-3, "density": 0.2},
      "pin": {"box_min": [-1, -0.001, -1], "box_max": [1, 0.001, 1]}}]})";
  const Model model = build_model(test::scene_from_json(json));
  ASSERT_EQ(model.distance.size(), 0u) << "membranes replace the edge springs";
  ASSERT_EQ(model.membranes.size(), 2u * 2 * 40);
  const State s = test::static_solve(test::scene_from_json(json));
  double bottom = 0;
  for (const Vec3& x : s.position) bottom = std::min(bottom, x[1]);
  const double expected = rho * 9.81 * length * length / (2 * young * thickness);
  EXPECT_NEAR(-bottom - length, expected, 0.005 * expected);
}

// Uniaxial stretch by 1 % (both short edges held, one moved): at mid-length, 5 widths from the
// clamped edges, the width contracts by nu times the axial strain (plane stress). Tolerance 5 %
// as for the solids: finite-strain terms ~1 % and Saint-Venant end effects far below.
// The same sheet with edge springs contracts by a lattice-dependent amount unrelated to nu.
TEST(MembraneCloth, PoissonContraction) {
  const double nu = 0.3, strain = 0.01;
  char json[1200];
  std::snprintf(json, sizeof json, R"({"dt": 1000, "frames": 1, "gravity": [0, 0, 0],
    "solver": {"name": "newton", "iterations": 60, "tolerance": 1e-12},
    "objects": [{"name": "sheet", "type": "cloth", "size": [0.1, 1], "resolution": [6, 51],
      "center": [0, 0, 0], "normal": [0, 0, 1], "bending": "none",
      "material": {"stretch": "membrane", "young": 1e5, "poisson": %.17g, "thickness": 1e-3},
      "pin": [{"box_min": [-1, -0.501, -1], "box_max": [1, -0.499, 1]},
              {"box_min": [-1, 0.499, -1], "box_max": [1, 0.501, 1], "offset": [0, %.17g, 0]}]}]})",
                nu, strain);
  const SceneDesc scene = test::scene_from_json(json);
  const Model model = build_model(scene);
  const State s = test::static_solve(scene);
  double lo = 1e9, hi = -1e9;
  for (std::size_t i = 0; i < s.position.size(); ++i)
    if (std::abs(model.rest_position[i][1]) < 1e-9) {
      lo = std::min(lo, s.position[i][0]);
      hi = std::max(hi, s.position[i][0]);
    }
  ASSERT_LT(lo, hi);
  const double lateral = (hi - lo) / 0.1 - 1;
  EXPECT_NEAR(-lateral / strain, nu, 0.05 * nu);
}

// XPBD with primal_correction has the implicit-Euler step as its fixed point, for membranes as
// for springs: on a small hanging membrane cloth its step reaches Newton's to 1e-6 of the step's
// size, while G at XPBD's answer is not below Newton's minimum (to round-off).
TEST(MembraneCloth, XpbdWithPrimalCorrectionConvergesToNewton) {
  const std::string base = R"({"dt": 0.01, "frames": 1,
    "objects": [{"name": "cloth", "type": "cloth", "size": [0.4, 0.4], "resolution": [6, 6],
      "center": [0, 0, 0], "normal": [0, 0, 1], "bending": "none",
      "material": {"stretch": "membrane", "young": 1e4, "poisson": 0.3, "thickness": 1e-3, "density": 0.2},
      "pin": {"indices": [30, 35]}}]})";
  const SceneDesc newton_scene = test::scene_from_json(
      base, {"solver.name=newton", "solver.iterations=50", "solver.tolerance=1e-13"});
  const SceneDesc xpbd_scene = test::scene_from_json(
      base, {"solver.name=xpbd", "solver.iterations=400", "solver.primal_correction=true"});
  const State reference = test::simulate(newton_scene);
  const State xpbd = test::simulate(xpbd_scene);
  const Model model = build_model(newton_scene);
  const State start = initial_state(model);
  IncrementalPotential G(model);
  G.set_step(start, 0.01);
  double step = 0, error = 0;
  for (std::size_t i = 0; i < start.position.size(); ++i) {
    step += (reference.position[i] - G.inertial_target()[i]).squaredNorm();
    error += (xpbd.position[i] - reference.position[i]).squaredNorm();
  }
  ASSERT_GT(std::sqrt(step), 1e-5);
  EXPECT_LT(std::sqrt(error), 1e-6 * std::sqrt(step));
  EXPECT_GE(G.value(xpbd.position), G.value(reference.position) - 1e-12 * std::abs(G.value(reference.position)));
}

// PBD treats membranes as hard (C = 0): with many iterations the in-plane strain of a hanging
// membrane cloth goes to zero, far below XPBD's physical strain for the same cloth.
TEST(MembraneCloth, PbdMembranesAreInextensible) {
  const std::string base = R"({"dt": 0.01, "frames": 20,
    "objects": [{"name": "cloth", "type": "cloth", "size": [0.4, 0.4], "resolution": [8, 8],
      "center": [0, 0, 0], "normal": [0, 0, 1], "bending": "none",
      "material": {"stretch": "membrane", "young": 1e3, "poisson": 0.3, "thickness": 1e-3, "density": 0.2},
      "pin": {"indices": [56, 63]}}]})";
  auto max_strain = [&](const std::vector<std::string>& set) {
    const SceneDesc scene = test::scene_from_json(base, set);
    const Model model = build_model(scene);
    const State s = test::simulate(scene);
    double worst = 0;
    for (const auto& t : model.objects[0].triangles)
      for (int k = 0; k < 3; ++k) {
        const Index a = t[k], b = t[(k + 1) % 3];
        const double rest = (model.rest_position[a] - model.rest_position[b]).norm();
        worst = std::max(worst, std::abs((s.position[a] - s.position[b]).norm() / rest - 1));
      }
    return worst;
  };
  const double pbd = max_strain({"solver.name=pbd", "solver.iterations=100"});
  const double xpbd = max_strain({"solver.name=xpbd", "solver.iterations=100"});
  EXPECT_GT(xpbd, 1e-3);  // soft: 1e3 Pa x 1 mm
  EXPECT_LT(pbd, 0.05 * xpbd);
}

// Every solver that minimises G reads the membranes' energy through IncrementalPotential, and so
// reaches Newton's step: stable-constrained (Newton on the KKT system with the membranes as
// energies: quadratic, a few iterations), quasi-newton (L-BFGS to its tolerance) and vbd (block
// coordinate descent: linear rate, many sweeps on this 6 x 6 cloth).
TEST(MembraneCloth, EnergySolversReachNewtonsStep) {
  const std::string base = R"({"dt": 0.01, "frames": 1,
    "objects": [{"name": "cloth", "type": "cloth", "size": [0.4, 0.4], "resolution": [6, 6],
      "center": [0, 0, 0], "normal": [0, 0, 1], "bending": "none",
      "material": {"stretch": "membrane", "young": 1e4, "poisson": 0.3, "thickness": 1e-3, "density": 0.2},
      "pin": {"indices": [30, 35]}}]})";
  const State reference =
      test::simulate(test::scene_from_json(base, {"solver.name=newton", "solver.iterations=50", "solver.tolerance=1e-13"}));
  const Model model = build_model(test::scene_from_json(base));
  IncrementalPotential G(model);
  G.set_step(initial_state(model), 0.01);
  double step = 0;
  for (std::size_t i = 0; i < reference.position.size(); ++i)
    step += (reference.position[i] - G.inertial_target()[i]).squaredNorm();
  ASSERT_GT(std::sqrt(step), 1e-5);
  struct Case {
    const char* solver;
    const char* iterations;
    double tolerance;
  };
  for (const Case& c : {Case{"stable-constrained", "10", 1e-9}, Case{"quasi-newton", "300", 1e-7}, Case{"vbd", "2000", 1e-6}}) {
    const State s = test::simulate(test::scene_from_json(
        base, {std::string("solver.name=") + c.solver, std::string("solver.iterations=") + c.iterations,
               "solver.tolerance=1e-13"}));
    double error = 0;
    for (std::size_t i = 0; i < s.position.size(); ++i) error += (s.position[i] - reference.position[i]).squaredNorm();
    EXPECT_LT(std::sqrt(error), c.tolerance * std::sqrt(step)) << c.solver;
  }
}

// The stats' mean edge strain covers membrane cloths (which have no edge constraints): a sheet
// scaled uniformly by 1 % has every edge 1 % longer.
TEST(MembraneCloth, DiagnosticsMeasureMembraneEdgeStrain) {
  const Model model = build_model(test::scene_from_json(R"({"objects": [{"type": "cloth", "resolution": [5, 4],
    "bending": "none", "material": {"stretch": "membrane", "young": 1e5, "thickness": 1e-3}}]})"));
  ASSERT_EQ(model.distance.size(), 0u);
  State state = initial_state(model);
  for (auto& x : state.position) x *= 1.01;
  const FrameDiagnostics d = compute_diagnostics(model, state, StepReport{});
  EXPECT_NEAR(d.mean_edge_strain, 0.01, 1e-12);
}
