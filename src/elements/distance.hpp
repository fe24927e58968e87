#pragma once
// Distance (stretch) constraint between two particles.
//   C(x) = |x_a - x_b| - l0                      (metres)
//   grad_a C = n, grad_b C = -n, n = (x_a - x_b)/|x_a - x_b|
//   E = 1/2 C^2 / alpha                          (alpha = 1/k, k the spring stiffness)
#include <taut/types.hpp>

#include <cmath>

namespace taut::elements {

struct Distance {
  static constexpr int arity = 2;

  static Real value(const Vec3& xa, const Vec3& xb, Real rest_length) {
    return (xa - xb).norm() - rest_length;
  }
  static void gradient(const Vec3& xa, const Vec3& xb, Vec3& ga, Vec3& gb) {
    const Vec3 d = xa - xb;
    const Real len = d.norm();
    ga = len > 0 ? Vec3(d / len) : Vec3::Zero();
    gb = -ga;
  }

  /// One XPBD projection (Macklin et al. 2016, eq. 18); PBD is alpha_tilde = lambda = 0.
  /// Returns dlambda and writes the position corrections (not yet scaled by any factor).
  static Real project(const Vec3& xa, const Vec3& xb, Real wa, Real wb, Real rest_length,
                      Real alpha_tilde, Real lambda, Vec3& dxa, Vec3& dxb) {
    const Vec3 d = xa - xb;
    const Real len = d.norm();
    const Real denom = wa + wb + alpha_tilde;
    if (len <= Real(1e-300) || denom <= 0) {
      dxa.setZero();
      dxb.setZero();
      return 0;
    }
    const Vec3 n = d / len;
    const Real dlambda = (-(len - rest_length) - alpha_tilde * lambda) / denom;
    dxa = (wa * dlambda) * n;
    dxb = (-wb * dlambda) * n;
    return dlambda;
  }
};

}  // namespace taut::elements
