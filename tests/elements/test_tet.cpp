// Tetrahedral materials: finite-difference checks of every energy gradient and Hessian and of
// every constraint Jacobian, patch tests (rigid motion: no energy, no constraint, no force), and
// the constraint forms' energies equal to the materials' (1/2 C^T alpha^-1 C = V psi).
#include "elements/tet_constraints.hpp"
#include "fd_check.hpp"

#include <random>

using namespace taut;
using namespace taut::elements;

namespace {

const std::array<Vec3, 4> rest_tet = {Vec3(0, 0, 0), Vec3(1, 0.1, 0), Vec3(0.2, 0.9, 0.1), Vec3(0.1, 0.2, 1.1)};
const Lame lame = Lame::from_young_poisson(1e3, 0.35);

Mat3 rest_inverse() {
  Mat3 Dm;
  Dm << rest_tet[1] - rest_tet[0], rest_tet[2] - rest_tet[0], rest_tet[3] - rest_tet[0];
  return Dm.inverse();
}
Real rest_volume() { return signed_volume(rest_tet[0], rest_tet[1], rest_tet[2], rest_tet[3]); }

Eigen::VectorXd flatten(const std::array<Vec3, 4>& x) {
  Eigen::VectorXd q(12);
  for (int k = 0; k < 4; ++k) q.segment<3>(3 * k) = x[k];
  return q;
}
std::array<Vec3, 4> unflatten(const Eigen::VectorXd& q) {
  return {q.segment<3>(0), q.segment<3>(3), q.segment<3>(6), q.segment<3>(9)};
}

// A deformed state: rest shape, stretched, sheared, rotated and translated, plus noise.
std::array<Vec3, 4> deformed(unsigned seed, double amount = 0.2) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0.0, amount);
  std::array<Vec3, 4> x;
  const Eigen::AngleAxisd rot(0.7, Vec3(1, 2, 3).normalized());
  for (int k = 0; k < 4; ++k) x[k] = rot * rest_tet[k] + Vec3(0.3, -0.2, 0.5) + Vec3(g(rng), g(rng), g(rng));
  return x;
}

template <class M>
void check_material_derivatives() {
  const Mat3 B = rest_inverse();
  const Real V = rest_volume();
  for (unsigned seed = 1; seed <= 4; ++seed) {
    const Eigen::VectorXd q = flatten(deformed(seed));
    auto energy = [&](const Eigen::VectorXd& y) { return TetElement<M>::energy(unflatten(y), B, V, lame); };
    auto gradient = [&](const Eigen::VectorXd& y) -> Eigen::VectorXd { return TetElement<M>::gradient(unflatten(y), B, V, lame); };
    test::expect_gradient_matches(energy, gradient(q), q, 1e-6);
    test::expect_jacobian_matches(gradient, TetElement<M>::hessian(unflatten(q), B, V, lame), q, 1e-5);
  }
}

template <class M>
void check_patch() {
  const Mat3 B = rest_inverse();
  const Real V = rest_volume();
  const Eigen::AngleAxisd rot(1.1, Vec3(-1, 0.5, 2).normalized());
  std::array<Vec3, 4> x;
  for (int k = 0; k < 4; ++k) x[k] = rot * rest_tet[k] + Vec3(3, -1, 2);
  // Energy ~ mu V (1e2 here); round-off in F is ~1e-16, so 1e-10 bounds are many orders clear.
  EXPECT_NEAR(TetElement<M>::energy(x, B, V, lame), 0.0, 1e-10);
  EXPECT_LT(TetElement<M>::gradient(x, B, V, lame).norm(), 1e-10);
  // The Hessian of a rigid motion annihilates the rigid modes (translation here).
  Vec12 translate;
  for (int k = 0; k < 4; ++k) translate.segment<3>(3 * k) = Vec3(1, 0, 0);
  EXPECT_LT((TetElement<M>::hessian(x, B, V, lame) * translate).norm(), 1e-8);
}

}  // namespace

TEST(SolidMaterials, StvkDerivatives) { check_material_derivatives<StVK>(); }
TEST(SolidMaterials, NeoHookeanDerivatives) { check_material_derivatives<NeoHookean>(); }
TEST(SolidMaterials, CorotatedDerivatives) { check_material_derivatives<Corotated>(); }

TEST(SolidMaterials, NeoHookeanDerivativesWhenInverted) {
  const Mat3 B = rest_inverse();
  const Real V = rest_volume();
  std::array<Vec3, 4> x = rest_tet;
  x[3] = Vec3(0.3, 0.3, -0.6);  // through the opposite face: det F < 0
  ASSERT_LT(deformation_gradient(x, B).determinant(), 0);
  const Eigen::VectorXd q = flatten(x);
  auto energy = [&](const Eigen::VectorXd& y) { return TetElement<NeoHookean>::energy(unflatten(y), B, V, lame); };
  auto gradient = [&](const Eigen::VectorXd& y) -> Eigen::VectorXd { return TetElement<NeoHookean>::gradient(unflatten(y), B, V, lame); };
  test::expect_gradient_matches(energy, gradient(q), q, 1e-6);
  test::expect_jacobian_matches(gradient, TetElement<NeoHookean>::hessian(unflatten(q), B, V, lame), q, 1e-5);
}

TEST(SolidMaterials, PatchTestRigidMotionsAreFree) {
  check_patch<StVK>();
  check_patch<NeoHookean>();
  check_patch<Corotated>();
  // Constraint forms: StVK's Green strain and corotated's F - R, tr(R^T F) - 3 vanish too.
  const Mat3 B = rest_inverse();
  const Eigen::AngleAxisd rot(1.1, Vec3(-1, 0.5, 2).normalized());
  std::array<Vec3, 4> x;
  for (int k = 0; k < 4; ++k) x[k] = rot * rest_tet[k] + Vec3(3, -1, 2);
  const Mat3 F = deformation_gradient(x, B);
  EXPECT_LT(StvkConstraint::value(F).norm(), 1e-14);
  EXPECT_LT((F - rotation_of(F)).norm(), 1e-14);
  EXPECT_LT(std::abs(VolumeConstraint::value(F)), 1e-14);
}

TEST(SolidMaterials, PsdProjectionKeepsPsdPartAndRemovesNegative) {
  const Mat3 B = rest_inverse();
  const Real V = rest_volume();
  std::array<Vec3, 4> x = rest_tet;
  for (auto& p : x) p *= 0.6;  // strongly compressed StVK: indefinite Hessian
  const Mat12 H = TetElement<StVK>::hessian(x, B, V, lame);
  Eigen::SelfAdjointEigenSolver<Mat12> before(H);
  ASSERT_LT(before.eigenvalues().minCoeff(), -1e-6) << "test needs an indefinite Hessian";
  const Mat12 P = project_psd(H);
  Eigen::SelfAdjointEigenSolver<Mat12> after(P);
  EXPECT_GT(after.eigenvalues().minCoeff(), -1e-9 * before.eigenvalues().cwiseAbs().maxCoeff());
  // The positive eigen-directions are untouched.
  for (int i = 0; i < 12; ++i)
    if (before.eigenvalues()[i] > 0) {
      const Vec12 v = before.eigenvectors().col(i);
      EXPECT_NEAR(v.dot(P * v), before.eigenvalues()[i], 1e-8 * before.eigenvalues().cwiseAbs().maxCoeff());
    }
}

// dC/dx of the constraint forms against finite differences of C.
TEST(TetConstraints, StvkJacobian) {
  const Mat3 B = rest_inverse();
  const auto b = shape_gradients(B);
  const Eigen::VectorXd q = flatten(deformed(7));
  auto c = [&](const Eigen::VectorXd& y) -> Eigen::VectorXd {
    return StvkConstraint::value(deformation_gradient(unflatten(y), B));
  };
  const Mat3 F = deformation_gradient(unflatten(q), B);
  Eigen::MatrixXd J(6, 12);
  for (int k = 0; k < 4; ++k) J.block<6, 3>(0, 3 * k) = StvkConstraint::jacobian(F, b[k]);
  test::expect_jacobian_matches(c, J, q, 1e-6);
}

// grad C^T lambda (tet_constraint_force) against finite differences of lambda . C(x), for
// every material's constraint set, and 1/2 C^T alpha^-1 C = V psi + const.
TEST(TetConstraints, ForcesAndEnergiesOfTheConstraintForms) {
  const Mat3 B = rest_inverse();
  const Real V = rest_volume();
  const Eigen::VectorXd q = flatten(deformed(9, 0.1));
  for (SolidMaterial m : {SolidMaterial::stvk, SolidMaterial::neo_hookean, SolidMaterial::corotated}) {
    const int n = tet_lambda_stride(m);
    std::vector<Real> lambda(n);
    for (int i = 0; i < n; ++i) lambda[i] = 0.3 + 0.1 * i;
    // lambda . C(x), with C assembled the same way the force uses it.
    auto lambda_dot_c = [&](const Eigen::VectorXd& y) {
      const Mat3 F = deformation_gradient(unflatten(y), B);
      switch (m) {
        case SolidMaterial::stvk: return Eigen::Map<const Vec6>(lambda.data()).dot(StvkConstraint::value(F));
        case SolidMaterial::neo_hookean:
          return lambda[0] * NeoHookeanRows::deviatoric(F, lame, nullptr) + lambda[1] * (F.determinant() - 1);
        case SolidMaterial::corotated: {
          // R held at its value at q: the constraint gradient is taken with R fixed.
          const Mat3 R = rotation_of(deformation_gradient(unflatten(q), B));
          return (Eigen::Map<const Mat3>(lambda.data()).array() * (F - R).array()).sum() +
                 lambda[9] * ((R.transpose() * F).trace() - 3);
        }
      }
      return 0.0;
    };
    std::array<Vec3, 4> f;
    Real r2 = 0;
    tet_constraint_force(m, unflatten(q), B, V, lame, 0.0, lambda.data(), f, r2);
    test::expect_gradient_matches(lambda_dot_c, flatten(f), q, 1e-6);
  }
  // Energies: 1/2 C^T alpha^-1 C = V psi exactly, for StVK and neo-Hookean (no constant: both
  // neo-Hookean rows are zero at rest).
  const Mat3 F = deformation_gradient(unflatten(q), B);
  const Vec6 c = StvkConstraint::value(F);
  const Mat6 alpha = StvkConstraint::inverse_stiffness(lame) / V;
  EXPECT_NEAR(0.5 * c.dot(alpha.inverse() * c), V * StVK::psi(F, lame), 1e-9 * V * StVK::psi(F, lame));
  const Real cd = NeoHookeanRows::deviatoric(F, lame, nullptr), ch = F.determinant() - 1;
  const Real constraint_energy = 0.5 * cd * cd * lame.mu * V + 0.5 * ch * ch * NeoHookeanRows::hydrostatic_modulus(lame) * V;
  EXPECT_NEAR(constraint_energy, V * NeoHookean::psi(F, lame), 1e-9 * constraint_energy);
}

// The neo-Hookean rows (NeoHookeanRows): zero with zero gradient on rotations, f_s >= 0 for
// nu >= 0 on random and strongly compressed or inverted F, the rows' energy equal to psi for
// every Poisson's ratio (nu < 0 too, where f_s > 0), the cancellation-free J - 1 and f_s equal
// to their direct forms, and the gradient of C_D against central differences.
TEST(TetConstraints, NeoHookeanRowsAreZeroAtRestAndSumToPsi) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<Real> u(-1, 1);
  for (Real nu : {0.0, 0.3, 0.45, 0.499, -0.5}) {
    Lame l = Lame::from_young_poisson(1e6, nu);
    l.lambda += l.mu;  // the model's lambda for neo-Hookean (build_model.cpp)
    const Real s = NeoHookeanRows::deviatoric_share(l), kappa = NeoHookeanRows::hydrostatic_modulus(l);
    EXPECT_EQ(s, nu >= 0 ? 1.0 : l.lambda / l.mu) << nu;
    for (int trial = 0; trial < 50; ++trial) {
      const Mat3 R = Eigen::AngleAxisd(3 * u(rng), Vec3(u(rng), u(rng), u(rng)).normalized()).toRotationMatrix();
      Mat3 dC;
      EXPECT_LT(NeoHookeanRows::deviatoric(R, l, &dC), 1e-7) << nu;  // sqrt of round-off
      EXPECT_LT(std::abs(NeoHookeanRows::volume_change(R)), 1e-14);
      // Random F (trial < 25), strongly compressed or inverted (trial >= 25).
      Mat3 F;
      for (int k = 0; k < 9; ++k) F.data()[k] = u(rng);
      if (trial < 25) F = R + Real(0.5) * F;
      else F = Real(0.3) * F;
      const Real f = NeoHookeanRows::deviatoric_square(F, s, nullptr);
      const Real j1 = F.determinant() - 1;
      EXPECT_NEAR(f, F.squaredNorm() - 3 - 2 * j1 + s * j1 * j1, 1e-12 * (1 + F.squaredNorm())) << nu;
      EXPECT_NEAR(NeoHookeanRows::volume_change(F), j1, 1e-13 * (1 + std::abs(j1)));
      if (nu >= 0) EXPECT_GE(f, -1e-14) << nu << "\n" << F;
      if (f <= 0) continue;
      const Real cd = NeoHookeanRows::deviatoric(F, l, nullptr);
      const Real energy = 0.5 * l.mu * cd * cd + 0.5 * kappa * j1 * j1;
      EXPECT_NEAR(energy, NeoHookean::psi(F, l), 1e-10 * (l.mu + l.lambda) * (1 + F.squaredNorm())) << nu;
      if (f < 1e-3) continue;  // FD across the cone's tip is not meaningful
      const Eigen::VectorXd f0 = Eigen::Map<const Eigen::VectorXd>(F.data(), 9);
      auto row = [&](const Eigen::VectorXd& v) { return NeoHookeanRows::deviatoric(Eigen::Map<const Mat3>(v.data()), l, nullptr); };
      NeoHookeanRows::deviatoric(F, l, &dC);
      test::expect_gradient_matches(row, Eigen::Map<const Eigen::VectorXd>(dC.data(), 9), f0, 1e-6);
    }
  }
}

// d2(det F)/dx dx (stable-constrained's geometric stiffness of a volume constraint) against
// central differences of grad det F = cof(F) b_a.
TEST(TetConstraints, DeterminantHessianMatchesFiniteDifferences) {
  const Mat3 B = rest_inverse();
  const auto b = shape_gradients(B);
  for (unsigned seed = 1; seed <= 3; ++seed) {
    const Eigen::VectorXd q = flatten(deformed(seed, 0.3));
    auto gradient = [&](const Eigen::VectorXd& y) -> Eigen::VectorXd {
      const Mat3 C = cofactor(deformation_gradient(unflatten(y), B));
      Eigen::VectorXd g(12);
      for (int a = 0; a < 4; ++a) g.segment<3>(3 * a) = C * b[a];
      return g;
    };
    const Mat3 F = deformation_gradient(unflatten(q), B);
    Eigen::MatrixXd H(12, 12);
    for (int a = 0; a < 4; ++a)
      for (int c = 0; c < 4; ++c) H.block<3, 3>(3 * a, 3 * c) = det_hessian_block(F, b[a], b[c]);
    test::expect_jacobian_matches(gradient, H, q, 1e-7);
  }
}

// VBD's vertex block: the diagonal 3 x 3 blocks of the (FD-checked) element Hessian.
TEST(SolidMaterials, VertexHessianIsTheDiagonalBlock) {
  const Mat3 B = rest_inverse();
  const Real V = rest_volume();
  const auto x = deformed(2);
  auto check = [&](auto material) {
    using M = TetElement<decltype(material)>;
    const Mat12 H = M::hessian(x, B, V, lame);
    for (int a = 0; a < 4; ++a)
      EXPECT_LT((M::vertex_hessian(x, B, V, lame, a) - H.block<3, 3>(3 * a, 3 * a)).norm(), 1e-12 * H.norm()) << a;
  };
  check(StVK{});
  check(NeoHookean{});
  check(Corotated{});
}

// The frame writers colour solids by the stress P(F) itself (docs/formats.md), so check
// P = dpsi/dF directly, entry by entry, not only through the element gradient V P b_k.
TEST(SolidMaterials, FirstPiolaIsTheDerivativeOfTheEnergyDensity) {
  auto check = [&](auto material) {
    using M = decltype(material);
    for (unsigned seed = 1; seed <= 3; ++seed) {
      const Mat3 F0 = deformation_gradient(deformed(seed), rest_inverse());
      const Eigen::VectorXd f0 = Eigen::Map<const Eigen::VectorXd>(F0.data(), 9);
      auto psi = [&](const Eigen::VectorXd& f) { return M::psi(Eigen::Map<const Mat3>(f.data()), lame); };
      const Mat3 P = M::stress(F0, lame);
      test::expect_gradient_matches(psi, Eigen::Map<const Eigen::VectorXd>(P.data(), 9), f0, 1e-6);
    }
  };
  check(StVK{});
  check(NeoHookean{});
  check(Corotated{});
}

TEST(SolidMaterials, VonMisesOfUniaxialShearAndPressure) {
  // Uniaxial stress: sigma_vm = |sigma_11|; pure shear tau: sqrt(3) tau; pressure: 0.
  EXPECT_NEAR(von_mises(Vec3(-7, 0, 0).asDiagonal()), 7.0, 1e-14);
  Mat3 shear = Mat3::Zero();
  shear(0, 1) = shear(1, 0) = 2;
  EXPECT_NEAR(von_mises(shear), 2 * std::sqrt(3.0), 1e-14);
  EXPECT_NEAR(von_mises(3.5 * Mat3::Identity()), 0.0, 1e-14);
  // Invariant under rotation: it depends on the principal stresses only.
  const Mat3 R = Eigen::AngleAxisd(0.8, Vec3(1, -2, 0.5).normalized()).toRotationMatrix();
  const Mat3 s = Vec3(3, -1, 0.5).asDiagonal();
  EXPECT_NEAR(von_mises(R * s * R.transpose()), von_mises(s), 1e-13);
}

// F = diag(a, 1, 1) (a stretch along x with the sides held): the Cauchy stress of each law in
// closed form, sigma = P F^T / a with P F^T diagonal.
TEST(SolidMaterials, CauchyStressOfAStretchAlongX) {
  const Real a = 1.3, mu = lame.mu, lam = lame.lambda;
  const Mat3 F = Vec3(a, 1, 1).asDiagonal();
  // Stable neo-Hookean: P F^T = mu F F^T + lambda (J - gamma) J I.
  const Real g = NeoHookean::gamma(lame);
  const Vec3 nh = (Vec3(mu * a * a, mu, mu) + Vec3::Constant(lam * (a - g) * a)) / a;
  // StVK: e = (a^2 - 1)/2, S = diag(2 mu e + lambda e, lambda e, lambda e), P F^T = F S F^T.
  const Real e = (a * a - 1) / 2;
  const Vec3 stvk = Vec3(a * a * (2 * mu + lam) * e, lam * e, lam * e) / a;
  // Corotated (R = I): P = 2 mu (F - I) + lambda (a - 1) I.
  const Vec3 corot = Vec3(2 * mu * (a - 1) * a + lam * (a - 1) * a, lam * (a - 1), lam * (a - 1)) / a;
  auto expect = [&](const Mat3& sigma, const Vec3& want, const char* name) {
    EXPECT_LT((sigma - Mat3(want.asDiagonal())).norm(), 1e-12 * want.norm()) << name << "\n" << sigma;
    EXPECT_NEAR(von_mises(sigma), std::abs(want[0] - want[1]), 1e-12 * want.norm()) << name;
  };
  expect(cauchy_stress(NeoHookean::stress(F, lame), F), nh, "neo-Hookean");
  expect(cauchy_stress(StVK::stress(F, lame), F), stvk, "StVK");
  expect(cauchy_stress(Corotated::stress(F, lame), F), corot, "corotated");
  // neo-Hookean's pressure term drops out of the deviator: sigma_vm = mu |a^2 - 1| / a.
  EXPECT_NEAR(von_mises(cauchy_stress(NeoHookean::stress(F, lame), F)), mu * (a * a - 1) / a, 1e-12 * mu);
}
