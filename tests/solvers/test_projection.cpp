// Single projections and single steps: constraint satisfaction and momentum conservation.
#include "elements/bending.hpp"
#include "elements/distance.hpp"
#include "test_util.hpp"

#include <gtest/gtest.h>

using namespace taut;

TEST(PbdProjection, DistanceIsSatisfiedAndConservesMomentum) {
  const Vec3 xa(0.1, 0.2, -0.3), xb(1.3, -0.4, 0.5);
  const Real ma = 2.0, mb = 0.5, rest = 0.6;
  Vec3 dxa, dxb;
  elements::Distance::project(xa, xb, 1 / ma, 1 / mb, rest, 0, 0, dxa, dxb);
  const Vec3 ya = xa + dxa, yb = xb + dxb;
  // A distance constraint is linear along its gradient, so one hard projection satisfies it.
  EXPECT_NEAR((ya - yb).norm(), rest, 1e-14);
  EXPECT_LT((ma * dxa + mb * dxb).norm(), 1e-15);                        // linear momentum
  EXPECT_LT((ma * xa.cross(dxa) + mb * xb.cross(dxb)).norm(), 1e-15);    // angular momentum
}

TEST(PbdProjection, BendingConservesMomentum) {
  const Vec3 x[4] = {{0, 0, 0}, {1, 0.1, 0}, {0.4, 1, 0.2}, {0.6, -1, 0.5}};
  const Real m[4] = {1.0, 2.0, 0.5, 1.5};
  Vec3 dx[4];
  elements::Bending::project(x[0], x[1], x[2], x[3], 1 / m[0], 1 / m[1], 1 / m[2], 1 / m[3], 0.0, 0, 0,
                             dx[0], dx[1], dx[2], dx[3]);
  Vec3 p = Vec3::Zero(), l = Vec3::Zero();
  for (int k = 0; k < 4; ++k) {
    p += m[k] * dx[k];
    l += m[k] * x[k].cross(dx[k]);
  }
  EXPECT_GT(dx[2].norm(), 1e-3);  // it did move
  EXPECT_LT(p.norm(), 1e-14);
  EXPECT_LT(l.norm(), 1e-14);
}

// A free cloth with internal constraints only: every scheme and solver keeps the total
// momentum sum m v (no gravity, no pins), since each correction is mass-weighted along grad C.
TEST(PositionBasedStep, FreeClothConservesLinearMomentum) {
  for (const std::string solver : {"pbd", "xpbd"})
    for (const std::string scheme : {"gauss-seidel", "jacobi"}) {
      SceneDesc scene = test::scene_from_json(R"({
        "dt": 0.01, "frames": 5, "gravity": [0, 0, 0],
        "solver": {"name": ")" + solver + R"(", "scheme": ")" + scheme + R"(", "iterations": 5},
        "objects": [{"type": "cloth", "size": [1, 0.5], "resolution": [6, 4], "normal": [0.3, 1, 0.2],
                     "material": {"stretch_compliance": 1e-4, "bend_compliance": 1.0}}]})");
      Model model = build_model(scene);
      State state = initial_state(model);
      // Perturb: a shear velocity field so constraints are violated during the step.
      for (std::size_t i = 0; i < state.position.size(); ++i)
        state.velocity[i] = Vec3(std::sin(3.0 * double(i)), std::cos(5.0 * double(i)), 0.5 * std::sin(7.0 * double(i)));
      auto momentum = [&] {
        Vec3 p = Vec3::Zero();
        for (std::size_t i = 0; i < state.position.size(); ++i) p += model.mass[i] * state.velocity[i];
        return p;
      };
      const Vec3 before = momentum();
      auto s = make_solver(scene.solver, model);
      StepOptions options;
      options.dt = scene.dt;
      options.iterations = 5;
      for (int k = 0; k < 5; ++k) s->step(model, state, options);
      EXPECT_LT((momentum() - before).norm(), 1e-12 * (1 + before.norm())) << solver << " " << scheme;
    }
}
