#pragma once
// One finite-difference checker for every gradient (STYLE.md "Tests"): central differences of
// a scalar function against its analytic gradient, asserting first that the gradient is not
// zero, and that analytic and FD agree to O(eps^2) but are not bit-identical (so the test is not
// comparing a thing with itself).
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <functional>

namespace taut::test {

inline void expect_gradient_matches(const std::function<double(const Eigen::VectorXd&)>& f,
                                    const Eigen::VectorXd& analytic, const Eigen::VectorXd& x0,
                                    double rel_tol = 1e-6) {
  ASSERT_GT(analytic.norm(), 1e-8) << "gradient is zero: the check would prove nothing";
  const double eps = 1e-6;
  Eigen::VectorXd fd(x0.size());
  for (Eigen::Index i = 0; i < x0.size(); ++i) {
    Eigen::VectorXd xp = x0, xm = x0;
    xp[i] += eps;
    xm[i] -= eps;
    fd[i] = (f(xp) - f(xm)) / (2 * eps);
  }
  // Central differences: truncation O(eps^2 f'''), round-off O(1e-16 f / eps) ~ 1e-10 relative.
  EXPECT_LT((fd - analytic).norm(), rel_tol * analytic.norm()) << "analytic " << analytic.transpose()
                                                               << "\nfd       " << fd.transpose();
  EXPECT_GT((fd - analytic).norm(), 0.0) << "FD equals analytic bit for bit: suspicious";
}

/// Central differences of a vector function (e.g. an energy gradient) against its analytic
/// Jacobian (e.g. the Hessian), column by column.
inline void expect_jacobian_matches(const std::function<Eigen::VectorXd(const Eigen::VectorXd&)>& f,
                                    const Eigen::MatrixXd& analytic, const Eigen::VectorXd& x0,
                                    double rel_tol = 1e-6) {
  ASSERT_GT(analytic.norm(), 1e-8) << "Jacobian is zero: the check would prove nothing";
  const double eps = 1e-6;
  Eigen::MatrixXd fd(analytic.rows(), x0.size());
  for (Eigen::Index i = 0; i < x0.size(); ++i) {
    Eigen::VectorXd xp = x0, xm = x0;
    xp[i] += eps;
    xm[i] -= eps;
    fd.col(i) = (f(xp) - f(xm)) / (2 * eps);
  }
  EXPECT_LT((fd - analytic).norm(), rel_tol * analytic.norm()) << "analytic\n" << analytic << "\nfd\n" << fd;
  EXPECT_GT((fd - analytic).norm(), 0.0) << "FD equals analytic bit for bit: suspicious";
}

}  // namespace taut::test
