// Which solver takes which element: the whole matrix, written out from the methods (not read
// back from the element table, whose traits the solvers' refusals now consult:
// src/elements/element_types.hpp, label / hard_form / projective_refusal / kkt_row).
//   pbd, xpbd            project every constraint, hard or compliant, equality or inequality
//   newton               energies, and hard equalities as rows of its SQP; no inequalities
//   fast-projection      hard equalities only (Goldenthal et al. 2007 project onto C = 0)
//   stable-constrained   springs, volume and pins as (hard or compliant) rows, the rest as
//                        energies (Tournier et al. 2015); no inequalities
//   quasi-newton, vbd    energies only
//   projective           energies of projective form only (Bouaziz et al. 2014): springs, pins,
//                        isometric bending, corotated tetrahedra
// A refusal is an InputError at solver.name whose message names what it refuses: the case's
// element, or another element of the same scene that the solver cannot take either (a solver
// names the first such element in the table's order; a tet box with volume constraints has
// tetrahedra too, a cloth with bending has springs).
#include "test_util.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <string>
#include <vector>

using namespace taut;

namespace {

struct Case {
  const char* name;
  const char* json;   // the objects of the scene
  std::vector<std::string> names;  // a refusal's message contains one of these
  std::vector<std::string> takes;
};

const std::vector<std::string> kSolvers = {"pbd",  "xpbd", "newton",          "fast-projection", "stable-constrained",
                                           "quasi-newton", "vbd", "projective"};

const std::vector<Case> kCases = {
    {"hard springs", R"([{"type": "rope", "pin": {"indices": [0]}}])", {"stretch"},
     {"pbd", "xpbd", "newton", "fast-projection", "stable-constrained"}},
    {"compliant springs", R"([{"type": "rope", "material": {"young": 1e7, "radius": 0.005}, "pin": {"indices": [0]}}])",
     {"stretch"}, {"pbd", "xpbd", "newton", "stable-constrained", "quasi-newton", "vbd", "projective"}},
    {"membranes",
     R"([{"type": "cloth", "resolution": 4, "bending": "none",
          "material": {"stretch": "membrane", "young": 1e6, "thickness": 1e-3}, "pin": {"indices": [0]}}])",
     {"membrane"}, {"pbd", "xpbd", "newton", "stable-constrained", "quasi-newton", "vbd"}},
    {"dihedral bending",
     R"([{"type": "cloth", "resolution": 4, "material": {"young": 1e6, "thickness": 1e-3}, "pin": {"indices": [0]}}])",
     {"bending", "stretch"}, {"pbd", "xpbd", "newton", "stable-constrained", "quasi-newton", "vbd"}},
    {"isometric bending",
     R"([{"type": "cloth", "resolution": 4, "bending": "isometric", "material": {"young": 1e6, "thickness": 1e-3},
          "pin": {"indices": [0]}}])",
     {"bending", "stretch"}, {"pbd", "xpbd", "newton", "stable-constrained", "quasi-newton", "vbd", "projective"}},
    {"hard bending",
     R"([{"type": "cloth", "resolution": 4, "material": {"bend_compliance": 0}, "pin": {"indices": [0]}}])",
     {"bending", "stretch"}, {"pbd", "xpbd", "newton", "fast-projection"}},
    {"stvk tetrahedra",
     R"([{"type": "box", "size": [0.2, 0.2, 0.2], "cells": 1, "material": {"model": "stvk", "young": 1e5},
          "pin": {"indices": [0]}}])",
     {"stvk", "tetrahedra"}, {"pbd", "xpbd", "newton", "stable-constrained", "quasi-newton", "vbd"}},
    {"neo-hookean tetrahedra",
     R"([{"type": "box", "size": [0.2, 0.2, 0.2], "cells": 1, "material": {"model": "neo-hookean", "young": 1e5},
          "pin": {"indices": [0]}}])",
     {"neo-hookean", "tetrahedra"}, {"pbd", "xpbd", "newton", "stable-constrained", "quasi-newton", "vbd"}},
    {"corotated tetrahedra",
     R"([{"type": "box", "size": [0.2, 0.2, 0.2], "cells": 1, "material": {"model": "corotated", "young": 1e5},
          "pin": {"indices": [0]}}])",
     {"tetrahedra"}, {"pbd", "xpbd", "newton", "stable-constrained", "quasi-newton", "vbd", "projective"}},
    {"compliant volume",
     R"([{"type": "box", "size": [0.2, 0.2, 0.2], "cells": 1,
          "material": {"model": "corotated", "young": 1e5, "volume_compliance": 1e-6}, "pin": {"indices": [0]}}])",
     {"volume", "tetrahedra"}, {"pbd", "xpbd", "newton", "stable-constrained", "quasi-newton", "vbd"}},
    {"hard volume",
     R"([{"type": "box", "size": [0.2, 0.2, 0.2], "cells": 1,
          "material": {"model": "corotated", "young": 1e5, "volume_compliance": 0}, "pin": {"indices": [0]}}])",
     {"volume", "tetrahedra"}, {"pbd", "xpbd", "newton", "stable-constrained"}},
    {"compliant pins",
     R"([{"type": "rope", "material": {"young": 1e7, "radius": 0.005}, "pin": {"indices": [0], "compliance": 1e-6}}])",
     {"pins", "stretch"}, {"pbd", "xpbd", "newton", "stable-constrained", "quasi-newton", "vbd", "projective"}},
    {"tethers",
     R"([{"type": "rope", "material": {"young": 1e7, "radius": 0.005}, "pin": {"indices": [0]}, "tethers": true}])",
     {"tethers", "stretch"}, {"pbd", "xpbd"}},
};

}  // namespace

TEST(Refusals, EverySolverTakesExactlyTheElementsItsMethodCan) {
  for (const Case& c : kCases) {
    const SceneDesc scene = test::scene_from_json(std::string(R"({"frames": 1, "objects": )") + c.json + "}");
    const Model model = build_model(scene);
    for (const std::string& name : kSolvers) {
      SolverDesc desc = scene.solver;
      desc.name = name;
      const bool takes = std::find(c.takes.begin(), c.takes.end(), name) != c.takes.end();
      std::string refusal;
      try {
        auto solver = make_solver(desc, model);
        // A solver that takes the scene steps it to finite positions.
        State state = initial_state(model);
        StepOptions options = step_options(scene);
        const StepReport report = solver->step(model, state, options);
        EXPECT_EQ(report.status, StepStatus::ok) << c.name << " under " << name;
      } catch (const InputError& e) {
        refusal = e.what();
        EXPECT_EQ(e.where(), "solver.name") << c.name << " under " << name << ": " << refusal;
      }
      if (takes) {
        EXPECT_TRUE(refusal.empty()) << name << " should take " << c.name << "; it refused: " << refusal;
      } else {
        EXPECT_FALSE(refusal.empty()) << name << " should refuse " << c.name;
        const bool named = std::any_of(c.names.begin(), c.names.end(),
                                       [&](const std::string& w) { return refusal.find(w) != std::string::npos; });
        EXPECT_TRUE(named) << name << "'s refusal of " << c.name << " names none of what it refuses: " << refusal;
      }
    }
  }
}
