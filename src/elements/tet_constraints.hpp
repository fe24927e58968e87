#pragma once
// Tetrahedral energies written as compliant constraints (METHODS.md section 2), each with
// 1/2 C^T alpha^-1 C = V psi (+ a constant), projected by XPBD (Macklin et al. 2016, eq. 18;
// a vector constraint solves its small block system):
//   StVK         C = Voigt(E) = (e00, e11, e22, 2e12, 2e02, 2e01),  alpha = (V K)^-1 (6 x 6)
//   neo-Hookean  C_D = sqrt(f_s(F)), alpha_D = 1/(mu V);  C_H = det F - 1, alpha_H = 1/((lambda - s mu) V)
//                with f_s = |F|^2 - 3 - 2 (J - 1) + s (J - 1)^2 and s = min(1, lambda/mu): both rows
//                are zero at rest (NeoHookeanRows below), projected one after the other; lambda
//                here is lambda_Lame + mu (build_model.cpp)
//   corotated    C_dev = F - R (9 rows, R fixed while projecting), alpha = 1/(2 mu V);
//                C_vol = tr(R^T F) - 3, alpha = 1/(lambda V)   (dpsi/dF is exact with R fixed;
//                absent at lambda = 0, nu = 0)
//   volume       C = det F - 1, alpha = volume_compliance / V
// Each projection writes dx (unscaled) and adds to the element's multipliers `lambda`.
#include "elements/tet.hpp"

#include <algorithm>

namespace taut::elements {

using Vec6 = Eigen::Matrix<Real, 6, 1>;
using Mat6 = Eigen::Matrix<Real, 6, 6>;

/// Number of multipliers per element.
inline int tet_lambda_stride(SolidMaterial m) {
  switch (m) {
    case SolidMaterial::stvk: return 6;
    case SolidMaterial::neo_hookean: return 2;
    case SolidMaterial::corotated: return 10;
  }
  return 0;
}

struct StvkConstraint {
  static Vec6 value(const Mat3& F) {
    const Mat3 E = Real(0.5) * (F.transpose() * F - Mat3::Identity());
    Vec6 c;
    c << E(0, 0), E(1, 1), E(2, 2), 2 * E(1, 2), 2 * E(0, 2), 2 * E(0, 1);
    return c;
  }
  /// dC/dx_k (6 x 3) for node k with shape gradient b.
  static Eigen::Matrix<Real, 6, 3> jacobian(const Mat3& F, const Vec3& b) {
    Eigen::Matrix<Real, 6, 3> J;
    const Vec3 f0 = F.col(0), f1 = F.col(1), f2 = F.col(2);
    J.row(0) = b[0] * f0.transpose();
    J.row(1) = b[1] * f1.transpose();
    J.row(2) = b[2] * f2.transpose();
    J.row(3) = (b[1] * f2 + b[2] * f1).transpose();
    J.row(4) = (b[0] * f2 + b[2] * f0).transpose();
    J.row(5) = (b[0] * f1 + b[1] * f0).transpose();
    return J;
  }
  /// K^-1 for the Voigt strain of an isotropic material: normal block (1/Y)[1 -nu -nu; ...],
  /// shear 1/mu.
  static Mat6 inverse_stiffness(Lame l) {
    const Real young = l.mu * (3 * l.lambda + 2 * l.mu) / (l.lambda + l.mu);
    const Real nu = l.lambda / (2 * (l.lambda + l.mu));
    Mat6 k = Mat6::Zero();
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) k(i, j) = (i == j ? 1 : -nu) / young;
    for (int i = 3; i < 6; ++i) k(i, i) = 1 / l.mu;
    return k;
  }
  static void project(const std::array<Vec3, 4>& x, const Real* w, const Mat3& B, Real volume, Lame l,
                      Real inv_h2, Real* lambda, Real scale, std::array<Vec3, 4>& dx) {
    const auto b = shape_gradients(B);
    const Mat3 F = deformation_gradient(x, B);
    const Vec6 c = value(F);
    Eigen::Matrix<Real, 6, 3> J[4];
    Mat6 A = inverse_stiffness(l) * (inv_h2 / volume);  // alpha~
    Eigen::Map<Vec6> lam(lambda);
    const Vec6 rhs = -c - A * lam;
    for (int k = 0; k < 4; ++k) {
      J[k] = jacobian(F, b[k]);
      A += w[k] * J[k] * J[k].transpose();
    }
    Eigen::LDLT<Mat6> ldlt(A);
    Vec6 dl = scale * ldlt.solve(rhs);
    if (ldlt.info() != Eigen::Success || !dl.allFinite()) dl.setZero();
    lam += dl;
    for (int k = 0; k < 4; ++k) dx[k] = w[k] * J[k].transpose() * dl;
  }
};

// One scalar constraint with gradients g_k: the XPBD update, applied to x in place.
// `scale` is the scheme's factor on dlambda (PBD stiffness, relaxation, Jacobi valence).
inline Real project_scalar(std::array<Vec3, 4>& x, const Real* w, const std::array<Vec3, 4>& g, Real c,
                           Real alpha_tilde, Real& lambda, Real scale) {
  Real denom = alpha_tilde;
  for (int k = 0; k < 4; ++k) denom += w[k] * g[k].squaredNorm();
  if (!(denom > 1e-300)) return 0;
  const Real dl = scale * (-c - alpha_tilde * lambda) / denom;
  lambda += dl;
  for (int k = 0; k < 4; ++k) x[k] += (w[k] * dl) * g[k];
  return dl;
}

// Stable neo-Hookean (tet.hpp) as two rows that are both zero at rest. Macklin & Mueller 2021
// project C = |F| and C = det F - gamma: neither is zero at rest, the rest is held only by
// multipliers whose forces cancel, and XPBD's local step (which drops lambda grad^2 C, here as
// large as the elastic stiffness) amplifies round-off until the body drifts (issue 12). Here
//   V psi = 1/2 mu V f_s(F) + 1/2 (lambda - s mu) V (J - 1)^2,
//   f_s(F) = |F|^2 - 3 - 2 (J - 1) + s (J - 1)^2,  s = min(1, lambda/mu),
// an identity for psi = mu/2 (|F|^2 - 3) - mu (J - 1) + lambda/2 (J - 1)^2. For s = 1 (nu >= 0),
// f_1 >= 3 |J|^(2/3) + (J - 2)^2 - 4 >= 0 for every F (|F|^2 >= 3 |J|^(2/3)), zero exactly on
// rotations (and at F = 0), with Hessian 2|sym H|^2 at rest, H = F - I: C_D = sqrt(f_s) is a
// convex cone about each rotation, so the linearised projection undershoots and never
// amplifies. For nu < 0 (s = lambda/mu in (1/3, 1)) f_s is negative only under extreme
// compression (J below about 0.3 at nu = -0.5, where psi itself is negative); the row carries
// no force there. f_s and its gradient are evaluated in H so that nothing cancels at rest.
struct NeoHookeanRows {
  static Real deviatoric_share(Lame l) { return std::min(Real(1), l.lambda / l.mu); }
  /// The hydrostatic row's modulus lambda - s mu: lambda_Lame for nu >= 0, 0 (no row) below.
  static Real hydrostatic_modulus(Lame l) { return std::max(Real(0), l.lambda - deviatoric_share(l) * l.mu); }
  /// J - 1 = tr H + I2(H) + det H, exact without the cancellation of det F - 1 near rest.
  static Real volume_change(const Mat3& F) {
    const Mat3 H = F - Mat3::Identity();
    const Real tr = H.trace();
    return tr + Real(0.5) * (tr * tr - (H * H).trace()) + H.determinant();
  }
  /// f_s = |H|^2 - 2 I2(H) - 2 det H + s (J - 1)^2, and df_s/dF = 2 (F - cof F) + 2 s (J - 1) cof F
  /// with F - cof F = H + H^T - tr H I - cof H (cof(I + H) = I + tr H I - H^T + cof H).
  static Real deviatoric_square(const Mat3& F, Real s, Mat3* gradient) {
    const Mat3 H = F - Mat3::Identity();
    const Real tr = H.trace(), i2 = Real(0.5) * (tr * tr - (H * H).trace()), det = H.determinant();
    const Real j1 = tr + i2 + det;
    if (gradient) {
      const Mat3 cof_h = cofactor(H);
      *gradient = 2 * (H + H.transpose() - tr * Mat3::Identity() - cof_h) + (2 * s * j1) * cofactor(F);
    }
    return H.squaredNorm() - 2 * i2 - 2 * det + s * j1 * j1;
  }
  /// C_D = sqrt(max(f_s, 0)) and its gradient df_s/dF / (2 C_D) (zero where C_D is).
  static Real deviatoric(const Mat3& F, Lame l, Mat3* gradient) {
    Mat3 df;
    const Real f = deviatoric_square(F, deviatoric_share(l), gradient ? &df : nullptr);
    if (!(f > 0)) {
      if (gradient) gradient->setZero();
      return 0;
    }
    const Real c = std::sqrt(f);
    if (gradient) *gradient = df / (2 * c);
    return c;
  }
};

struct NeoHookeanConstraints {
  static void project(const std::array<Vec3, 4>& x0, const Real* w, const Mat3& B, Real volume, Lame l,
                      Real inv_h2, Real* lambda, Real scale, std::array<Vec3, 4>& dx) {
    const auto b = shape_gradients(B);
    std::array<Vec3, 4> x = x0, g;
    // Deviatoric row, then hydrostatic (none when its modulus is zero: nu <= 0).
    Mat3 F = deformation_gradient(x, B), dC;
    const Real cd = NeoHookeanRows::deviatoric(F, l, &dC);
    if (cd > 0) {
      for (int k = 0; k < 4; ++k) g[k] = dC * b[k];
      project_scalar(x, w, g, cd, inv_h2 / (l.mu * volume), lambda[0], scale);
    }
    const Real kappa = NeoHookeanRows::hydrostatic_modulus(l);
    if (kappa > 0) {
      F = deformation_gradient(x, B);
      const Mat3 C = cofactor(F);
      for (int k = 0; k < 4; ++k) g[k] = C * b[k];
      project_scalar(x, w, g, NeoHookeanRows::volume_change(F), inv_h2 / (kappa * volume), lambda[1], scale);
    }
    for (int k = 0; k < 4; ++k) dx[k] = x[k] - x0[k];
  }
};

struct CorotatedConstraints {
  static void project(const std::array<Vec3, 4>& x0, const Real* w, const Mat3& B, Real volume, Lame l,
                      Real inv_h2, Real* lambda, Real scale, std::array<Vec3, 4>& dx) {
    const auto b = shape_gradients(B);
    std::array<Vec3, 4> x = x0;
    Mat3 F = deformation_gradient(x, B);
    const Mat3 R = rotation_of(F);
    // Deviatoric rows: dC_i/dx_k = e_i b_k^T, so the block is G (x) I with G = sum w_k b_k b_k^T
    // and all three rows share one 3 x 3 solve.
    const Real at = inv_h2 / (2 * l.mu * volume);
    Mat3 G = at * Mat3::Identity();
    for (int k = 0; k < 4; ++k) G += w[k] * b[k] * b[k].transpose();
    Eigen::Map<Mat3> Lambda(lambda);  // rows: the multipliers of rows of F - R
    const Mat3 rhs = -(F - R) - at * Lambda;
    const Mat3 dL = scale * (rhs * G.inverse());  // G symmetric
    if (dL.allFinite()) {
      Lambda += dL;
      for (int k = 0; k < 4; ++k) x[k] += w[k] * (dL * b[k]);
    }
    // Volume row, R kept: C = tr(R^T F) - 3, dC/dx_k = R b_k.
    F = deformation_gradient(x, B);
    std::array<Vec3, 4> g;
    for (int k = 0; k < 4; ++k) g[k] = R * b[k];
    // lambda = 0 (nu = 0) is infinite compliance: the row carries no force and is not projected.
    if (l.lambda != 0)
      project_scalar(x, w, g, (R.transpose() * F).trace() - 3, inv_h2 / (l.lambda * volume), lambda[9], scale);
    for (int k = 0; k < 4; ++k) dx[k] = x[k] - x0[k];
  }
};

struct VolumeConstraint {
  static Real value(const Mat3& F) { return F.determinant() - 1; }
  /// grad_k C = cof(F) b_k (d det F / dF = cof F).
  static std::array<Vec3, 4> gradient(const Mat3& F, const Mat3& B) {
    const auto b = shape_gradients(B);
    const Mat3 C = cofactor(F);
    std::array<Vec3, 4> g;
    for (int k = 0; k < 4; ++k) g[k] = C * b[k];
    return g;
  }
  static void project(const std::array<Vec3, 4>& x0, const Real* w, const Mat3& B, Real alpha_tilde, Real& lambda,
                      Real scale, std::array<Vec3, 4>& dx) {
    std::array<Vec3, 4> x = x0;
    const Mat3 F = deformation_gradient(x, B);
    project_scalar(x, w, gradient(F, B), value(F), alpha_tilde, lambda, scale);
    for (int k = 0; k < 4; ++k) dx[k] = x[k] - x0[k];
  }
};

/// grad C^T lambda per node (the multipliers' force times h^2) and |C + alpha~ lambda|^2 of one
/// element, for residuals and the primal restore.
inline void tet_constraint_force(SolidMaterial m, const std::array<Vec3, 4>& x, const Mat3& B, Real volume, Lame l,
                                 Real inv_h2, const Real* lambda, std::array<Vec3, 4>& f, Real& residual2) {
  const auto b = shape_gradients(B);
  const Mat3 F = deformation_gradient(x, B);
  switch (m) {
    case SolidMaterial::stvk: {
      Eigen::Map<const Vec6> lam(lambda);
      for (int k = 0; k < 4; ++k) f[k] = StvkConstraint::jacobian(F, b[k]).transpose() * lam;
      residual2 = (StvkConstraint::value(F) + StvkConstraint::inverse_stiffness(l) * (inv_h2 / volume) * lam).squaredNorm();
      break;
    }
    case SolidMaterial::neo_hookean: {
      Mat3 dC;
      const Real cd = NeoHookeanRows::deviatoric(F, l, &dC);
      const Real kappa = NeoHookeanRows::hydrostatic_modulus(l);
      const Mat3 C = cofactor(F);
      for (int k = 0; k < 4; ++k) f[k] = lambda[0] * (dC * b[k]) + lambda[1] * (C * b[k]);
      const Real rd = cd + inv_h2 / (l.mu * volume) * lambda[0];
      residual2 = rd * rd;
      if (kappa > 0) {  // nu <= 0: no hydrostatic row (NeoHookeanConstraints)
        const Real rh = NeoHookeanRows::volume_change(F) + inv_h2 / (kappa * volume) * lambda[1];
        residual2 += rh * rh;
      }
      break;
    }
    case SolidMaterial::corotated: {
      const Mat3 R = rotation_of(F);
      Eigen::Map<const Mat3> Lambda(lambda);
      for (int k = 0; k < 4; ++k) f[k] = Lambda * b[k] + lambda[9] * (R * b[k]);
      residual2 = ((F - R) + inv_h2 / (2 * l.mu * volume) * Lambda).squaredNorm();
      if (l.lambda != 0) {  // nu = 0: no volume row (CorotatedConstraints)
        const Real rv = (R.transpose() * F).trace() - 3 + inv_h2 / (l.lambda * volume) * lambda[9];
        residual2 += rv * rv;
      }
      break;
    }
  }
}

}  // namespace taut::elements
