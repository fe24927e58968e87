// Bending in physical units (issue 12): a cantilever strip against Kirchhoff plate theory, for
// the dihedral hinge and isometric bending, along x and along z; the hinge weight's derivation;
// and the isometric model's flat-rest properties.
//
// The strip: 0.1 x 0.04 m, E = 1e7 Pa, t = 2 mm, nu = 0 (D = E t^3 / 12), 0.2 kg/m^2 under
// gravity, clamped by its first two particle columns; static (one frame of newton's static
// solve, solver.static: the equilibrium, no inertia term). Closed form: w = q L^4 / (8 D), L from the clamp.
//
// The tolerance, derived. The hinges form a discrete beam: N = nx - 2 hinge columns from the
// clamp, the lumped load gives the moment q b dx^2 m^2 / 2 at the hinge m cells from the tip, so
// with the homogenised stiffness D (build_model.cpp: the cell problem, beta = 6/5)
//   w_N = q dx^4 / (2 D) sum_{m=1..N} m^3 = w (1 + 1/N)^2          (sum m^3 = N^2 (N+1)^2 / 4),
// an O(dx) excess from the clamp's hinge. On top of it, the grid's bending energy has an
// effective Poisson coupling (the same cell problem: a spherical bend costs 0.8 of two axis bends,
// i.e. nu_eff = -0.2) whatever the material's nu, and a strip with free long edges relaxes it
// anticlastically: at most the narrow-strip factor 1/(1 - nu_eff^2) = 1.042 softer. So
//   (1 + 1/N)^2 <= w_h / w <= (1 + 1/N)^2 / (1 - 0.2^2),
// and the fine mesh (N = 79) lies within 5 %: (80/79)^2 / 0.96 = 1.068 bounds it, measured 1.036.
#include "elements/bending.hpp"
#include "elements/element_types.hpp"
#include "test_util.hpp"

#include <Eigen/Dense>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <tuple>

using namespace taut;

namespace {

constexpr Real kLength = 0.1, kWidth = 0.04, kYoung = 1e7, kThickness = 0.002, kDensity = 0.2, kG = 9.81;

struct Deflection {
  Real tip, closed_form;
};

// Tip deflection of the strip with nx particles along its length (and (nx - 1) * 2/5 + 1 across).
Deflection cantilever(const std::string& bending, bool along_z, int nx) {
  const int nw = (nx - 1) * 2 / 5 + 1;  // square cells: 0.1 / (nx - 1) = 0.04 / (nw - 1)
  const Real dx = kLength / (nx - 1);
  char json[1500];
  const Real clamp = -kLength / 2 + 1.1 * dx;  // the first two columns
  if (!along_z)
    std::snprintf(json, sizeof json, R"({"gravity": [0, -9.81, 0], "solver": {"name": "newton", "static": true, "iterations": 50},
      "objects": [{"type": "cloth", "size": [%.17g, %.17g], "resolution": [%d, %d], "normal": [0, 1, 0], "bending": "%s",
        "material": {"density": %.17g, "young": %.17g, "poisson": 0, "thickness": %.17g},
        "pin": {"box_min": [-1, -1, -1], "box_max": [%.17g, 1, 1]}}]})",
                  kLength, kWidth, nx, nw, bending.c_str(), kDensity, kYoung, kThickness, clamp);
  else
    std::snprintf(json, sizeof json, R"({"gravity": [0, -9.81, 0], "solver": {"name": "newton", "static": true, "iterations": 50},
      "objects": [{"type": "cloth", "size": [%.17g, %.17g], "resolution": [%d, %d], "normal": [0, 1, 0], "bending": "%s",
        "material": {"density": %.17g, "young": %.17g, "poisson": 0, "thickness": %.17g},
        "pin": {"box_min": [-1, -1, -1], "box_max": [1, 1, %.17g]}}]})",
                  kWidth, kLength, nw, nx, bending.c_str(), kDensity, kYoung, kThickness, clamp);
  const State s = test::static_solve(test::scene_from_json(json));
  Real tip = 0;
  for (const Vec3& x : s.position)
    if ((along_z ? x.z() : x.x()) > kLength / 2 - dx / 2) tip = std::max(tip, -x.y());  // the tip column (it moves in by 0.07 mm)
  const Real D = kYoung * std::pow(kThickness, 3) / 12, L = kLength - dx;
  return {tip, kDensity * kG * std::pow(L, 4) / (8 * D)};
}

class Cantilever : public ::testing::TestWithParam<std::tuple<std::string, bool>> {};

TEST_P(Cantilever, MatchesKirchhoffPlateAndConverges) {
  const auto& [bending, along_z] = GetParam();
  Real previous_error = INFINITY;
  for (const int nx : {41, 81}) {
    const Deflection d = cantilever(bending, along_z, nx);
    const Real ratio = d.tip / d.closed_form, N = nx - 2, beam = (1 + 1 / N) * (1 + 1 / N);
    RecordProperty(bending + (along_z ? "_z_" : "_x_") + std::to_string(nx), std::to_string(ratio));
    std::printf("  %s along %s, %d particles: tip %.4f mm, q L^4/(8D) %.4f mm, ratio %.4f (hinge beam %.4f)\n",
                bending.c_str(), along_z ? "z" : "x", nx, 1e3 * d.tip, 1e3 * d.closed_form, ratio, beam);
    EXPECT_GE(ratio, beam - 1e-3) << nx;  // 1e-3: Newton's tolerance and the geometric nonlinearity (w/L)^2
    EXPECT_LE(ratio, beam / (1 - 0.2 * 0.2) + 1e-3) << nx;
    const Real error = std::abs(ratio - 1);
    EXPECT_LT(error, previous_error) << "converges with refinement";
    previous_error = error;
  }
  EXPECT_LT(previous_error, 0.05) << "the finer mesh within 5 % of plate theory";
}

INSTANTIATE_TEST_SUITE_P(Models, Cantilever,
                         ::testing::Combine(::testing::Values("dihedral", "isometric"), ::testing::Bool()),
                         [](const ::testing::TestParamInfo<Cantilever::ParamType>& p) {
                           return std::get<0>(p.param) + (std::get<1>(p.param) ? "_along_z" : "_along_x");
                         });

// The derivation of the hinge weight (build_model.cpp, kHingeWeight), on the model itself: the
// linearised periodic cell problem of taut's cloth grid. Out-of-plane heights w = 1/2 X^T S X
// (the macroscopic curvature S) plus a fluctuation of period 2 cells in both directions (four
// heights, one of them the free constant); each hinge's angle linearised, theta = sum_k
// (dtheta/dy_k) w_k, from Bending::gradient at the flat rest; the energy sum 1/2 k theta^2 over the
// 12 hinges owned by a 2 x 2-cell block (its cells' lower and left edges and diagonals), minimised
// over the fluctuation, against the plate's D/2 |S|^2 (nu = 0) over the block's area. A
// 3 x 3 least-squares problem: exact to round-off. Axis bends: 1 (the plate); the grid's known
// anisotropy: a diagonal bend 1.6, a twist 2.4, a spherical bend 0.8 (docs/scene-format.md).
TEST(HingeWeight, PeriodicCellProblemGivesThePlateStiffness) {
  const int n = 11;  // particles per side; the block is cells (4..5, 4..5), away from the edges
  const Real h = 0.1;
  char json[400];
  std::snprintf(json, sizeof json, R"({"objects": [{"type": "cloth", "size": %.17g, "resolution": %d,
    "normal": [0, 1, 0], "material": {"bending_stiffness": 1}}]})", h * (n - 1), n);
  const Model model = build_model(test::scene_from_json(json));
  auto cell_of = [&](Index p) { return std::array<int, 2>{int(p) % n, int(p) / n}; };
  struct Row { std::array<Index, 4> p; std::array<Real, 4> g; Real k; };
  std::vector<Row> rows;
  for (std::size_t j = 0; j < model.bending.size(); ++j) {
    const auto& p = model.bending.particles[j];
    const auto a = cell_of(p[0]), b = cell_of(p[1]);
    const int ci = std::min(a[0], b[0]), cj = std::min(a[1], b[1]);
    if (ci < 4 || ci > 5 || cj < 4 || cj > 5) continue;  // the lower-left corner's cell owns the edge
    Vec3 g[4];
    const auto& x = model.rest_position;
    ASSERT_TRUE(elements::Bending::gradient(x[p[0]], x[p[1]], x[p[2]], x[p[3]], g[0], g[1], g[2], g[3]));
    rows.push_back({p, {g[0].y(), g[1].y(), g[2].y(), g[3].y()}, 1 / model.bending.compliance[j]});
  }
  ASSERT_EQ(rows.size(), 12u);  // 3 edges per cell
  auto ratio = [&](Real sxx, Real sxz, Real szz) {
    auto w0 = [&](Index p) {
      const Vec3& x = model.rest_position[p];
      return Real(0.5) * (sxx * x.x() * x.x() + 2 * sxz * x.x() * x.z() + szz * x.z() * x.z());
    };
    // theta_e = t0_e + sum_m B_em y_m over the fluctuation heights y_1..y_3 (y_0 = 0: the constant).
    Eigen::MatrixXd B = Eigen::MatrixXd::Zero(12, 3);
    Eigen::VectorXd t0 = Eigen::VectorXd::Zero(12), sk(12);
    for (int e = 0; e < 12; ++e) {
      sk[e] = std::sqrt(rows[std::size_t(e)].k);
      for (int q = 0; q < 4; ++q) {
        const Index p = rows[std::size_t(e)].p[std::size_t(q)];
        const auto c = cell_of(p);
        const int m = c[0] % 2 + 2 * (c[1] % 2);
        t0[e] += rows[std::size_t(e)].g[std::size_t(q)] * w0(p);
        if (m > 0) B(e, m - 1) += rows[std::size_t(e)].g[std::size_t(q)];
      }
    }
    const Eigen::MatrixXd A = sk.asDiagonal() * B;
    const Eigen::VectorXd y = (A.transpose() * A).ldlt().solve(-A.transpose() * (sk.asDiagonal() * t0));
    const Eigen::VectorXd theta = t0 + B * y;
    const Real energy = 0.5 * (sk.array().square() * theta.array().square()).sum();
    const Real plate = 0.5 * (sxx * sxx + 2 * sxz * sxz + szz * szz) * 4 * h * h;  // D = 1
    return energy / plate;
  };
  EXPECT_NEAR(ratio(1, 0, 0), 1.0, 1e-9) << "bend along x";
  EXPECT_NEAR(ratio(0, 0, 1), 1.0, 1e-9) << "bend along z";
  EXPECT_NEAR(ratio(0.5, 0.5, 0.5), 1.6, 1e-9) << "bend along a diagonal";
  EXPECT_NEAR(ratio(0, 1, 0), 2.4, 1e-9) << "twist";
  EXPECT_NEAR(ratio(1, 0, 1), 0.8, 1e-9) << "spherical bend";
}

// Isometric bending is zero, with zero force, at its flat rest and under any rigid motion of it
// (K annihilates affine maps of the flat stencil, and K R x = R K x); a bent rest is refused.
TEST(IsometricBending, FlatRestAndRigidMotionsAreForceFree) {
  const SceneDesc scene = test::scene_from_json(R"({"objects": [{"type": "cloth", "size": [0.3, 0.2],
    "resolution": [7, 5], "normal": [0.3, 1, 0.2], "center": [0.1, 0.5, -0.2], "bending": "isometric",
    "material": {"young": 1e6, "thickness": 0.001}}]})");
  const Model model = build_model(scene);
  ASSERT_EQ(model.bending.size(), 0u);
  ASSERT_GT(model.isometric_bending.size(), 0u);
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.7, Vec3(1, 2, -1).normalized()).toRotationMatrix();
  std::vector<Vec3> moved = model.rest_position;
  for (auto& x : moved) x = R * x + Vec3(0.3, -1, 2);
  using E = elements::IsometricBendingElement;
  const std::vector<Vec3>* shapes[] = {&model.rest_position, &moved};
  for (const std::vector<Vec3>* x : shapes) {
    Real energy = 0, force = 0, scale = 0;
    elements::for_each_element_of<E>(model, [&](const auto& b, std::size_t, Index j) {
      Vec3 g[4];
      Mat3 h[16];
      energy += E::energy_terms(b, j, elements::gather(*x, E::particles(b, j)), {}, g, h, false);
      for (int a = 0; a < 4; ++a) force = std::max(force, g[a].norm());
      scale = std::max(scale, h[0].norm());  // k K_0^2: the force of a 1 m displacement
    });
    // Round-off: |C| ~ 1e-16 |x| with |x| ~ 2 m, so |f| ~ k K 1e-16 |x| and E ~ k (1e-16 |x|)^2.
    EXPECT_LE(force, 1e-14 * scale);
    EXPECT_LE(energy, 1e-26 * scale * model.isometric_bending.size());
  }
}

TEST(IsometricBending, RefusesABentRestAndAHardForm) {
  // The torus mesh shell is curved: C != 0 at rest, so isometric bending is refused there.
  const std::string torus = std::string(R"({"objects": [{"type": "mesh", "file": ")") + TAUT_SOURCE_DIR +
                            R"(/scenes/torus.obj", "bending": "isometric", "material": {"young": 1e6, "thickness": 0.001}}]})";
  try {
    build_model(test::scene_from_json(torus));
    ADD_FAILURE() << "a bent rest was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("objects[0].bending"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("flat rest"), std::string::npos) << e.what();
  }
  const std::string hard = R"({"objects": [{"type": "cloth", "resolution": 4, "bending": "isometric",
    "material": {"bend_compliance": 0}}]})";
  EXPECT_THROW(build_model(test::scene_from_json(hard)), InputError);
  EXPECT_THROW(test::scene_from_json(R"({"objects": [{"type": "cloth", "bending": "quadratic"}]})"), InputError);
}

// Projective dynamics and quasi-Newton take isometric bending exactly: on a quadratic energy the
// projective global matrix S = M/h^2 + sum w A^T A is G's Hessian (springs aside), so with
// bending alone (and soft pins) one projective iteration is Newton's step.
TEST(IsometricBending, ProjectiveStepIsExactOnTheQuadraticEnergy) {
  const std::string json = R"({"dt": 0.01, "frames": 1, "gravity": [0, -9.81, 0],
    "solver": {"name": "projective", "iterations": 1},
    "objects": [{"type": "cloth", "size": [0.3, 0.3], "resolution": [6, 6], "normal": [0, 1, 0], "bending": "isometric",
      "material": {"bending_stiffness": 6.7e-3, "stretch_compliance": 1e300},
      "pin": {"indices": [0, 5], "compliance": 1e-6}}]})";
  const State pd = test::simulate(test::scene_from_json(json));
  const State newton = test::simulate(test::scene_from_json(json, {"solver.name=\"newton\"", "solver.iterations=20"}));
  Real worst = 0, motion = 0;
  for (std::size_t i = 0; i < pd.position.size(); ++i) {
    worst = std::max(worst, (pd.position[i] - newton.position[i]).norm());
    motion = std::max(motion, newton.velocity[i].norm() * 0.01);
  }
  ASSERT_GT(motion, 1e-6);
  EXPECT_LT(worst, 1e-9 * motion);
}

}  // namespace
