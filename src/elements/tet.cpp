// The out-of-line parts of tet.hpp: the rotation of F and the PSD projections of element
// Hessians, compiled here once rather than in every file that includes tet.hpp.
#include "elements/tet.hpp"

#include <algorithm>

namespace taut::elements {

Mat3 rotation_of(const Mat3& F) {
  // Fast path: F^T F = V diag(s^2) V^T in closed form (Eigen's computeDirect), U = F V / s.
  // Falls back to the Jacobi SVD when singular values are close to zero or to each other.
  Eigen::SelfAdjointEigenSolver<Mat3> eig;
  eig.computeDirect(F.transpose() * F);
  const Vec3 s2 = eig.eigenvalues();  // ascending
  const Real scale = std::max(s2[2], Real(1e-300));
  if (s2[0] > 1e-8 * scale && s2[1] - s2[0] > 1e-8 * scale && s2[2] - s2[1] > 1e-8 * scale) {
    const Mat3 V = eig.eigenvectors();
    Vec3 sigma = s2.cwiseSqrt();
    if (F.determinant() < 0) sigma[0] = -sigma[0];  // inverted: flip the smallest (Irving et al.)
    Mat3 U;
    for (int i = 0; i < 3; ++i) U.col(i) = F * V.col(i) / sigma[i];
    Mat3 R = U * V.transpose();
    if (std::abs(R.determinant() - 1) < 1e-6 && (R.transpose() * R - Mat3::Identity()).norm() < 1e-6) return R;
  }
  Eigen::JacobiSVD<Mat3> svd(F, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Mat3 U = svd.matrixU(), V = svd.matrixV();
  if ((U * V.transpose()).determinant() < 0) U.col(2) = -U.col(2);
  return U * V.transpose();
}

Mat9 project_psd(const Mat9& H) { return project_psd_eigen<9>(H); }
Mat12 project_psd(const Mat12& H) { return project_psd_eigen<12>(H); }

}  // namespace taut::elements
