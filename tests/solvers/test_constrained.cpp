// Hard constraints: newton's SQP (min G s.t. C = 0) against closed forms, an independent dense
// KKT solve and the compliant limit; fast projection (Goldenthal et al. 2007) against the SQP
// step; and Newton's convergence on the built-in scenes.
#include "test_util.hpp"
#include "fd_check.hpp"

#include "solvers/fast_projection/fast_projection_solver.hpp"
#include "solvers/hard_constraints.hpp"
#include "collision/contacts.hpp"
#include "solvers/newton/newton_solver.hpp"
#include "solvers/triplet_assembly.hpp"

#include "elements/tet.hpp"

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <random>

using namespace taut;

namespace {

Real distance(const std::vector<Vec3>& a, const std::vector<Vec3>& b) {
  Real d2 = 0;
  for (std::size_t i = 0; i < a.size(); ++i) d2 += (a[i] - b[i]).squaredNorm();
  return std::sqrt(d2);
}

SolverDesc desc_of(const std::string& name, int iterations, Real tolerance) {
  SolverDesc d;
  d.name = name;
  d.iterations = iterations;
  d.tolerance = tolerance;
  return d;
}

StepOptions one_step(Real dt) {
  StepOptions o;
  o.dt = dt;
  return o;
}

// A hand-built model: particle 0 pinned, the others free, distance constraints given.
Model chain_model(const std::vector<Vec3>& x, const std::vector<Vec3>& v, const std::vector<Real>& mass,
                  const std::vector<std::array<Index, 2>>& edges, const std::vector<Real>& compliance) {
  Model m;
  m.rest_position = x;
  m.initial_velocity = v;
  m.mass = mass;
  for (std::size_t i = 0; i < x.size(); ++i) m.inverse_mass.push_back(i == 0 ? 0 : 1 / mass[i]);
  m.initial_velocity[0] = Vec3::Zero();
  for (std::size_t e = 0; e < edges.size(); ++e) {
    m.distance.particles.push_back(edges[e]);
    m.distance.rest_length.push_back((x[edges[e][0]] - x[edges[e][1]]).norm());
    m.distance.compliance.push_back(compliance[e]);
    m.distance.pbd_stiffness.push_back(1);
  }
  ObjectRange o;
  o.name = "chain";
  o.particle_count = Index(x.size());
  m.objects.push_back(o);
  prepare_batches(m);
  return m;
}

// |grad_x L| at x with the best multipliers: the least-squares residual of grad G + J^T lambda
// (dense QR), independent of the multipliers the solver carries.
Real lagrangian_gradient_norm(const Model& model, const IncrementalPotential& potential, const std::vector<Vec3>& x) {
  Eigen::VectorXd g;
  potential.gradient(x, g);
  HardConstraints hc(model, potential);
  Eigen::VectorXd c;
  hc.evaluate(x, c, true);
  Eigen::MatrixXd JT = Eigen::MatrixXd::Zero(potential.dofs(), hc.size());
  for (Eigen::Index j = 0; j < hc.size(); ++j) {
    Eigen::VectorXd e = Eigen::VectorXd::Zero(hc.size());
    e[j] = 1;
    Eigen::VectorXd col = Eigen::VectorXd::Zero(potential.dofs());
    hc.add_jacobian_transpose(e, col);
    JT.col(j) = col;
  }
  const Eigen::VectorXd lambda = JT.colPivHouseholderQr().solve(-g);
  return (g + JT * lambda).norm();
}

const char* kHardRope = R"({"name": "hard_rope", "frames": 1,
  "objects": [{"type": "rope", "start": [0, 2, 0], "end": [1, 2, 0], "segments": 20,
               "material": {"density": 0.1}, "pin": {"indices": [0]}}]})";
// A state in motion: `frames` SQP steps from rest.
State moving_state(const Model& model, Real dt, int frames) {
  NewtonSolver newton(desc_of("newton", 50, 1e-12), model);
  State s = initial_state(model);
  for (int f = 0; f < frames; ++f) newton.step(model, s, one_step(dt));
  return s;
}

std::vector<Vec3> sqp_step(const Model& model, const State& start, Real dt) {
  NewtonSolver newton(desc_of("newton", 50, 1e-13), model);
  State s = start;
  newton.step(model, s, one_step(dt));
  return s.position;
}

// The one-pass refill (solvers/triplet_assembly.hpp) against setFromTriplets, bit for bit: a
// random sequence with duplicates (and values of both signs, so their sum depends on its
// order), refilled with new values over the same (row, column) sequence, then a sequence of
// another length and one with a moved entry (which must fall back to setFromTriplets), and the
// first again.
TEST(TripletAssembly, RefillsEqualSetFromTripletsBitForBit) {
  std::mt19937_64 rng(5);
  std::uniform_int_distribution<int> index(0, 29);
  std::uniform_real_distribution<Real> value(-1, 1);
  std::vector<Eigen::Triplet<Real>> t;
  for (int k = 0; k < 600; ++k) t.emplace_back(index(rng), index(rng), value(rng));
  auto with_values = [&](std::vector<Eigen::Triplet<Real>> u) {
    for (auto& e : u) e = Eigen::Triplet<Real>(e.row(), e.col(), value(rng) * 1e3);
    return u;
  };
  TripletAssembly assembly;
  Eigen::SparseMatrix<Real> m(30, 30), reference(30, 30);
  auto check = [&](const std::vector<Eigen::Triplet<Real>>& u, const char* what) {
    assembly.assemble(u, m);
    reference.setFromTriplets(u.begin(), u.end());
    ASSERT_EQ(m.nonZeros(), reference.nonZeros()) << what;
    for (int c = 0; c <= 30; ++c) ASSERT_EQ(m.outerIndexPtr()[c], reference.outerIndexPtr()[c]) << what;
    for (Eigen::Index k = 0; k < m.nonZeros(); ++k) {
      ASSERT_EQ(m.innerIndexPtr()[k], reference.innerIndexPtr()[k]) << what;
      ASSERT_EQ(std::memcmp(m.valuePtr() + k, reference.valuePtr() + k, sizeof(Real)), 0)
          << what << ": entry " << k << " " << m.valuePtr()[k] << " vs " << reference.valuePtr()[k];
    }
  };
  check(t, "first fill");
  for (int r = 0; r < 3; ++r) check(with_values(t), "refill");
  std::vector<Eigen::Triplet<Real>> shorter(t.begin(), t.end() - 7);
  check(with_values(shorter), "shorter sequence");
  std::vector<Eigen::Triplet<Real>> moved = t;
  moved[123] = Eigen::Triplet<Real>((moved[123].row() + 1) % 30, moved[123].col(), 0.5);
  check(moved, "moved entry");
  check(with_values(t), "the first sequence again");
  check(with_values(t), "refill again");
}

}  // namespace

// d^2 det F / dx_a dx_b = -[F (b_a x b_b)]_x, against central differences of grad det F.
TEST(HardConstraints, DeterminantHessianMatchesFiniteDifferences) {
  const std::array<Vec3, 4> X{Vec3(0, 0, 0), Vec3(1, 0.1, 0), Vec3(0.2, 0.9, 0.1), Vec3(0.1, 0.2, 1.1)};
  Mat3 Dm;
  Dm << X[1] - X[0], X[2] - X[0], X[3] - X[0];
  const Mat3 B = Dm.inverse();
  const auto b = elements::shape_gradients(B);
  Eigen::VectorXd q(12);
  q << 0.1, -0.05, 0.02, 1.2, 0.0, 0.1, 0.1, 0.8, -0.2, 0.3, 0.1, 0.9;
  auto positions = [](const Eigen::VectorXd& p) {
    return std::array<Vec3, 4>{p.segment<3>(0), p.segment<3>(3), p.segment<3>(6), p.segment<3>(9)};
  };
  auto grad = [&](const Eigen::VectorXd& p) {
    const Mat3 C = elements::cofactor(elements::deformation_gradient(positions(p), B));
    Eigen::VectorXd g(12);
    for (int k = 0; k < 4; ++k) g.segment<3>(3 * k) = C * b[k];
    return g;
  };
  const Mat3 F = elements::deformation_gradient(positions(q), B);
  Eigen::MatrixXd H(12, 12);
  for (int a = 0; a < 4; ++a)
    for (int c = 0; c < 4; ++c) H.block<3, 3>(3 * a, 3 * c) = elements::det_hessian_block(F, b[a], b[c]);
  test::expect_jacobian_matches(grad, H, q);
}

// One particle on a rigid rod of length L from a pinned pivot: min m/(2h^2)|x - y|^2 s.t.
// |x| = L is the radial projection x = L y/|y|, with multiplier lambda = m (|y| - L)/h^2.
TEST(Sqp, HardPendulumEqualsClosedFormConstrainedStep) {
  const Real L = 0.7, m = 0.3, h = 0.05;
  const Model model = chain_model({Vec3(0, 0, 0), Vec3(L, 0, 0)}, {Vec3::Zero(), Vec3(0, 1.5, 0.4)}, {1, m},
                                  {{0, 1}}, {0});
  NewtonSolver newton(desc_of("newton", 20, 1e-12), model);
  State s = initial_state(model);
  newton.step(model, s, one_step(h));
  const Vec3 y = model.rest_position[1] + h * model.initial_velocity[1] + h * h * model.gravity;
  const Vec3 expected = L * y / y.norm();
  ASSERT_GT((expected - y).norm(), 1e-3) << "the rod must do something";
  EXPECT_LT((s.position[1] - expected).norm(), 1e-13 * L);
  EXPECT_NEAR(newton.multipliers()[0], m * (y.norm() - L) / (h * h), 1e-10 * m * (y.norm() - L) / (h * h));
  EXPECT_LE(newton.last_newton_iterations(), 6);
}

// Three particles, particle 0 pinned: hard rods 0-1 and 1-2, a soft spring 0-2. An independent
// Newton-Lagrange iteration on the full dense KKT system (exact Lagrangian Hessian, LU) gives
// the same step.
TEST(Sqp, MatchesIndependentDenseKktSolve) {
  const Real h = 0.03, k = 200;
  const Model model = chain_model({Vec3(0, 0, 0), Vec3(0.5, 0, 0), Vec3(0.9, -0.3, 0.1)},
                                  {Vec3::Zero(), Vec3(0.2, 1.0, -0.4), Vec3(-0.5, 0.3, 0.8)}, {1, 0.4, 0.6},
                                  {{0, 1}, {1, 2}, {0, 2}}, {0, 0, 1 / k});
  std::vector<Vec3> y(3);
  for (int i = 0; i < 3; ++i)
    y[i] = i == 0 ? model.rest_position[0]
                  : Vec3(model.rest_position[i] + h * model.initial_velocity[i] + h * h * model.gravity);
  // Unknowns z = (x1, x2, lambda_01, lambda_12); L = G + lambda . C.
  const Vec3 x0 = model.rest_position[0];
  const Real l01 = model.distance.rest_length[0], l12 = model.distance.rest_length[1], l02 = model.distance.rest_length[2];
  Eigen::VectorXd z(8);
  z << model.rest_position[1], model.rest_position[2], 0, 0;
  auto hess_len = [](const Vec3& d) {  // d^2 |d| / dd^2
    const Real n = d.norm();
    return Eigen::Matrix3d((Eigen::Matrix3d::Identity() - d * d.transpose() / (n * n)) / n);
  };
  for (int it = 0; it < 50; ++it) {
    const Vec3 x1 = z.segment<3>(0), x2 = z.segment<3>(3);
    const Vec3 d01 = x1 - x0, d12 = x2 - x1, d02 = x2 - x0;
    const Vec3 n01 = d01.normalized(), n12 = d12.normalized(), n02 = d02.normalized();
    Eigen::VectorXd r(8);
    r.segment<3>(0) = model.mass[1] / (h * h) * (x1 - y[1]) + z[6] * n01 - z[7] * n12;
    r.segment<3>(3) = model.mass[2] / (h * h) * (x2 - y[2]) + z[7] * n12 + k * (d02.norm() - l02) * n02;
    r[6] = d01.norm() - l01;
    r[7] = d12.norm() - l12;
    if (r.norm() < 1e-14) break;
    Eigen::MatrixXd K = Eigen::MatrixXd::Zero(8, 8);
    K.block<3, 3>(0, 0) = model.mass[1] / (h * h) * Eigen::Matrix3d::Identity() + z[6] * hess_len(d01) + z[7] * hess_len(d12);
    K.block<3, 3>(3, 3) = model.mass[2] / (h * h) * Eigen::Matrix3d::Identity() + z[7] * hess_len(d12) +
                          k * (n02 * n02.transpose() + (d02.norm() - l02) * hess_len(d02));
    K.block<3, 3>(0, 3) = K.block<3, 3>(3, 0) = -z[7] * hess_len(d12);
    K.block<3, 1>(0, 6) = n01;
    K.block<3, 1>(0, 7) = -n12;
    K.block<3, 1>(3, 7) = n12;
    K.block<1, 3>(6, 0) = n01.transpose();
    K.block<1, 3>(7, 0) = -n12.transpose();
    K.block<1, 3>(7, 3) = n12.transpose();
    z -= K.fullPivLu().solve(r);
  }
  NewtonSolver newton(desc_of("newton", 30, 1e-13), model);
  State s = initial_state(model);
  newton.step(model, s, one_step(h));
  const Real scale = (z.segment<3>(0) - y[1]).norm() + (z.segment<3>(3) - y[2]).norm();
  ASSERT_GT(scale, 1e-3);
  // Both stop at the round-off floor of the KKT solve: machine epsilon times |x| (about 1 m)
  // times the KKT matrix's condition number (k h^2 / m and the rods' rows: below 1e3 here),
  // about 2e-13 m; bound 1e-12 m. (1e-11 of the step, 1.5e-13 m, lay below that floor: after
  // the merges of 2026-12-17 the difference measured 1.7e-13 m.)
  const Real floor = 1e-12;
  EXPECT_LT((s.position[1] - Vec3(z.segment<3>(0))).norm(), std::max(1e-11 * scale, floor));
  EXPECT_LT((s.position[2] - Vec3(z.segment<3>(3))).norm(), std::max(1e-11 * scale, floor));
  EXPECT_NEAR(newton.multipliers()[0], z[6], 1e-9 * std::abs(z[6]));
  EXPECT_NEAR(newton.multipliers()[1], z[7], 1e-9 * std::abs(z[7]));
}

// The inextensible rope, frames 1-4: |C| < 1e-10 and |grad_x L| < 1e-9 |grad G(x_n)| (with the
// least-squares multipliers, not the solver's) in a handful of iterations. (An inextensible
// triangle-mesh cloth is degenerate, see docs/solvers.md: its rows of J are dependent when flat.)
TEST(Sqp, HardRopeConvergesInAHandfulOfIterations) {
  for (const char* json : {kHardRope}) {
    const SceneDesc scene = test::scene_from_json(json);
    const Model model = build_model(scene);
    NewtonSolver newton(desc_of("newton", 30, 1e-11), model);
    IncrementalPotential potential(model);
    State s = initial_state(model);
    for (int f = 1; f <= 4; ++f) {
      potential.set_step(s, scene.dt);
      const Real g0 = potential.gradient_norm(s.position);
      const StepReport report = newton.step(model, s, one_step(scene.dt));
      const Real gl = lagrangian_gradient_norm(model, potential, s.position);
      std::printf("%s frame %d: %d SQP iterations, max |C| %.2g m, |grad L| / |grad G(x_n)| %.2g\n", scene.name.c_str(), f,
                  report.iterations, report.constraint_residual, gl / g0);
      EXPECT_LT(report.constraint_residual, 1e-10) << scene.name << " frame " << f;
      EXPECT_LT(gl, 1e-9 * g0) << scene.name << " frame " << f;
      EXPECT_LE(report.iterations, 10) << scene.name << " frame " << f;
    }
  }
}

// Compliant -> hard: a spring of compliance alpha stretches by C = -alpha lambda, so the
// compliant step differs from the SQP step by O(alpha |lambda|): the error falls 10-fold per
// decade of alpha. (Below 1e-8 m/N the unconstrained Newton itself no longer converges on this
// rope within 50 iterations: the Hessian's condition number is k h^2 / m ~ 1e7 and more.)
TEST(Sqp, CompliantLimitApproachesTheHardStep) {
  const SceneDesc hard = test::scene_from_json(kHardRope);
  const Model hard_model = build_model(hard);
  const State start = moving_state(hard_model, hard.dt, 3);
  const auto x_hard = sqp_step(hard_model, start, hard.dt);
  IncrementalPotential potential(hard_model);
  potential.set_step(start, hard.dt);
  const Real scale = distance(x_hard, potential.inertial_target());
  std::vector<Real> errors;
  for (const Real alpha : {1e-6, 1e-7, 1e-8}) {
    char set[96];
    std::snprintf(set, sizeof set, "objects.0.material.stretch_compliance=%.0e", alpha);
    const SceneDesc soft = test::scene_from_json(kHardRope, {set});
    const Model model = build_model(soft);
    NewtonSolver newton(desc_of("newton", 50, 1e-12), model);
    State s = start;
    newton.step(model, s, one_step(hard.dt));
    errors.push_back(distance(s.position, x_hard) / scale);
    std::printf("stretch_compliance %.0e: |x - x_hard| / |x_hard - y| = %.3g\n", alpha, errors.back());
  }
  EXPECT_NEAR(errors[0] / errors[1], 10, 0.5);
  EXPECT_NEAR(errors[1] / errors[2], 10, 0.5);
  EXPECT_LT(errors[2], 3e-5);
}

// Fast projection on the inextensible rope: the violation falls quadratically
// (s_(k+1) <= 10 s_k^2 for the relative strain s: Newton's method on C = 0, whose constant is
// about |grad^2 C| |W J^T (J W J^T)^-1|^2 ~ 1 for unit-scaled rows), reaching |C| < 1e-10.
TEST(FastProjection, ViolationFallsQuadraticallyToRoundOff) {
  for (const char* json : {kHardRope}) {
    const SceneDesc scene = test::scene_from_json(json);
    const Model model = build_model(scene);
    const State start = moving_state(model, scene.dt, 3);
    FastProjectionSolver fp(desc_of("fast-projection", 20, 1e-13), model);
    State s = start;
    const StepReport report = fp.step(model, s, one_step(scene.dt));
    const auto& hist = fp.violation_history();
    std::printf("%s:", scene.name.c_str());
    for (Real v : hist) std::printf(" %.2g", v);
    std::printf("\n");
    ASSERT_GE(hist.size(), 3u);
    int quadratic_steps = 0;
    for (std::size_t k = 0; k + 1 < hist.size(); ++k)
      if (hist[k] < 1e-2 && hist[k + 1] > 1e-14) {
        EXPECT_LE(hist[k + 1], 10 * hist[k] * hist[k]) << scene.name << " iteration " << k;
        ++quadratic_steps;
      }
    EXPECT_GE(quadratic_steps, 1) << scene.name;
    EXPECT_LT(report.constraint_residual, 1e-10) << scene.name;
    EXPECT_LE(report.iterations, 8) << scene.name;
  }
}

// Fast projection's limit is on the manifold within O(|x* - y|^2 / l) of the SQP step x*
// (the gradients it projects along are taken at y and its iterates, not at x*; they turn by
// O(|x* - y| / l), l the segment length): the relative error e = |x - x*| / |x* - y| is c d / l,
// d = max_i |x*_i - y_i|, with c = O(1) independent of h. Along a trajectory |x* - y| = O(h^2),
// so e = O(h^2). (From one fixed state, as here, d = O(h) only: the state's velocity is a secant,
// not tangent to the manifold.) PBD with many iterations reaches the same manifold, with the
// same order.
TEST(FastProjection, AgreesWithTheSqpStepToSecondOrderInH) {
  const SceneDesc scene = test::scene_from_json(kHardRope);
  const Model model = build_model(scene);
  const State start = moving_state(model, scene.dt, 5);
  const Real l = model.distance.rest_length[0];
  std::vector<Real> fp_error, pbd_error, bound;
  for (const Real h : {scene.dt / 2, scene.dt / 4, scene.dt / 8, scene.dt / 16}) {
    const auto x_star = sqp_step(model, start, h);
    IncrementalPotential potential(model);
    potential.set_step(start, h);
    const auto& y = potential.inertial_target();
    const Real scale = distance(x_star, y);
    Real d = 0;
    for (std::size_t i = 0; i < y.size(); ++i) d = std::max(d, (x_star[i] - y[i]).norm());
    FastProjectionSolver fp(desc_of("fast-projection", 30, 1e-14), model);
    State s = start;
    fp.step(model, s, one_step(h));
    fp_error.push_back(distance(s.position, x_star) / scale);
    SolverDesc pbd = desc_of("pbd", 20000, 0);
    auto solver = make_solver(pbd, model);
    StepOptions o = one_step(h);
    o.iterations = pbd.iterations;
    State p = start;
    solver->step(model, p, o);
    pbd_error.push_back(distance(p.position, x_star) / scale);
    bound.push_back(d / l);
    std::printf("h = %.4g: |x* - y| = %.3g, d/l = %.3g; relative error: fast projection %.3g (%.3g d/l), pbd %d iterations %.3g (%.3g d/l)\n",
                h, scale, d / l, fp_error.back(), fp_error.back() / (d / l), o.iterations, pbd_error.back(),
                pbd_error.back() / (d / l));
  }
  // The claim is the order: e = c d / l with c independent of h (the last check, c at the
  // smallest and largest h within a factor 1.5). c itself is a measured regression value:
  // 2.7-3.2 (fast projection) and 1.2-1.5 (PBD) over an 8-fold range of h; [0.5, 5] brackets it.
  for (std::size_t i = 0; i < fp_error.size(); ++i) {
    EXPECT_LT(fp_error[i], 5 * bound[i]) << i;
    EXPECT_LT(pbd_error[i], 5 * bound[i]) << i;
    EXPECT_GT(fp_error[i], 0.5 * bound[i]) << i;  // the error is really there: the bound is the order
  }
  const Real c_first = fp_error.front() / bound.front(), c_last = fp_error.back() / bound.back();
  EXPECT_LT(std::max(c_first, c_last) / std::min(c_first, c_last), 1.5);
}

TEST(FastProjection, RefusesEnergies) {
  auto refuses = [](const std::string& json) {
    const Model model = build_model(test::scene_from_json(json));
    try {
      make_solver(desc_of("fast-projection", 10, 1e-9), model);
    } catch (const InputError& e) {
      EXPECT_EQ(e.where(), "solver.name");
      return true;
    }
    return false;
  };
  EXPECT_FALSE(refuses(kHardRope));
  EXPECT_TRUE(refuses(R"({"objects": [{"type": "rope", "material": {"young": 1e7, "radius": 0.005}}]})"));
  EXPECT_FALSE(refuses(R"({"objects": [{"type": "rope"}], "colliders": [{"type": "plane", "point": [0, -1, 0]}]})"));
  EXPECT_TRUE(refuses(R"({"objects": [{"type": "box", "size": [1, 1, 1], "cells": 1}]})"));
}

// Fast projection with a collider: the collision filter after every projection. A hard rope
// held at one end falls onto a sphere with friction and wraps it. At every frame, each segment
// keeps its length to the solver's tolerance (the iteration stops only right after a contact
// projection, with max |C| / l <= tolerance, and the substep reports no non-convergence), and no
// particle is closer to the sphere than its margin beyond round-off (the projection puts a
// listed particle exactly at the margin; 1e-12 m is 1e4 eps of the 2 m coordinates). Without
// the sphere the rope swings through where the sphere was, so the check can fail.
TEST(FastProjection, HardRopeWrapsASphereInextensibleAndOutside) {
  const std::string rope = R"({"name": "wrap", "dt": 0.016666666666666666, "frames": 60,
    "solver": {"name": "fast-projection", "iterations": 100, "tolerance": 1e-9, "substeps": 2},
    "objects": [{"type": "rope", "start": [0, 2, 0], "end": [1, 2, 0], "segments": 20,
                 "material": {"density": 0.1, "radius": 0.005}, "pin": {"indices": [0]}}])";
  const SceneDesc scene =
      test::scene_from_json(rope + R"(, "colliders": [{"type": "sphere", "center": [0.5, 1.6, 0.01], "radius": 0.3,
                                                       "friction": 0.3, "margin": 0.01}]})");
  const Model model = build_model(scene);
  auto solver = make_solver(scene.solver, model);
  State state = initial_state(model);
  const StepOptions options = step_options(scene);
  Real worst_strain = 0, worst_penetration = 0;
  std::size_t contacts = 0;
  for (int f = 1; f <= scene.frames; ++f) {
    const StepReport report = step_frame(*solver, model, state, options);
    ASSERT_EQ(report.status, StepStatus::ok) << "frame " << f;
    EXPECT_EQ(report.warnings & warning_not_converged, 0u) << "frame " << f;
    contacts = std::max(contacts, report.contacts);
    for (std::size_t j = 0; j < model.distance.size(); ++j) {
      const auto& e = model.distance.particles[j];
      const Real l = model.distance.rest_length[j];
      worst_strain = std::max(worst_strain, std::abs((state.position[e[0]] - state.position[e[1]]).norm() - l) / l);
    }
    worst_penetration = std::max(worst_penetration, collision::max_penetration(model, state.position, state.time) - 0.01);
  }
  std::printf("fast projection rope on a sphere: worst strain %.3g, worst penetration past the margin %.3g m, %zu contacts\n",
              worst_strain, worst_penetration, contacts);
  EXPECT_GT(contacts, 5u);
  EXPECT_LE(worst_strain, 1e-9 * (1 + 1e-6));  // the stopping test, up to the round-off of |x_a - x_b|
  EXPECT_LE(worst_penetration, 1e-12);
  // Without the sphere: a particle passes where the sphere is.
  const SceneDesc bare = test::scene_from_json(rope + "}");
  const Model bare_model = build_model(bare);
  auto free_solver = make_solver(bare.solver, bare_model);
  State s = initial_state(bare_model);
  Real through = 0;
  for (int f = 1; f <= bare.frames; ++f) {
    step_frame(*free_solver, bare_model, s, step_options(bare));
    through = std::max(through, collision::max_penetration(model, s.position, s.time));
  }
  EXPECT_GT(through, 0.01);
}

// Newton reaches |grad G| < 1e-9 |grad G(x_n)| on the built-in cloth and rope in a handful of
// iterations per step (the rope from frame 2 on: its first step from rest, a stiff rope far from
// y, takes up to 30), and the corotated beam (made shorter) reaches 1e-8, its round-off floor
// (|grad G| sums element forces of ~1e8 times |grad G(x_n)|), within 25.
TEST(Newton, ReachesTightGradientOnBuiltInScenes) {
  struct Case {
    std::string name;
    std::vector<std::string> overrides;
    int first_checked_frame;
    Real bound;
    int max_iterations;
  };
  const std::vector<Case> cases = {
      {"hanging_cloth", {"objects.0.resolution=[12,12]"}, 1, 1e-9, 10},
      {"rope", {}, 2, 1e-9, 8},
      {"beam", {"objects.0.size=[0.5,0.1,0.1]", "objects.0.cells=[8,2,2]", "objects.0.center=[0.25,1,0]"}, 1, 1e-8, 25},
  };
  for (const auto& c : cases) {
    const SceneDesc scene = load_scene(c.name, c.overrides);
    const Model model = build_model(scene);
    NewtonSolver newton(desc_of("newton", 30, 1e-10), model);
    IncrementalPotential potential(model);
    State s = initial_state(model);
    for (int f = 1; f <= 3; ++f) {
      potential.set_step(s, scene.dt);
      const Real g0 = potential.gradient_norm(s.position);
      newton.step(model, s, one_step(scene.dt));
      const Real g = potential.gradient_norm(s.position);
      std::printf("%s frame %d: %d Newton iterations, |grad G| / |grad G(x_n)| = %.2g\n", c.name.c_str(), f,
                  newton.last_newton_iterations(), g / g0);
      if (f < c.first_checked_frame) continue;
      EXPECT_LT(g, c.bound * g0) << c.name << " frame " << f;
      EXPECT_LE(newton.last_newton_iterations(), c.max_iterations) << c.name << " frame " << f;
    }
  }
}

// Past G's round-off floor: near the minimiser the decrease |g|^2/|H| of one Newton step falls
// below the round-off of G's value (~1e-16 |G|), so an Armijo test on G can no longer tell a
// good step from a bad one (it once accepted vanishing steps here for 100 iterations at
// |grad G| = 1.6e-8). Newton then takes full steps while they shrink the gradient, and reaches
// the gradient's own round-off. A stiff spring cloth in motion (the stable-constrained test's).
TEST(Newton, ConvergesToTheGradientsRoundOff) {
  const SceneDesc scene = test::scene_from_json(R"({"dt": 0.016666666666666666,
    "objects": [{"type": "cloth", "size": 1, "resolution": 12, "bending": "none",
      "material": {"young": 1e6, "thickness": 1e-3, "density": 0.2}, "pin": {"indices": [132, 143]}}]})");
  const Model model = build_model(scene);
  State s = initial_state(model);
  NewtonSolver warmup(desc_of("newton", 50, 1e-10), model);
  for (int f = 0; f < 10; ++f) warmup.step(model, s, one_step(scene.dt));
  IncrementalPotential potential(model);
  potential.set_step(s, scene.dt);
  const Real g0 = potential.gradient_norm(s.position);
  NewtonSolver newton(desc_of("newton", 100, 1e-15), model);
  newton.step(model, s, one_step(scene.dt));
  const Real g = potential.gradient_norm(s.position);
  std::printf("spring cloth: %d Newton iterations, |grad G| = %.2g, / |grad G(x_n)| = %.2g\n",
              newton.last_newton_iterations(), g, g / g0);
  // The gradient's round-off: eps |M/h^2 x| sqrt(3n) ~ 1e-16 * 6 * 21 ~ 1e-14, and the springs'
  // forces add as much again; 1e-11 |grad G(x_n)| = 1.4e-12 leaves a factor 10 above the 1.9e-13
  // measured, four orders below the old stall (1.1e-7 |grad G(x_n)|).
  EXPECT_LT(g, 1e-11 * g0);
  EXPECT_LE(newton.last_newton_iterations(), 15);
}
