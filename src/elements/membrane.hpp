#pragma once
// Triangle membrane, St. Venant-Kirchhoff in plane stress: the cloth alternative to stretch
// springs, with a Poisson's ratio (METHODS.md section 2 restricted to a surface; Volino et al.
// 2009, "A simple approach to nonlinear tensile stiffness for accurate cloth simulation").
//   rest:  B = Dm^-1, Dm = [X1-X0, X2-X0] in an orthonormal frame of the rest triangle (2 x 2),
//          A = |det Dm| / 2, thickness t
//   F = Ds B = sum_k x_k b_k^T (3 x 2),  b_k = B^T e_k (k = 1, 2),  b_0 = -(b_1 + b_2)
//   E = 1/2 (F^T F - I) (2 x 2 Green strain)
//   psi = mu |E|^2 + lambda/2 tr(E)^2,  lambda the plane-stress value 2 mu lambda3 / (lambda3 + 2 mu)
//       = Y nu / (1 - nu^2)  (sigma_33 = 0 eliminates e_33 from the 3-D StVK law)
//   energy A t psi;  dE/dx_k = A t F S b_k with S = 2 mu E + lambda tr(E) I
// As a compliant constraint (XPBD, one 3 x 3 block): C = (e00, e11, 2 e01) (Voigt), and
// A t psi = 1/2 C^T alpha^-1 C with alpha = (A t K)^-1, K = [[l+2m, l, 0], [l, l+2m, 0], [0, 0, m]].
#include "elements/tet.hpp"

namespace taut::elements {

using Vec2 = Eigen::Matrix<Real, 2, 1>;
using Mat2 = Eigen::Matrix<Real, 2, 2>;
using Mat32 = Eigen::Matrix<Real, 3, 2>;
using Vec9 = Eigen::Matrix<Real, 9, 1>;

struct Membrane {
  /// Plane-stress Lame parameters from Young's modulus and Poisson's ratio.
  static Lame plane_stress(Real young, Real poisson) {
    return {young / (2 * (1 + poisson)), young * poisson / (1 - poisson * poisson)};
  }
  /// Dm^-1 of the rest triangle in its own frame (u along X1 - X0); `area` gets A.
  static Mat2 rest_inverse(const Vec3& X0, const Vec3& X1, const Vec3& X2, Real& area) {
    const Vec3 e1 = X1 - X0, e2 = X2 - X0;
    const Vec3 u = e1.normalized();
    const Vec3 v = (e2 - e2.dot(u) * u).normalized();
    Mat2 Dm;
    Dm << e1.dot(u), e2.dot(u), Real(0), e2.dot(v);
    area = Real(0.5) * std::abs(Dm.determinant());
    return Dm.inverse();
  }
  /// B from its column-major storage in MembraneBatch.
  static Mat2 rest_matrix(const std::array<Real, 4>& stored) { return Eigen::Map<const Mat2>(stored.data()); }
  static std::array<Vec2, 3> shape_gradients(const Mat2& B) {
    std::array<Vec2, 3> b;
    b[1] = B.row(0).transpose();
    b[2] = B.row(1).transpose();
    b[0] = -(b[1] + b[2]);
    return b;
  }
  static Mat32 deformation_gradient(const std::array<Vec3, 3>& x, const Mat2& B) {
    Mat32 Ds;
    Ds << x[1] - x[0], x[2] - x[0];
    return Ds * B;
  }
  static Mat2 green_strain(const Mat32& F) { return Real(0.5) * (F.transpose() * F - Mat2::Identity()); }
  static Real psi(const Mat32& F, Lame l) {
    const Mat2 E = green_strain(F);
    const Real tr = E.trace();
    return l.mu * E.squaredNorm() + Real(0.5) * l.lambda * tr * tr;
  }
  /// Second Piola-Kirchhoff stress S = 2 mu E + lambda tr(E) I (first: P = F S).
  static Mat2 second_piola(const Mat32& F, Lame l) {
    const Mat2 E = green_strain(F);
    return 2 * l.mu * E + l.lambda * E.trace() * Mat2::Identity();
  }

  /// A t psi(F); `measure` = A t.
  static Real energy(const std::array<Vec3, 3>& x, const Mat2& B, Real measure, Lame l) {
    return measure * psi(deformation_gradient(x, B), l);
  }
  /// dE/dx (9: node 0 xyz, node 1 xyz, node 2 xyz).
  static Vec9 gradient(const std::array<Vec3, 3>& x, const Mat2& B, Real measure, Lame l) {
    const Mat32 F = deformation_gradient(x, B);
    const Mat32 P = F * second_piola(F, l);
    const auto b = shape_gradients(B);
    Vec9 g;
    for (int k = 0; k < 3; ++k) g.segment<3>(3 * k) = measure * P * b[k];
    return g;
  }
  /// d2E/dx_k dx_l = A t [ (b_k^T S b_l) I + mu (F b_l)(F b_k)^T + mu (b_k . b_l) F F^T
  ///                       + lambda (F b_k)(F b_l)^T ]   (differentiating P b_k = F S b_k).
  static Mat9 hessian(const std::array<Vec3, 3>& x, const Mat2& B, Real measure, Lame l) {
    const Mat32 F = deformation_gradient(x, B);
    const Mat2 S = second_piola(F, l);
    const auto b = shape_gradients(B);
    const Mat3 FFt = F * F.transpose();
    std::array<Vec3, 3> Fb;
    for (int k = 0; k < 3; ++k) Fb[k] = F * b[k];
    Mat9 H;
    for (int k = 0; k < 3; ++k)
      for (int m = 0; m < 3; ++m)
        H.block<3, 3>(3 * k, 3 * m) =
            measure * (b[k].dot(S * b[m]) * Mat3::Identity() + l.mu * Fb[m] * Fb[k].transpose() +
                       l.mu * b[k].dot(b[m]) * FFt + l.lambda * Fb[k] * Fb[m].transpose());
    return Real(0.5) * (H + H.transpose());
  }

  // --- The same energy as a compliant constraint (XPBD). ---
  /// C = (e00, e11, 2 e01).
  static Vec3 value(const Mat32& F) {
    const Mat2 E = green_strain(F);
    return Vec3(E(0, 0), E(1, 1), 2 * E(0, 1));
  }
  /// dC/dx_k (3 x 3) for node k with shape gradient b.
  static Mat3 jacobian(const Mat32& F, const Vec2& b) {
    const Vec3 f0 = F.col(0), f1 = F.col(1);
    Mat3 J;
    J.row(0) = b[0] * f0.transpose();
    J.row(1) = b[1] * f1.transpose();
    J.row(2) = (b[0] * f1 + b[1] * f0).transpose();
    return J;
  }
  /// K^-1: normal block (1/Y)[[1, -nu], [-nu, 1]] in plane stress, shear 1/mu.
  static Mat3 inverse_stiffness(Lame l) {
    const Real a = l.lambda + 2 * l.mu, c = l.lambda;
    Mat3 k = Mat3::Zero();
    k(0, 0) = k(1, 1) = a / (a * a - c * c);
    k(0, 1) = k(1, 0) = -c / (a * a - c * c);
    k(2, 2) = 1 / l.mu;
    return k;
  }
  /// One XPBD block projection (Macklin et al. 2016, eq. 18 for a 3-row constraint):
  /// (J W J^T + alpha~) dlambda = -C - alpha~ lambda; dx_k = w_k J_k^T dlambda (written to dx).
  /// `scale` is the scheme's factor on dlambda.
  static void project(const std::array<Vec3, 3>& x, const Real* w, const Mat2& B, Real measure, Lame l, Real inv_h2,
                      Real* lambda, Real scale, std::array<Vec3, 3>& dx) {
    const auto b = shape_gradients(B);
    const Mat32 F = deformation_gradient(x, B);
    Mat3 A = inverse_stiffness(l) * (inv_h2 / measure);  // alpha~
    Eigen::Map<Vec3> lam(lambda);
    const Vec3 rhs = -value(F) - A * lam;
    Mat3 J[3];
    for (int k = 0; k < 3; ++k) {
      J[k] = jacobian(F, b[k]);
      A += w[k] * J[k] * J[k].transpose();
    }
    Eigen::LDLT<Mat3> ldlt(A);
    Vec3 dl = scale * ldlt.solve(rhs);
    if (ldlt.info() != Eigen::Success || !dl.allFinite()) dl.setZero();
    lam += dl;
    for (int k = 0; k < 3; ++k) dx[k] = w[k] * J[k].transpose() * dl;
  }
  /// grad C^T lambda per node and |C + alpha~ lambda|^2 (residuals, primal restore).
  static void constraint_force(const std::array<Vec3, 3>& x, const Mat2& B, Real measure, Lame l, Real inv_h2,
                               const Real* lambda, std::array<Vec3, 3>& f, Real& residual2) {
    const auto b = shape_gradients(B);
    const Mat32 F = deformation_gradient(x, B);
    Eigen::Map<const Vec3> lam(lambda);
    for (int k = 0; k < 3; ++k) f[k] = jacobian(F, b[k]).transpose() * lam;
    residual2 = (value(F) + inverse_stiffness(l) * (inv_h2 / measure) * lam).squaredNorm();
  }
};

}  // namespace taut::elements
