// Rest stability: every element type under every solver that accepts it, with no gravity and
// the body at rest (every constraint at its rest value, every energy at its minimum), stays at
// rest. The rest state is a fixed point of each method's exact update (zero force, zero
// constraint error), so the only motion allowed is round-off: 30 frames below 1e-9 m, ~1e6
// times the round-off of unit coordinates. Solids run at nu = 0, 0.3 and 0.45 (nu = 0 is
// lambda = 0: infinite compliance for the corotated volume row).
#include "test_util.hpp"

#include <gtest/gtest.h>

#include <string>
#include <tuple>
#include <vector>

using namespace taut;

namespace {

// What a scene holds, as the solvers' constructors read it (their InputError conditions).
struct RestScene {
  std::string name, objects;
  bool hard_stretch = false, compliant_stretch = false;
  bool hard_bending = false, compliant_bending = false;
  bool isometric_bending = false;  // always an energy, quadratic (projective takes it)
  bool compliant_pins = false, membranes = false;
  bool hard_volume = false, compliant_volume = false;
  std::string tets;  // material, or empty
};

std::string box(const std::string& model, double poisson, const std::string& extra = "") {
  char json[512];
  std::snprintf(json, sizeof json,
                R"({"name": "box", "type": "box", "size": [0.1, 0.4, 0.1], "cells": [1, 4, 1],
      "material": {"model": "%s", "young": 1e6, "poisson": %.17g, "density": 1000%s}})",
                model.c_str(), poisson, extra.c_str());
  return json;
}

std::vector<RestScene> rest_scenes() {
  const std::string rope = R"({"name": "rope", "type": "rope", "start": [0, 0, 0], "end": [1, 0.2, 0], "segments": 8,)";
  const std::string cloth = R"({"name": "cloth", "type": "cloth", "size": [0.4, 0.4], "resolution": [4, 4], "center": [0, 0, 0], "normal": [0, 1, 0],)";
  const std::string corner = R"("pin": {"box_min": [-0.21, -0.01, -0.21], "box_max": [-0.19, 0.01, -0.19]})";
  std::vector<RestScene> s;
  RestScene r;
  r = {"rope_inextensible", rope + R"( "material": {"density": 0.1}})"};
  r.hard_stretch = true;
  s.push_back(r);
  r = {"rope_springs_hard_pin", rope + R"( "material": {"density": 0.1, "young": 1e7, "radius": 0.005}, "pin": {"indices": [0]}})"};
  r.compliant_stretch = true;
  s.push_back(r);
  r = {"rope_springs_compliant_pin",
       rope + R"( "material": {"density": 0.1, "young": 1e7, "radius": 0.005}, "pin": {"indices": [0], "compliance": 1e-4}})"};
  r.compliant_stretch = r.compliant_pins = true;
  s.push_back(r);
  r = {"cloth_springs_dihedral", cloth + R"( "material": {"density": 0.2, "young": 1e6, "thickness": 0.001}, )" + corner + "}"};
  r.compliant_stretch = r.compliant_bending = true;
  s.push_back(r);
  r = {"cloth_springs_isometric", cloth + R"( "bending": "isometric",
       "material": {"density": 0.2, "young": 1e6, "thickness": 0.001}, )" + corner + "}"};
  r.compliant_stretch = r.isometric_bending = true;
  s.push_back(r);
  r = {"cloth_inextensible_hard_bending", cloth + R"( "material": {"density": 0.2, "bend_compliance": 0}})"};
  r.hard_stretch = r.hard_bending = true;
  s.push_back(r);
  r = {"cloth_membrane", cloth + R"( "bending": "none",
       "material": {"stretch": "membrane", "density": 0.2, "young": 1e6, "thickness": 0.001}, )" + corner + "}"};
  r.membranes = true;
  s.push_back(r);
  for (const char* model : {"stvk", "neo-hookean", "corotated"})
    for (double nu : {0.0, 0.3, 0.45}) {
      r = {std::string("tets_") + model + "_nu" + std::to_string(int(nu * 100)), box(model, nu)};
      r.tets = model;
      s.push_back(r);
    }
  r = {"tets_corotated_volume_compliant", box("corotated", 0.3, R"(, "volume_compliance": 1e-7)")};
  r.tets = "corotated";
  r.compliant_volume = true;
  s.push_back(r);
  r = {"tets_stvk_volume_hard", box("stvk", 0.0, R"(, "volume_compliance": 0)")};
  r.tets = "stvk";
  r.hard_volume = true;
  s.push_back(r);
  return s;
}

struct RestSolver {
  std::string label, json;  // the scene's "solver" object
};

std::vector<RestSolver> rest_solvers() {
  std::vector<RestSolver> v;
  for (const char* kind : {"pbd", "xpbd"})
    for (const std::string& scheme : scheme_list())
      v.push_back({std::string(kind) + "_" + scheme,
                   std::string(R"({"name": ")") + kind + R"(", "scheme": ")" + scheme + R"(", "iterations": 10, "substeps": 2})"});
  v.push_back({"xpbd_primal_correction", R"({"name": "xpbd", "iterations": 10, "substeps": 2, "primal_correction": true})"});
  for (const char* name : {"newton", "fast-projection", "stable-constrained", "projective", "quasi-newton", "vbd"})
    v.push_back({name, std::string(R"({"name": ")") + name + R"(", "iterations": 10})"});
  return v;
}

// The table of what each solver takes (their constructors' InputError conditions, docs/solvers.md).
bool accepts(const std::string& solver, const RestScene& s) {
  const bool energy = !s.hard_stretch && !s.hard_bending && !s.hard_volume;
  if (solver.rfind("pbd", 0) == 0 || solver.rfind("xpbd", 0) == 0 || solver == "newton") return true;
  if (solver == "fast-projection")
    return !s.compliant_stretch && !s.compliant_bending && !s.isometric_bending && !s.compliant_volume &&
           !s.compliant_pins && s.tets.empty() && !s.membranes;
  if (solver == "stable-constrained") return !s.hard_bending;
  if (solver == "projective")
    return energy && !s.compliant_bending && !s.membranes && !s.compliant_volume && (s.tets.empty() || s.tets == "corotated");
  if (solver == "quasi-newton" || solver == "vbd") return energy;
  ADD_FAILURE() << "solver " << solver << " is not in the table";
  return false;
}

// gtest prints parameters by these (instead of their bytes).
void PrintTo(const RestScene& s, std::ostream* os) { *os << s.name; }
void PrintTo(const RestSolver& s, std::ostream* os) { *os << s.label; }

class Rest : public ::testing::TestWithParam<std::tuple<RestScene, RestSolver>> {};

TEST_P(Rest, StaysAtRest) {
  const auto& [scene_case, solver] = GetParam();
  const std::string json = R"({"dt": 0.016666666666666666, "frames": 30, "gravity": [0, 0, 0], "damping": 0,
    "solver": )" + solver.json + R"(, "objects": [)" + scene_case.objects + "]}";
  const SceneDesc scene = test::scene_from_json(json);
  const Model model = build_model(scene);
  if (!accepts(solver.label, scene_case)) {
    // The table must be true: a refused scene is refused with a clear error.
    EXPECT_THROW(make_solver(scene.solver, model), InputError);
    return;
  }
  const State start = initial_state(model);
  double worst = 0;
  int frame = 0;
  test::simulate(scene, [&](const Model&, const State& s) {
    ++frame;
    for (std::size_t i = 0; i < s.position.size(); ++i) {
      const double d = (s.position[i] - start.position[i]).norm();
      worst = std::isfinite(d) ? std::max(worst, d) : INFINITY;
    }
  });
  EXPECT_EQ(frame, 30);
  EXPECT_LT(worst, 1e-9) << scene_case.name << " under " << solver.label;
}

std::string param_name(const ::testing::TestParamInfo<Rest::ParamType>& info) {
  std::string n = std::get<0>(info.param).name + "_" + std::get<1>(info.param).label;
  for (char& c : n)
    if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  return n;
}

INSTANTIATE_TEST_SUITE_P(AllElementsAllSolvers, Rest,
                         ::testing::Combine(::testing::ValuesIn(rest_scenes()), ::testing::ValuesIn(rest_solvers())),
                         param_name);

}  // namespace
