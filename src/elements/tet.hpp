#pragma once
// Linear tetrahedra: deformation gradient, hyperelastic energy densities and their element
// energy, gradient and Hessian (one definition for XPBD's constraints and for Newton-type solvers).
//   rest:  B = Dm^-1, Dm = [X1-X0, X2-X0, X3-X0], V = det(Dm)/6 > 0
//   F = Ds B = sum_k x_k b_k^T,   b_k = B^T e_k (k = 1..3),  b_0 = -(b_1 + b_2 + b_3)
//   E = V psi(F),  dE/dx_k = V P b_k,  d2E/dx_k dx_l = V (b_k^T (x) I) dP/dF (b_l (x) I)
// Lame parameters from Young's modulus Y and Poisson's ratio nu (METHODS.md section 2):
//   mu = Y / (2 (1 + nu)),  lambda = Y nu / ((1 + nu)(1 - 2 nu)).
#include <taut/types.hpp>

#include <Eigen/Dense>

#include <array>
#include <cmath>

namespace taut::elements {

using Mat9 = Eigen::Matrix<Real, 9, 9>;
using Vec12 = Eigen::Matrix<Real, 12, 1>;
using Mat12 = Eigen::Matrix<Real, 12, 12>;

struct Lame {
  Real mu, lambda;
  static Lame from_young_poisson(Real young, Real poisson) {
    return {young / (2 * (1 + poisson)), young * poisson / ((1 + poisson) * (1 - 2 * poisson))};
  }
};

inline Real signed_volume(const Vec3& x0, const Vec3& x1, const Vec3& x2, const Vec3& x3) {
  return (x1 - x0).dot((x2 - x0).cross(x3 - x0)) / 6;
}

/// The shape-function gradients b_0..b_3 of a tetrahedron from B = Dm^-1.
inline std::array<Vec3, 4> shape_gradients(const Mat3& B) {
  std::array<Vec3, 4> b;
  b[1] = B.row(0).transpose();
  b[2] = B.row(1).transpose();
  b[3] = B.row(2).transpose();
  b[0] = -(b[1] + b[2] + b[3]);
  return b;
}

inline Mat3 deformation_gradient(const std::array<Vec3, 4>& x, const Mat3& B) {
  Mat3 Ds;
  Ds << x[1] - x[0], x[2] - x[0], x[3] - x[0];
  return Ds * B;
}

/// dJ/dF for J = det F: the cofactor matrix, columns f1 x f2, f2 x f0, f0 x f1.
inline Mat3 cofactor(const Mat3& F) {
  Mat3 C;
  C << F.col(1).cross(F.col(2)), F.col(2).cross(F.col(0)), F.col(0).cross(F.col(1));
  return C;
}

/// Polar decomposition F = R S with R a rotation (det +1), also for inverted F (SVD with the
/// smallest singular value's sign flipped: Irving et al. 2004).
/// Compiled once, in tet.cpp (with project_psd's 9 x 9 and 12 x 12): inlined, its eigensolver and
/// SVD were expanded at every call, 12 times in each corotated Hessian, in every file that uses
/// a tet, and made those files the slowest of the build (docs/reliability.md, "Time").
Mat3 rotation_of(const Mat3& F);

// Energy densities psi(F), first Piola-Kirchhoff stress P = dpsi/dF and the directional
// derivative dP[dF], for each material.
struct StVK {
  // psi = mu |E|^2 + lambda/2 tr(E)^2,  E = 1/2 (F^T F - I),  P = F (2 mu E + lambda tr(E) I)
  static Real psi(const Mat3& F, Lame l) {
    const Mat3 E = Real(0.5) * (F.transpose() * F - Mat3::Identity());
    return l.mu * E.squaredNorm() + Real(0.5) * l.lambda * E.trace() * E.trace();
  }
  static Mat3 stress(const Mat3& F, Lame l) {
    const Mat3 E = Real(0.5) * (F.transpose() * F - Mat3::Identity());
    return F * (2 * l.mu * E + l.lambda * E.trace() * Mat3::Identity());
  }
  static Mat3 stress_differential(const Mat3& F, const Mat3& dF, Lame l) {
    const Mat3 E = Real(0.5) * (F.transpose() * F - Mat3::Identity());
    const Mat3 dE = Real(0.5) * (dF.transpose() * F + F.transpose() * dF);
    return dF * (2 * l.mu * E + l.lambda * E.trace() * Mat3::Identity()) +
           F * (2 * l.mu * dE + l.lambda * dE.trace() * Mat3::Identity());
  }
};

struct NeoHookean {
  // Stable neo-Hookean without the log term, as in Macklin & Mueller 2021:
  //   psi = mu/2 (tr(F^T F) - 3) + lambda/2 (J - gamma)^2 - mu^2/(2 lambda),  gamma = 1 + mu/lambda
  // (the constant makes psi(I) = 0). Expanded about J = 1 it is
  //   psi = mu/2 (tr(F^T F) - 3) - mu (J - 1) + lambda/2 (J - 1)^2,  P = mu F + (lambda (J - 1) - mu) cof F,
  // the form evaluated here: no division by lambda, and no cancellation of two mu^2/lambda terms.
  // `lambda` is the model's lambda_Lame + mu (build_model.cpp), so lambda >= mu > 0 for nu in (-1, 0.5).
  // Defined for inverted F (J < 0).
  static Real gamma(Lame l) { return 1 + l.mu / l.lambda; }
  static Real psi(const Mat3& F, Lame l) {
    const Real j1 = F.determinant() - 1;
    return Real(0.5) * l.mu * (F.squaredNorm() - 3) - l.mu * j1 + Real(0.5) * l.lambda * j1 * j1;
  }
  static Mat3 stress(const Mat3& F, Lame l) {
    return l.mu * F + (l.lambda * (F.determinant() - 1) - l.mu) * cofactor(F);
  }
  static Mat3 stress_differential(const Mat3& F, const Mat3& dF, Lame l) {
    const Mat3 C = cofactor(F);
    const Real dJ = (C.array() * dF.array()).sum();
    Mat3 dC;
    dC << dF.col(1).cross(F.col(2)) + F.col(1).cross(dF.col(2)), dF.col(2).cross(F.col(0)) + F.col(2).cross(dF.col(0)),
        dF.col(0).cross(F.col(1)) + F.col(0).cross(dF.col(1));
    return l.mu * dF + l.lambda * dJ * C + (l.lambda * (F.determinant() - 1) - l.mu) * dC;
  }
};

struct Corotated {
  // Linear corotated: psi = mu |F - R|^2 + lambda/2 tr(R^T F - I)^2,  P = 2 mu (F - R) + lambda tr(R^T F - I) R
  // (dR/dF drops out of P). dR[dF] = R [w]_x with w = (tr(S) I - S)^-1 axial(R^T dF - dF^T R).
  static Real psi(const Mat3& F, Lame l) {
    const Mat3 R = rotation_of(F);
    const Real t = (R.transpose() * F).trace() - 3;
    return l.mu * (F - R).squaredNorm() + Real(0.5) * l.lambda * t * t;
  }
  static Mat3 stress(const Mat3& F, Lame l) {
    const Mat3 R = rotation_of(F);
    return 2 * l.mu * (F - R) + l.lambda * ((R.transpose() * F).trace() - 3) * R;
  }
  static Mat3 stress_differential(const Mat3& F, const Mat3& dF, Lame l) {
    const Mat3 R = rotation_of(F);
    const Mat3 S = R.transpose() * F;
    const Mat3 A = R.transpose() * dF - dF.transpose() * R;  // skew
    const Vec3 axial(A(2, 1), A(0, 2), A(1, 0));
    const Mat3 M = S.trace() * Mat3::Identity() - S;
    Vec3 w = Vec3::Zero();
    if (std::abs(M.determinant()) > 1e-14) w = M.inverse() * axial;  // singular: degenerate F
    Mat3 W;
    W << 0, -w[2], w[1], w[2], 0, -w[0], -w[1], w[0], 0;
    const Mat3 dR = R * W;
    const Real t = S.trace() - 3;
    const Real dt = (dR.transpose() * F + R.transpose() * dF).trace();
    return 2 * l.mu * (dF - dR) + l.lambda * (dt * R + t * dR);
  }
};

/// Cauchy (true) stress sigma = P F^T / J, J = det F > 0 (Bonet & Wood 2008, eq. 5.9).
inline Mat3 cauchy_stress(const Mat3& P, const Mat3& F) { return P * F.transpose() / F.determinant(); }

/// von Mises equivalent stress sqrt(3/2 s:s) of a symmetric stress, s = sigma - tr(sigma)/3 I
/// its deviator: |sigma_11| under uniaxial stress, 0 under pressure.
inline Real von_mises(const Mat3& sigma) {
  const Mat3 sym = Real(0.5) * (sigma + sigma.transpose());
  const Mat3 s = sym - sym.trace() / 3 * Mat3::Identity();
  return std::sqrt(Real(1.5) * s.squaredNorm());
}

template <class Material>
struct TetElement {
  /// E = V psi(F).
  static Real energy(const std::array<Vec3, 4>& x, const Mat3& B, Real volume, Lame l) {
    return volume * Material::psi(deformation_gradient(x, B), l);
  }
  /// dE/dx (12: node 0 xyz, node 1 xyz, ...).
  static Vec12 gradient(const std::array<Vec3, 4>& x, const Mat3& B, Real volume, Lame l) {
    const Mat3 P = Material::stress(deformation_gradient(x, B), l);
    const auto b = shape_gradients(B);
    Vec12 g;
    for (int k = 0; k < 4; ++k) g.segment<3>(3 * k) = volume * P * b[k];
    return g;
  }
  /// d2E/dx2 (12 x 12), from dP in the 12 nodal directions.
  static Mat12 hessian(const std::array<Vec3, 4>& x, const Mat3& B, Real volume, Lame l) {
    const Mat3 F = deformation_gradient(x, B);
    const auto b = shape_gradients(B);
    Mat12 H;
    for (int l_node = 0; l_node < 4; ++l_node)
      for (int c = 0; c < 3; ++c) {
        const Mat3 dF = Vec3::Unit(c) * b[l_node].transpose();  // x_l += e_c
        const Mat3 dP = Material::stress_differential(F, dF, l);
        for (int k = 0; k < 4; ++k) H.block<3, 1>(3 * k, 3 * l_node + c) = volume * dP * b[k];
      }
    return Real(0.5) * (H + H.transpose());  // exact symmetry against round-off
  }
  /// d2E/dx_a2 (3 x 3), node a's diagonal block, from dP in its 3 directions only.
  static Mat3 vertex_hessian(const std::array<Vec3, 4>& x, const Mat3& B, Real volume, Lame l, int a) {
    const Mat3 F = deformation_gradient(x, B);
    const Vec3 b = shape_gradients(B)[a];
    Mat3 H;
    for (int c = 0; c < 3; ++c) H.col(c) = volume * Material::stress_differential(F, Vec3::Unit(c) * b.transpose(), l) * b;
    return Real(0.5) * (H + H.transpose());
  }
};

/// Second derivative of det F in nodes a and c (F = sum_k x_k b_k^T):
///   d2(det F)/dx_a dx_c = -[F (b_a x b_c)]_x   (the cross-product matrix, with a minus sign),
/// from d2 det/dF_ij dF_kl = eps_ikm eps_jln F_mn. Exact; zero on the diagonal (a = c).
inline Mat3 det_hessian_block(const Mat3& F, const Vec3& ba, const Vec3& bc) {
  const Vec3 w = F * ba.cross(bc);
  Mat3 W;
  W << 0, w[2], -w[1], -w[2], 0, w[0], w[1], -w[0], 0;
  return W;
}

/// The nearest positive semi-definite matrix: negative eigenvalues clamped to zero (Teran et al.
/// 2005 do it per element; Newton then has a descent direction). The 3 x 3 is inline (VBD's
/// per-vertex block, in its inner loop); the 9 x 9 (membrane) and 12 x 12 (tet) are compiled once
/// in tet.cpp, like rotation_of.
template <int N>
inline Eigen::Matrix<Real, N, N> project_psd_eigen(const Eigen::Matrix<Real, N, N>& H) {
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<Real, N, N>> eig(H);
  const Eigen::Matrix<Real, N, 1> d = eig.eigenvalues().cwiseMax(Real(0));
  return eig.eigenvectors() * d.asDiagonal() * eig.eigenvectors().transpose();
}
inline Mat3 project_psd(const Mat3& H) { return project_psd_eigen<3>(H); }
Mat9 project_psd(const Mat9& H);
Mat12 project_psd(const Mat12& H);

}  // namespace taut::elements
