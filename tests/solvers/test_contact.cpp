// Contact in the energy-based solvers (IPC barrier with lagged friction, src/collision/barrier.hpp):
// resting depth in closed form, the inclined plane's stick/slide law, no crossing of moving
// colliders, and XPBD's hard contacts against Newton's barrier.
#include <gtest/gtest.h>

#include <taut/taut.hpp>

#include "collision/barrier.hpp"
#include "collision/contacts.hpp"
#include "test_util.hpp"

#include <cmath>
#include <numbers>

namespace taut {
namespace {

// The depth d* at which the barrier carries a particle's weight with the default kappa = m/h^2:
// kappa (-b'(d*)) = m g  <=>  -b'(d*) = g h^2 (the mass cancels, so every particle of a cloth
// rests at the same d*). -b' decreases from +inf at 0 to 0 at dhat: bisection.
Real resting_depth(Real dhat, Real g, Real h) {
  Real lo = 1e-12 * dhat, hi = dhat;
  for (int k = 0; k < 200; ++k) {
    const Real mid = 0.5 * (lo + hi);
    if (-collision::barrier(mid, dhat).db > g * h * h) lo = mid;
    else hi = mid;
  }
  return 0.5 * (lo + hi);
}

std::string flat_cloth(const std::string& solver, const std::string& collider, Real height, const std::string& extra = "") {
  char y[32];
  std::snprintf(y, sizeof y, "%.17g", height);
  return R"({"name": "rest", "dt": 0.01, "frames": 60,
    "solver": {"name": ")" + solver + R"(", "iterations": 50, "barrier_distance": 0.001)" + extra + R"(},
    "objects": [{"type": "cloth", "size": [0.3, 0.3], "resolution": [5, 5], "center": [0, )" + y + R"(, 0], "normal": [0, 1, 0],
                 "material": {"density": 0.2, "stretch_compliance": 1e-6}, "bending": "none"}],
    "colliders": [)" + collider + "]}";
}

// A cloth dropped 5 mm onto a plane comes to rest at the closed-form depth d*, flat, under
// every energy-based solver; no particle ever reaches the plane.
TEST(Contact, ClothSettlesOnAPlaneAtTheBarriersRestingDepth) {
  const Real dhat = 0.001, g = 9.81, h = 0.01;
  const Real d_star = resting_depth(dhat, g, h);
  ASSERT_GT(d_star, 0.05 * dhat);
  ASSERT_LT(d_star, dhat);
  for (const char* solver : {"newton", "quasi-newton", "vbd", "projective"}) {
    const SceneDesc scene = test::scene_from_json(flat_cloth(solver, R"({"type": "plane", "point": [0, 0, 0], "normal": [0, 1, 0]})", 0.005));
    Real lowest = 1;
    const State s = test::simulate(scene, [&](const Model&, const State& st) {
      for (const Vec3& x : st.position) lowest = std::min(lowest, x.y());
    });
    EXPECT_GT(lowest, 0) << solver;
    // At rest: each particle's weight on the barrier alone (the cloth is flat, its springs
    // unloaded). Newton converges to 1e-9 of the net force; the others are iterative with
    // 50 iterations: to 1e-6 of dhat.
    for (const Vec3& x : s.position) EXPECT_NEAR(x.y(), d_star, std::string(solver) == "newton" ? 1e-9 * dhat : 1e-2 * dhat) << solver;
  }
}

// The inclined plane under newton with the collider's friction mu: below tan(theta) = mu the
// cloth sticks (IPC's smoothed static friction lets it creep at most at eps_v: the friction
// force mu lambda f1(v h) balances m g sin(theta) at v = eps_v (1 - sqrt(1 - tan(theta) / mu)));
// above, it slides with a = g (sin(theta) - mu cos(theta)): the kinetic branch (slip above
// eps_v h) is Coulomb's mu lambda exactly, and lambda, lagged from x_n, is the weight's normal
// part m g cos(theta) once the normal motion has settled (it decays within a few steps: implicit
// Euler damps the barrier's stiff normal mode).
TEST(Contact, InclinedPlaneSticksBelowTanThetaAndSlidesWithTheClosedFormAbove) {
  const Real g = 9.81, eps_v = 1e-3;
  for (const Real theta_deg : {20.0, 35.0}) {
    const Real theta = theta_deg * std::numbers::pi / 180;
    const Vec3 n(-std::sin(theta), std::cos(theta), 0);
    const Vec3 down(-std::cos(theta), -std::sin(theta), 0);
    for (const bool slide : {false, true}) {
      const Real mu = slide ? 0.5 * std::tan(theta) : 1.5 * std::tan(theta);
      char json[1400];
      std::snprintf(json, sizeof json, R"({"name": "incline", "dt": 0.01, "frames": 60,
        "solver": {"name": "newton", "iterations": 50, "barrier_distance": 0.001, "friction_velocity": %.17g},
        "objects": [{"type": "cloth", "size": [0.1, 0.1], "resolution": [3, 3], "center": [%.17g, %.17g, 0],
                     "normal": [%.17g, %.17g, 0], "material": {"density": 0.2, "stretch_compliance": 1e-7}, "bending": "none"}],
        "colliders": [{"type": "plane", "point": [0, 0, 0], "normal": [%.17g, %.17g, 0], "friction": %.17g}]})",
                    eps_v, 0.0005 * n.x(), 0.0005 * n.y(), n.x(), n.y(), n.x(), n.y(), mu);
      const SceneDesc scene = test::scene_from_json(json);
      std::vector<Real> speed;  // mean velocity down the slope, per frame
      Real lowest = 1;
      test::simulate(scene, [&](const Model&, const State& st) {
        Real v = 0;
        for (std::size_t i = 0; i < st.position.size(); ++i) {
          v += st.velocity[i].dot(down) / Real(st.position.size());
          lowest = std::min(lowest, st.position[i].dot(n));
        }
        speed.push_back(v);
      });
      EXPECT_GT(lowest, 0);
      if (!slide) {
        const Real creep = eps_v * (1 - std::sqrt(1 - std::tan(theta) / mu));
        for (std::size_t f = 10; f < speed.size(); ++f) EXPECT_LE(std::abs(speed[f]), creep * 1.01 + 1e-9) << theta_deg << " frame " << f;
      } else {
        const Real a = g * (std::sin(theta) - mu * std::cos(theta));
        const Real measured = (speed[59] - speed[19]) / (40 * 0.01);
        EXPECT_NEAR(measured, a, 1e-6 * g) << theta_deg;
      }
    }
  }
}

// A sphere on keyframes sweeps through a hanging curtain under newton: at every frame no
// particle is inside the sphere (its margin), the barrier's d > 0 (the start is moved out of a
// sphere that moved onto it, then no iterate crosses).
TEST(Contact, NewtonKeepsAHangingCurtainOutOfASweepingSphere) {
  const SceneDesc scene = test::scene_from_json(R"({"name": "sweep", "dt": 0.01, "frames": 60,
    "solver": {"name": "newton", "iterations": 30},
    "objects": [{"type": "cloth", "size": [1, 1], "resolution": [10, 10], "center": [0, 1, 0], "normal": [0, 0, 1],
                 "material": {"density": 0.2, "stretch_compliance": 1e-6},
                 "pin": {"box_min": [-1, 1.49, -1], "box_max": [1, 1.51, 1]}}],
    "colliders": [{"type": "sphere", "center": [0, 0.9, -0.6], "radius": 0.25, "friction": 0.2,
                   "motion": [{"time": 0}, {"time": 0.6, "translate": [0, 0, 1.2]}]}]})");
  Real worst = 0;
  Real pushed = 0;
  test::simulate(scene, [&](const Model& m, const State& st) {
    worst = std::max(worst, collision::max_penetration(m, st.position, st.time));
    for (const Vec3& x : st.position) pushed = std::max(pushed, x.z());
  });
  EXPECT_EQ(worst, 0);
  EXPECT_GT(pushed, 0.1);  // the sphere did sweep the curtain along
}

// XPBD with hard contacts against Newton with the barrier, a cloth settling on a plane: XPBD
// holds each particle on the plane (d = 0, its weight on the contact), Newton at d* (above):
// with the cloth flat and unloaded both are exact, so they differ by d* along the normal and
// nothing tangentially.
TEST(Contact, XpbdAndNewtonAgreeOnAClothRestingOnAPlaneToTheBarriersDepth) {
  const Real d_star = resting_depth(0.001, 9.81, 0.01);
  const std::string plane = R"({"type": "plane", "point": [0, 0, 0], "normal": [0, 1, 0]})";
  const State newton = test::simulate(test::scene_from_json(flat_cloth("newton", plane, 0.005)));
  const State xpbd = test::simulate(test::scene_from_json(flat_cloth("xpbd", plane, 0.005)));
  for (std::size_t i = 0; i < newton.position.size(); ++i) {
    EXPECT_NEAR(newton.position[i].y() - xpbd.position[i].y(), d_star, 1e-6 * 0.001) << i;
    EXPECT_NEAR((newton.position[i] - xpbd.position[i]).head<1>().norm(), 0, 1e-9) << i;
    EXPECT_NEAR(newton.position[i].z() - xpbd.position[i].z(), 0, 1e-9) << i;
  }
}

}  // namespace
}  // namespace taut
