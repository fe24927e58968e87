#pragma once
// Distance (stretch) constraint between two particles.
//   C(x) = |x_a - x_b| - l0                      (metres)
//   grad_a C = n, grad_b C = -n, n = (x_a - x_b)/|x_a - x_b|
//   E = 1/2 C^2 / alpha                          (alpha = 1/k, k the spring stiffness, m/N)
#include "elements/lane_math.hpp"

#include <algorithm>

namespace taut::elements {

struct Distance {
  static constexpr int arity = 2;

  /// The kernel. XPBD multiplier update (Macklin et al. 2016, eq. 18)
  ///   dlambda = (-C - alpha~ lambda) / (w_a + w_b + alpha~),
  /// PBD with alpha~ = lambda = 0. Writes n = grad_a C; dx_a = w_a dlambda n, dx_b = -w_b dlambda n.
  /// A zero-length or immovable constraint gives dlambda = 0. T: double or float, scalar or lanes.
  template <class T>
  TAUT_KERNEL static T solve(const V3T<T>& xa, const V3T<T>& xb, const T& wa, const T& wb, const T& rest_length,
                 const T& alpha_tilde, const T& lambda, V3T<T>& n) {
    using std::sqrt;
    using S = lane_scalar_t<T>;
    const T zero(0), one(1);
    // Shortest length divided by: 1e-300 in double; in float (where 1e-300 is 0) the smallest
    // normal number, so 1/len stays finite.
    const T tiny(std::max(S(1e-300), std::numeric_limits<S>::min()));
    const V3T<T> d = xa - xb;
    const T len = sqrt(dot(d, d));
    const T denom = wa + wb + alpha_tilde;
    const auto ok = (len > tiny) && (denom > zero);
    n = select(ok, one / select(ok, len, one), zero) * d;
    return select(ok, (-(len - rest_length) - alpha_tilde * lambda) / select(ok, denom, one), zero);
  }

  static Real value(const Vec3& xa, const Vec3& xb, Real rest_length) { return (xa - xb).norm() - rest_length; }

  static void gradient(const Vec3& xa, const Vec3& xb, Vec3& ga, Vec3& gb) {
    const Vec3 d = xa - xb;
    const Real len = d.norm();
    ga = len > 0 ? Vec3(d / len) : Vec3::Zero();
    gb = -ga;
  }

  /// Energy 1/2 C^2 / alpha and its derivatives in (x_a, x_b), for Newton-type solvers.
  /// Hessian: (1/alpha) [n n^T + (C / |d|) (I - n n^T)] (x) [[1, -1], [-1, 1]]; with
  /// `psd` the factor C/|d| is clamped at 0 (a compressed spring's negative curvature dropped).
  static Real energy(const Vec3& xa, const Vec3& xb, Real rest_length, Real compliance) {
    const Real c = value(xa, xb, rest_length);
    return c * c / (2 * compliance);
  }
  static Mat3 hessian_block(const Vec3& xa, const Vec3& xb, Real rest_length, Real compliance, bool psd) {
    const Vec3 d = xa - xb;
    const Real len = d.norm();
    const Vec3 n = d / len;
    Real t = (len - rest_length) / len;
    if (psd) t = std::max(t, Real(0));
    return (n * n.transpose() + t * (Mat3::Identity() - n * n.transpose())) / compliance;
  }

  /// d2C/dx_a2 = (I - n n^T) / |d| (= d2C/dx_b2 = -d2C/dx_a dx_b): exact, for the geometric
  /// stiffness lambda d2C (Tournier et al. 2015). Zero for a zero-length constraint.
  static Mat3 constraint_hessian_block(const Vec3& xa, const Vec3& xb) {
    const Vec3 d = xa - xb;
    const Real len = d.norm();
    if (!(len > 0)) return Mat3::Zero();
    const Vec3 n = d / len;
    return (Mat3::Identity() - n * n.transpose()) / len;
  }

  /// One projection through the kernel; returns dlambda and the (unscaled) corrections.
  static Real project(const Vec3& xa, const Vec3& xb, Real wa, Real wb, Real rest_length, Real alpha_tilde,
                      Real lambda, Vec3& dxa, Vec3& dxb) {
    V3 n;
    const Real dl = solve<Real>(v3(xa), v3(xb), wa, wb, rest_length, alpha_tilde, lambda, n);
    dxa = vec3((wa * dl) * n);
    dxb = vec3((-wb * dl) * n);
    return dl;
  }
};

}  // namespace taut::elements
