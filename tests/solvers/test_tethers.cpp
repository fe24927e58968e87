// Long-range attachments (Kim et al. 2012; src/elements/tether.hpp): the rest geodesic lengths,
// the strain limit they enforce under XPBD and PBD, and the solvers that refuse them.
#include "test_util.hpp"

#include "elements/tether.hpp"

#include <gtest/gtest.h>

namespace taut {
namespace {

std::string rope(const std::string& solver, bool tethers, const std::string& young = "1e3") {
  return R"({"name": "r", "dt": 0.016666666666666666, "frames": 90, "solver": )" + solver + R"(,
    "objects": [{"name": "rope", "type": "rope", "start": [0, 1, 0], "end": [1, 1, 0], "segments": 10,
      "tethers": )" + (tethers ? "true" : "false") + R"(,
      "material": {"density": 0.1, "young": )" + young + R"(, "radius": 0.005}, "pin": {"indices": [0]}}]})";
}

TEST(Tethers, LengthsAreRestGeodesics) {
  // Rope pinned at particle 0: particle i's tether is i segments long, anchored at 0.
  const Model r = build_model(test::scene_from_json(rope(R"({"name": "xpbd"})", true)));
  ASSERT_EQ(r.tethers.size(), 10u);
  for (std::size_t j = 0; j < r.tethers.size(); ++j) {
    const auto& p = r.tethers.particles[j];
    EXPECT_EQ(p[1], 0);
    EXPECT_NEAR(r.tethers.max_length[j], 0.1 * p[0], 1e-12);
  }
  // Cloth held at two corners: every free particle gets one tether to a pinned particle, no
  // shorter than the straight line and no longer than the path along the grid's sides.
  const Model c = build_model(test::scene_from_json(R"({"name": "c", "frames": 1,
    "objects": [{"name": "cloth", "type": "cloth", "size": [1, 1], "resolution": [8, 8], "center": [0, 1, 0],
      "normal": [0, 1, 0], "tethers": true, "material": {"density": 0.2, "young": 1e4, "thickness": 0.001},
      "pin": [{"box_min": [-0.51, 0.99, -0.51], "box_max": [-0.49, 1.01, -0.49]},
              {"box_min": [0.49, 0.99, -0.51], "box_max": [0.51, 1.01, -0.49]}]}]})"));
  std::size_t free = 0;
  for (Real w : c.inverse_mass) free += w > 0;
  ASSERT_EQ(c.tethers.size(), free);
  for (std::size_t j = 0; j < c.tethers.size(); ++j) {
    const auto& p = c.tethers.particles[j];
    EXPECT_EQ(c.inverse_mass[std::size_t(p[1])], 0);
    const Vec3 d = c.rest_position[std::size_t(p[0])] - c.rest_position[std::size_t(p[1])];
    EXPECT_GE(c.tethers.max_length[j], d.norm() - 1e-12);
    EXPECT_LE(c.tethers.max_length[j], d.cwiseAbs().sum() + 1e-12);  // the path along the grid lines
  }
}

// A soft rope (Y = 1e3 Pa) sags far past its rest length; with tethers no particle gets further
// from the pin than its geodesic, to round-off, after every frame (tethers are projected last
// in each sweep, so they hold exactly at the end of an iteration).
TEST(Tethers, LimitTheStretchUnderXpbdAndPbd) {
  for (const std::string solver : {R"({"name": "xpbd", "iterations": 5, "substeps": 2})",
                                   R"({"name": "pbd", "iterations": 5, "substeps": 2})",
                                   R"({"name": "xpbd", "scheme": "colored-gauss-seidel", "iterations": 5})"}) {
    // The largest excess over the tethers' lengths (i segments of 0.1 m from the pin).
    auto excess = [](const SceneDesc& scene) {
      Real worst = -1;
      test::simulate(scene, [&](const Model&, const State& s) {
        for (std::size_t i = 1; i < s.position.size(); ++i)
          worst = std::max(worst, elements::Tether::value(s.position[i], s.position[0], 0.1 * Real(i)));
      });
      return worst;
    };
    EXPECT_LE(excess(test::scene_from_json(rope(solver, true))), 1e-12) << solver;
    // Without them the same rope stretches past its geodesic lengths by centimetres.
    EXPECT_GT(excess(test::scene_from_json(rope(solver, false))), 0.01) << solver;
  }
}

TEST(Tethers, InequalitySolversRefuseThem) {
  for (const std::string name : {"newton", "vbd", "projective", "quasi-newton", "stable-constrained"}) {
    const SceneDesc scene = test::scene_from_json(rope(R"({"name": ")" + name + R"("})", true));
    const Model model = build_model(scene);
    try {
      make_solver(scene.solver, model);
      ADD_FAILURE() << name << " took tethers";
    } catch (const InputError& e) {
      EXPECT_EQ(e.where(), "solver.name") << name;
      EXPECT_NE(std::string(e.message()).find("tether"), std::string::npos) << name << ": " << e.message();
    }
  }
  EXPECT_THROW(test::scene_from_json(R"({"name": "b", "objects": [{"name": "box", "type": "box", "tethers": true}]})"),
               InputError);
}

}  // namespace
}  // namespace taut
