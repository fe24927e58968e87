// Physics against independent answers: the implicit-Euler minimiser, a pendulum's period, a
// hanging rope's stretch, and the talk's central claim about PBD vs XPBD stiffness.
#include "solvers/pbd/position_based_solver.hpp"
#include "test_util.hpp"

#include <taut/compare.hpp>

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include <limits>

#include <algorithm>
#include <cmath>

using namespace taut;

namespace {

// Three particles, particle 0 pinned, three compliant springs (a triangle).
Model three_particle_model() {
  Model m;
  m.rest_position = {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0.4, -0.9, 0.1)};
  m.initial_velocity = {Vec3::Zero(), Vec3(0.3, 1.0, -0.5), Vec3(-0.8, 0.2, 0.9)};
  m.mass = {1.0, 0.7, 1.3};
  m.inverse_mass = {0.0, 1 / 0.7, 1 / 1.3};
  m.gravity = Vec3(0, -9.81, 0);
  const std::array<Index, 2> edges[3] = {{0, 1}, {1, 2}, {0, 2}};
  const Real rest[3] = {0.9, 1.1, 1.0};
  const Real compliance[3] = {1e-3, 5e-4, 2e-3};
  for (int e = 0; e < 3; ++e) {
    m.distance.particles.push_back(edges[e]);
    m.distance.rest_length.push_back(rest[e]);
    m.distance.compliance.push_back(compliance[e]);
    m.distance.pbd_stiffness.push_back(1.0);
  }
  ObjectRange o;
  o.name = "tri";
  o.particle_count = 3;
  m.objects.push_back(o);
  prepare_batches(m);
  return m;
}

// The minimiser of G(x) = 1/(2h^2) |x - y|_M^2 + sum 1/2 (|x_a - x_b| - l)^2 / alpha over the
// free particles, by Newton's method with a dense Hessian, written here independently of taut.
Eigen::VectorXd minimise_incremental_potential(const Model& m, const std::vector<Vec3>& y, Real h) {
  const int free[2] = {1, 2};
  auto pos = [&](const Eigen::VectorXd& q, int i) -> Vec3 {
    if (i == 0) return y[0];
    return q.segment<3>(3 * (i - 1));
  };
  Eigen::VectorXd q(6);
  q << y[1], y[2];
  for (int it = 0; it < 100; ++it) {
    Eigen::VectorXd g = Eigen::VectorXd::Zero(6);
    Eigen::MatrixXd H = Eigen::MatrixXd::Zero(6, 6);
    for (int k = 0; k < 2; ++k) {
      const int i = free[k];
      g.segment<3>(3 * k) += m.mass[i] / (h * h) * (pos(q, i) - y[i]);
      H.block<3, 3>(3 * k, 3 * k) += m.mass[i] / (h * h) * Eigen::Matrix3d::Identity();
    }
    for (std::size_t e = 0; e < m.distance.size(); ++e) {
      const int a = m.distance.particles[e][0], b = m.distance.particles[e][1];
      const Vec3 d = pos(q, a) - pos(q, b);
      const Real len = d.norm(), k = 1 / m.distance.compliance[e], l0 = m.distance.rest_length[e];
      const Vec3 n = d / len;
      const Vec3 f = k * (len - l0) * n;
      const Eigen::Matrix3d K = k * (n * n.transpose() + (1 - l0 / len) * (Eigen::Matrix3d::Identity() - n * n.transpose()));
      const int ia = a - 1, ib = b - 1;
      if (ia >= 0) { g.segment<3>(3 * ia) += f; H.block<3, 3>(3 * ia, 3 * ia) += K; }
      if (ib >= 0) { g.segment<3>(3 * ib) -= f; H.block<3, 3>(3 * ib, 3 * ib) += K; }
      if (ia >= 0 && ib >= 0) { H.block<3, 3>(3 * ia, 3 * ib) -= K; H.block<3, 3>(3 * ib, 3 * ia) -= K; }
    }
    if (g.norm() < 1e-13) break;
    q -= H.ldlt().solve(g);
  }
  return q;
}

}  // namespace

TEST(Xpbd, ConvergesToTheIncrementalPotentialMinimiser) {
  const Model model = three_particle_model();
  const Real h = 0.02;
  // y = x + h v + h^2 g for the free particles.
  std::vector<Vec3> y(3);
  for (int i = 0; i < 3; ++i)
    y[i] = model.inverse_mass[i] > 0
               ? Vec3(model.rest_position[i] + h * model.initial_velocity[i] + h * h * model.gravity)
               : model.rest_position[i];
  const Eigen::VectorXd expected = minimise_incremental_potential(model, y, h);
  Eigen::VectorXd y_free(6);
  y_free << y[1], y[2];
  ASSERT_GT((expected - y_free).norm(), 1e-3) << "the springs must do something";

  StepOptions options;
  options.dt = h;
  options.iterations = 2000;
  for (const bool primal_correction : {true, false}) {
    SolverDesc desc;
    desc.name = "xpbd";
    desc.primal_correction = primal_correction;
    auto solver = make_solver(desc, model);
    State state = initial_state(model);
    StepReport report = solver->step(model, state, options);
    solver->residuals(model, state, report);
    Eigen::VectorXd got(6);
    got << state.position[1], state.position[2];
    const Real error = (got - expected).norm();
    // Both variants reach their fixed point: the constraint residual C + alpha~ lambda vanishes.
    EXPECT_LT(report.constraint_residual, 1e-12) << primal_correction;
    if (primal_correction) {
      // With the primal residual restored each iteration the fixed point is the exact KKT point
      // of G, so it equals the minimiser up to round-off.
      EXPECT_LT(error, 1e-8);
      EXPECT_LT(report.primal_residual, 1e-10);
    } else {
      // Plain XPBD drops the primal residual r = M(x - y) - grad C^T lambda. At its fixed point
      // lambda = -C / alpha~, so r = grad G(x) for G = 1/2 |x - y|_M^2 + h^2 E, whose Hessian
      // M + h^2 K is >= M where the springs are stretched (K >= 0): hence
      // |x - x*| <= |r| / m_min. The error is not zero, and the reported residual bounds it.
      Real m_min = std::numeric_limits<Real>::infinity();
      for (Real w : model.inverse_mass)
        if (w > 0) m_min = std::min(m_min, 1 / w);
      EXPECT_GT(error, 1e-12);
      EXPECT_LE(error, report.primal_residual / m_min * (1 + 1e-9)) << "r " << report.primal_residual;
      EXPECT_LT(error, 0.05 * (expected - y_free).norm());  // and small: a measured regression bound
    }
  }
}

// Primal correction on hanging_cloth with dihedral bending (issue 12), coarsened to 10 x 10 and
// E = 1e5 Pa so that Gauss-Seidel converges within 400 iterations, with dt = 0.05 s so that the
// dropped constraint Hessian overshoots (|eig M^-1 K| ~ h^2 T / (m l) above 1 under the hanging
// tension). Before the safeguard the whole restore diverged here: frame 2 was 9e16 times its
// step at 100 iterations and non-finite at 400. With the minimal-residual step length, over 3
// frames, each started from the reference's state, the error against Newton's step does not
// grow with the budget and is below 1 % at 400 iterations (measured 5.7e-7, 3.0e-7, 1.5e-7).
TEST(Xpbd, PrimalCorrectionConvergesOnStiffBendingCloth) {
  CompareOptions o;
  o.scene = "hanging_cloth";
  o.overrides = {"objects.0.resolution=[10,10]", "objects.0.material.young=1e5", "dt=0.05",
                 "solver.iterations=50", "solver.primal_correction=true"};
  o.solvers = {"xpbd"};
  o.iterations = {5, 20, 100, 400};
  o.frames = 3;
  o.threads = 1;
  const CompareResult r = run_compare(o);
  ASSERT_EQ(r.rows.size(), 12u);
  for (int f = 1; f <= 3; ++f) {
    double previous = 1e300;
    for (const int k : o.iterations) {
      const auto row = std::find_if(r.rows.begin(), r.rows.end(),
                                    [&](const CompareRow& c) { return c.iterations == k && c.frame == f; });
      ASSERT_NE(row, r.rows.end());
      ASSERT_TRUE(row->rel_error.has_value()) << "non-finite at k = " << k << ", frame " << f;
      ASSERT_TRUE(std::isfinite(*row->rel_error) && std::isfinite(*row->grad_norm));
      // Non-increasing, up to the reference's own accuracy: Newton stops at |grad G| <= 1e-9
      // |grad G(x_n)| (compare's default tolerance), which leaves x* uncertain by ~1e-8 of the
      // step (XPBD, converged, sits at 5e-9 to 9e-9 on this cloth at E = 1e4): below 1e-7 the
      // comparison is between round-off and the reference's error.
      EXPECT_LE(*row->rel_error, previous + 1e-7) << "k = " << k << ", frame " << f;
      previous = *row->rel_error;
    }
    EXPECT_LT(previous, 0.01) << "frame " << f;
  }
}

// Small-amplitude pendulum: T = 2 pi sqrt(L / g) (1 + theta0^2 / 16). dt = 1/60 with 20
// substeps (h = 1/1200 s), one hard distance constraint, projected exactly. The error budget,
// relative to T: implicit Euler's phase error per step, atan(w h) against w h, lengthens the
// period by (w h)^2 / 3 = 2.3e-6 (w = 3.13/s); its damping (zeta ~ w h / 2) by zeta^2 / 2 =
// 8.5e-7; the amplitude decays by about 4 % over the 10 s, which shortens the finite-amplitude
// correction theta^2 / 16 = 1.6e-4 by up to 1.2e-5; the crossings, interpolated linearly
// between frames, err by about (w dt)^2 / 6 dt = 8e-6 s each, 4e-6 of T. Sum 2e-5: tolerance
// 5e-5.
TEST(Xpbd, PendulumPeriod) {
  const Real L = 1.0, g = 9.81, theta0 = 0.05;
  for (const std::string solver : {"xpbd", "pbd"}) {
    char json[512];
    std::snprintf(json, sizeof json, R"({
      "dt": %.17g, "frames": 600, "gravity": [0, %.17g, 0],
      "solver": {"name": "%s", "iterations": 1, "substeps": 20},
      "objects": [{"type": "rope", "start": [0, 0, 0], "end": [%.17g, %.17g, 0], "segments": 1,
                   "material": {"density": 0.5}, "pin": {"indices": [0]}}]})",
                  1.0 / 60, -g, solver.c_str(), L * std::sin(theta0), -L * std::cos(theta0));
    const SceneDesc scene = test::scene_from_json(json);
    std::vector<double> crossings;
    double prev_x = L * std::sin(theta0), prev_t = 0;
    test::simulate(scene, [&](const Model&, const State& s) {
      const double x = s.position[1][0], t = s.frame * scene.dt;
      if (prev_x > 0 && x <= 0) crossings.push_back(prev_t + (t - prev_t) * prev_x / (prev_x - x));
      prev_x = x;
      prev_t = t;
    });
    ASSERT_GE(crossings.size(), 4u);
    const double period = (crossings.back() - crossings.front()) / double(crossings.size() - 1);
    const double expected = 2 * M_PI * std::sqrt(L / g) * (1 + theta0 * theta0 / 16);
    EXPECT_NEAR(period, expected, 5e-5 * expected) << solver;
    RecordProperty(solver + "_relative_period_error", std::to_string(period / expected - 1));
  }
}

namespace {

// Length of a vertical rope of 10 segments, top pinned, after settling with damping.
double hanging_rope_length(const std::string& solver, int iterations, double young, double radius) {
  char json[768];
  std::snprintf(json, sizeof json, R"({
    "dt": %.17g, "frames": 240, "gravity": [0, -9.81, 0], "damping": 4.0,
    "solver": {"name": "%s", "iterations": %d, "substeps": 1},
    "objects": [{"type": "rope", "start": [0, 0, 0], "end": [0, -1, 0], "segments": 10,
                 "material": {"density": 0.1, "young": %.17g, "radius": %.17g},
                 "pin": {"indices": [0]}}]})",
                1.0 / 60, solver.c_str(), iterations, young, radius);
  const State s = test::simulate(test::scene_from_json(json));
  return -s.position.back()[1];
}

}  // namespace

// rho g L^2 / (2 Y A) is exact for the lumped chain too: segment k carries the weight below it,
// (N - k + 1/2) segment masses, and sum_k (N - k + 1/2) = N^2 / 2.
TEST(Xpbd, HangingRopeStretchMatchesClosedForm) {
  const double rho = 0.1, g = 9.81, L = 1.0, radius = 0.002, area = M_PI * radius * radius;
  const double young = 5e7;  // YA = 628 N: stretch 0.78 mm, strain < 0.1 %
  const double expected = rho * g * L * L / (2 * young * area);
  // XPBD converged per step (a 10-segment chain needs ~N^2 Gauss-Seidel sweeps): the static
  // equilibrium of implicit Euler is the elastic one, whatever the damping. 2 % of the stretch
  // leaves room for the residual motion after 4 s of damping (e^-16) and the iteration error.
  for (int iterations : {400, 1600}) {
    const double stretch = hanging_rope_length("xpbd", iterations, young, radius) - L;
    EXPECT_NEAR(stretch, expected, 0.02 * expected) << iterations << " iterations";
  }
}

// The talk's central claim. PBD's hard projection leaves a stretch set by how many iterations
// undo gravity's h^2 g per step, so it falls as iterations grow; XPBD's converged stretch is the
// physical one and does not move.
TEST(Xpbd, StiffnessIndependentOfIterationsUnlikePbd) {
  const double young = 5e7, radius = 0.002;
  const double pbd_few = hanging_rope_length("pbd", 5, young, radius) - 1;
  const double pbd_many = hanging_rope_length("pbd", 50, young, radius) - 1;
  const double xpbd_a = hanging_rope_length("xpbd", 400, young, radius) - 1;
  const double xpbd_b = hanging_rope_length("xpbd", 1600, young, radius) - 1;
  RecordProperty("pbd_5", std::to_string(pbd_few));
  RecordProperty("pbd_50", std::to_string(pbd_many));
  RecordProperty("xpbd_400", std::to_string(xpbd_a));
  RecordProperty("xpbd_1600", std::to_string(xpbd_b));
  EXPECT_GT(pbd_few, 2 * pbd_many) << "PBD stretch should shrink with iterations";
  EXPECT_NEAR(xpbd_a, xpbd_b, 0.005 * xpbd_b) << "XPBD stretch should not depend on iterations";
}
