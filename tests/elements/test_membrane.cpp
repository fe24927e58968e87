// Triangle membranes (St. Venant-Kirchhoff, plane stress): finite-difference checks of the
// energy gradient and Hessian and of the constraint Jacobian, the patch test, the constraint
// form's energy equal to the material's, and the XPBD block projection against the exact
// constrained step of one element.
#include "elements/membrane.hpp"
#include "fd_check.hpp"

#include <random>

using namespace taut;
using namespace taut::elements;

namespace {

// A rest triangle off every coordinate plane, so the in-plane frame is not trivial.
const std::array<Vec3, 3> rest_tri = {Vec3(0.1, 0, 0.05), Vec3(1, 0.2, -0.1), Vec3(0.3, 0.9, 0.4)};
const Lame lame = Membrane::plane_stress(2e3, 0.35);
constexpr Real thickness = 0.01;

struct Rest {
  Mat2 B;
  Real area = 0;
  Rest() { B = Membrane::rest_inverse(rest_tri[0], rest_tri[1], rest_tri[2], area); }
};

Eigen::VectorXd flatten(const std::array<Vec3, 3>& x) {
  Eigen::VectorXd q(9);
  for (int k = 0; k < 3; ++k) q.segment<3>(3 * k) = x[k];
  return q;
}
std::array<Vec3, 3> unflatten(const Eigen::VectorXd& q) { return {q.segment<3>(0), q.segment<3>(3), q.segment<3>(6)}; }

std::array<Vec3, 3> deformed(unsigned seed, double amount = 0.2) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0.0, amount);
  const Eigen::AngleAxisd rot(0.7, Vec3(1, 2, 3).normalized());
  std::array<Vec3, 3> x;
  for (int k = 0; k < 3; ++k) x[k] = rot * rest_tri[k] + Vec3(0.3, -0.2, 0.5) + Vec3(g(rng), g(rng), g(rng));
  return x;
}

}  // namespace

TEST(Membrane, RestFrameReproducesEdgesAndArea) {
  const Rest r;
  const Real area = Real(0.5) * (rest_tri[1] - rest_tri[0]).cross(rest_tri[2] - rest_tri[0]).norm();
  EXPECT_NEAR(r.area, area, 1e-14 * area);
  // At rest F^T F = I: the 3 x 2 F is an isometry of the rest triangle's plane.
  const Mat32 F = Membrane::deformation_gradient(rest_tri, r.B);
  EXPECT_LT((F.transpose() * F - Mat2::Identity()).norm(), 1e-14);
}

TEST(Membrane, PlaneStressLame) {
  // lambda_ps = 2 mu lambda / (lambda + 2 mu) from the 3-D Lame parameters, = Y nu / (1 - nu^2).
  const Real Y = 2e3, nu = 0.35;
  const Lame l3 = Lame::from_young_poisson(Y, nu);
  EXPECT_NEAR(lame.lambda, 2 * l3.mu * l3.lambda / (l3.lambda + 2 * l3.mu), 1e-12 * lame.lambda);
  EXPECT_NEAR(lame.mu, l3.mu, 1e-12 * lame.mu);
  // K^-1: plane-stress compliance (1/Y)[[1, -nu], [-nu, 1]], shear 1/mu.
  const Mat3 k = Membrane::inverse_stiffness(lame);
  EXPECT_NEAR(k(0, 0), 1 / Y, 1e-12 / Y);
  EXPECT_NEAR(k(0, 1), -nu / Y, 1e-12 / Y);
  EXPECT_NEAR(k(2, 2), 1 / lame.mu, 1e-12 / lame.mu);
}

TEST(Membrane, EnergyGradientAndHessianMatchFiniteDifferences) {
  const Rest r;
  const Real measure = r.area * thickness;
  for (unsigned seed = 1; seed <= 4; ++seed) {
    const Eigen::VectorXd q = flatten(deformed(seed));
    auto energy = [&](const Eigen::VectorXd& y) { return Membrane::energy(unflatten(y), r.B, measure, lame); };
    auto gradient = [&](const Eigen::VectorXd& y) -> Eigen::VectorXd {
      return Membrane::gradient(unflatten(y), r.B, measure, lame);
    };
    test::expect_gradient_matches(energy, gradient(q), q, 1e-6);
    test::expect_jacobian_matches(gradient, Membrane::hessian(unflatten(q), r.B, measure, lame), q, 1e-5);
  }
}

TEST(Membrane, ConstraintJacobianMatchesFiniteDifferences) {
  const Rest r;
  const auto b = Membrane::shape_gradients(r.B);
  const Eigen::VectorXd q = flatten(deformed(7));
  auto c = [&](const Eigen::VectorXd& y) -> Eigen::VectorXd {
    return Membrane::value(Membrane::deformation_gradient(unflatten(y), r.B));
  };
  const Mat32 F = Membrane::deformation_gradient(unflatten(q), r.B);
  Eigen::MatrixXd J(3, 9);
  for (int k = 0; k < 3; ++k) J.block<3, 3>(0, 3 * k) = Membrane::jacobian(F, b[k]);
  test::expect_jacobian_matches(c, J, q, 1e-6);
}

// 1/2 C^T alpha^-1 C with alpha = (A t K)^-1 is the element's energy A t psi, so XPBD's constraint
// and Newton's energy are one definition.
TEST(Membrane, ConstraintFormEnergyEqualsMaterialEnergy) {
  const Rest r;
  const Real measure = r.area * thickness;
  for (unsigned seed = 1; seed <= 3; ++seed) {
    const auto x = deformed(seed);
    const Vec3 c = Membrane::value(Membrane::deformation_gradient(x, r.B));
    const Real from_constraint = Real(0.5) * c.dot(Membrane::inverse_stiffness(lame).inverse() * c) * measure;
    const Real e = Membrane::energy(x, r.B, measure, lame);
    ASSERT_GT(e, 0);
    EXPECT_NEAR(from_constraint, e, 1e-12 * e);
  }
}

TEST(Membrane, PatchTestRigidMotionsAreFree) {
  const Rest r;
  const Real measure = r.area * thickness;
  const Eigen::AngleAxisd rot(1.1, Vec3(-1, 0.5, 2).normalized());
  std::array<Vec3, 3> x;
  for (int k = 0; k < 3; ++k) x[k] = rot * rest_tri[k] + Vec3(3, -1, 2);
  // Energy scale mu A t ~ 4; round-off in F ~1e-16.
  EXPECT_NEAR(Membrane::energy(x, r.B, measure, lame), 0.0, 1e-12);
  EXPECT_LT(Membrane::gradient(x, r.B, measure, lame).norm(), 1e-12);
  EXPECT_LT(Membrane::value(Membrane::deformation_gradient(x, r.B)).norm(), 1e-14);
  Vec9 translate;
  for (int k = 0; k < 3; ++k) translate.segment<3>(3 * k) = Vec3(0.3, -1, 0.7);
  EXPECT_LT((Membrane::hessian(x, r.B, measure, lame) * translate).norm(), 1e-10);
}

// Compression makes the membrane Hessian indefinite (buckling modes); the PSD projection clamps
// exactly those directions, as Newton needs.
TEST(Membrane, CompressedHessianIsIndefiniteAndProjectionFixesIt) {
  const Rest r;
  std::array<Vec3, 3> x = rest_tri;
  for (auto& p : x) p *= 0.7;
  const Mat9 H = Membrane::hessian(x, r.B, r.area * thickness, lame);
  Eigen::SelfAdjointEigenSolver<Mat9> before(H);
  ASSERT_LT(before.eigenvalues().minCoeff(), 0);
  Eigen::SelfAdjointEigenSolver<Mat9> after(project_psd(H));
  EXPECT_GT(after.eigenvalues().minCoeff(), -1e-12 * before.eigenvalues().cwiseAbs().maxCoeff());
}

// Repeated XPBD block projections of one element (a free node 2, nodes 0 and 1 fixed) converge
// to the minimiser of 1/2 |x - y|_M^2 / h^2 + A t psi: the projection's fixed point
// (x = y + M^-1 J^T lambda, C + alpha~ lambda = 0) is that problem's stationarity condition.
// Reference: Newton on the 3-DOF problem with the element's own gradient and Hessian.
TEST(Membrane, XpbdBlockProjectionConvergesToTheImplicitStep) {
  const Rest r;
  const Real measure = r.area * thickness, h = 0.01, mass = 0.05;
  const Real w[3] = {0, 0, 1 / mass};
  std::array<Vec3, 3> y = rest_tri;
  y[2] += Vec3(0.05, 0.08, -0.03);  // the prediction stretches and shears the element
  // Reference.
  std::array<Vec3, 3> ref = y;
  for (int it = 0; it < 50; ++it) {
    const Vec9 g = Membrane::gradient(ref, r.B, measure, lame);
    const Mat9 H = Membrane::hessian(ref, r.B, measure, lame);
    const Vec3 grad = mass / (h * h) * (ref[2] - y[2]) + g.segment<3>(6);
    const Mat3 hess = mass / (h * h) * Mat3::Identity() + H.block<3, 3>(6, 6);
    ref[2] -= hess.ldlt().solve(grad);
  }
  const Vec3 final_grad = mass / (h * h) * (ref[2] - y[2]) + Membrane::gradient(ref, r.B, measure, lame).segment<3>(6);
  ASSERT_LT(final_grad.norm(), 1e-9 * mass / (h * h));
  // XPBD, with the primal restore x = y + M^-1 J^T lambda each iteration (as primal_correction).
  std::array<Vec3, 3> x = y;
  Real lambda[3] = {0, 0, 0};
  for (int it = 0; it < 200; ++it) {
    std::array<Vec3, 3> dx;
    Membrane::project(x, w, r.B, measure, lame, 1 / (h * h), lambda, 1, dx);
    std::array<Vec3, 3> f;
    Real r2 = 0;
    Membrane::constraint_force(x, r.B, measure, lame, 1 / (h * h), lambda, f, r2);
    x[2] = y[2] + w[2] * f[2];
  }
  const Real scale = (ref[2] - y[2]).norm();
  ASSERT_GT(scale, 1e-4);
  EXPECT_LT((x[2] - ref[2]).norm(), 1e-8 * scale);
}
