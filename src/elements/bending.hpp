#pragma once
// Dihedral-angle bending between the two triangles (a, b, c) and (b, a, d) sharing edge (a, b)
// (Mueller et al. 2007, appendix; gradients in the closed form of Bridson et al. 2003, sec. 4).
//   theta = atan2((n1 x n2) . e_hat, n1 . n2)   signed angle between the face normals, 0 if flat
//   C(x)  = wrap(theta - theta_rest)            (radians, wrapped to (-pi, pi])
//   E     = 1/2 C^2 / alpha                     (alpha in 1/(N m))
// With unnormalised normals n1 = (xa - xc) x (xb - xc), n2 = (xb - xd) x (xa - xd), e = xb - xa:
//   dtheta/dxc = -|e| n1/|n1|^2,   dtheta/dxd = -|e| n2/|n2|^2,
//   dtheta/dxa = -((xc - xb).e/|e|) n1/|n1|^2 - ((xd - xb).e/|e|) n2/|n2|^2,
//   dtheta/dxb =  ((xc - xa).e/|e|) n1/|n1|^2 + ((xd - xa).e/|e|) n2/|n2|^2.
#include "elements/lane_math.hpp"

namespace taut::elements {

struct Bending {
  static constexpr int arity = 4;

  template <class T>
  TAUT_KERNEL static T wrap(const T& d) {
    const T two_pi(2 * 3.14159265358979323846), pi(3.14159265358979323846), zero(0);
    return d - select(d > pi, two_pi, zero) + select(d <= -pi, two_pi, zero);
  }

  /// Angle and gradient; a zero-area wing or zero-length edge gives angle 0 and gradient 0.
  /// tip2, if given, receives |gc|^2 = |e|^2/|n1|^2 and |gd|^2 (no dot products needed).
  template <class T>
  TAUT_KERNEL static void angle_and_gradient(const V3T<T>& xa, const V3T<T>& xb, const V3T<T>& xc, const V3T<T>& xd,
                                 T& theta, V3T<T>& ga, V3T<T>& gb, V3T<T>& gc, V3T<T>& gd, T* tip2 = nullptr) {
    using std::sqrt;
    const T zero(0), one(1), tiny(1e-300);
    const V3T<T> e = xb - xa, ac = xa - xc, ad = xa - xd;
    const V3T<T> n1 = cross(ac, xb - xc);
    const V3T<T> n2 = cross(xb - xd, ad);
    const T el2 = dot(e, e), n1l2 = dot(n1, n1), n2l2 = dot(n2, n2);
    // One division gives 1/|n1|^2, 1/|n2|^2 and 1/|e|^2 (divisions bound the lane loop); their
    // product is normal for edge lengths between about 1e-30 and 1e30 m.
    const T n12 = n1l2 * n2l2, all = n12 * el2;
    const auto ok = (all > tiny) && (all < T(1e300));
    const T inv = select(ok, one / select(ok, all, one), zero);
    const T inv_n1 = n2l2 * el2 * inv, inv_n2 = n1l2 * el2 * inv;
    const T el = sqrt(el2);
    const T inv_el = el * (n12 * inv);
    // atan2(y / |e|, x) = atan2(y, |e| x): the angle needs no division by |e|.
    theta = select(ok, atan2_lane(dot(cross(n1, n2), e), dot(n1, n2) * el), zero);
    const V3T<T> u1 = inv_n1 * n1, u2 = inv_n2 * n2;
    gc = (-el) * u1;
    gd = (-el) * u2;
    if (tip2) {
      tip2[0] = el2 * inv_n1;
      tip2[1] = el2 * inv_n2;
    }
    // s = (x - xa).e/|e| for the wing tips; (x - xb).e/|e| = s - |e| (the header's formulas).
    const T sc = -dot(ac, e) * inv_el, sd = -dot(ad, e) * inv_el;
    ga = (el - sc) * u1 + (el - sd) * u2;
    gb = sc * u1 + sd * u2;
  }

  /// The kernel: dlambda = (-C - alpha~ lambda) / (sum_i w_i |grad_i C|^2 + alpha~), gradient out.
  template <class T>
  TAUT_KERNEL static T solve(const V3T<T>& xa, const V3T<T>& xb, const V3T<T>& xc, const V3T<T>& xd, const T& wa, const T& wb,
                 const T& wc, const T& wd, const T& rest, const T& alpha_tilde, const T& lambda, V3T<T>& ga,
                 V3T<T>& gb, V3T<T>& gc, V3T<T>& gd) {
    const T zero(0), one(1);
    T theta, tip2[2];
    angle_and_gradient(xa, xb, xc, xd, theta, ga, gb, gc, gd, tip2);
    const T denom = wa * dot(ga, ga) + wb * dot(gb, gb) + wc * tip2[0] + wd * tip2[1] + alpha_tilde;
    // A degenerate hinge (zero-area wing or edge: tip2 = 0) has no angle and no gradient; it
    // gets dlambda = 0, not a multiplier growing against a made-up theta = 0.
    const auto ok = (denom > T(1e-300)) && (tip2[0] > zero);
    return select(ok, (-wrap(theta - rest) - alpha_tilde * lambda) / select(ok, denom, one), zero);
  }

  static Real angle(const Vec3& xa, const Vec3& xb, const Vec3& xc, const Vec3& xd) {
    Real theta;
    V3 g[4];
    angle_and_gradient<Real>(v3(xa), v3(xb), v3(xc), v3(xd), theta, g[0], g[1], g[2], g[3]);
    return theta;
  }

  static Real value(const Vec3& xa, const Vec3& xb, const Vec3& xc, const Vec3& xd, Real rest) {
    return wrap<Real>(angle(xa, xb, xc, xd) - rest);
  }

  static bool gradient(const Vec3& xa, const Vec3& xb, const Vec3& xc, const Vec3& xd, Vec3& ga, Vec3& gb,
                       Vec3& gc, Vec3& gd) {
    Real theta;
    V3 g[4];
    angle_and_gradient<Real>(v3(xa), v3(xb), v3(xc), v3(xd), theta, g[0], g[1], g[2], g[3]);
    const bool ok = g[2].x != 0 || g[2].y != 0 || g[2].z != 0;
    ga = vec3(g[0]);
    gb = vec3(g[1]);
    gc = vec3(g[2]);
    gd = vec3(g[3]);
    return ok;
  }

  /// One projection through the kernel; returns dlambda and the (unscaled) corrections.
  static Real project(const Vec3& xa, const Vec3& xb, const Vec3& xc, const Vec3& xd, Real wa, Real wb, Real wc,
                      Real wd, Real rest, Real alpha_tilde, Real lambda, Vec3& dxa, Vec3& dxb, Vec3& dxc, Vec3& dxd) {
    V3 g[4];
    const Real dl = solve<Real>(v3(xa), v3(xb), v3(xc), v3(xd), wa, wb, wc, wd, rest, alpha_tilde, lambda, g[0], g[1],
                          g[2], g[3]);
    dxa = vec3((wa * dl) * g[0]);
    dxb = vec3((wb * dl) * g[1]);
    dxc = vec3((wc * dl) * g[2]);
    dxd = vec3((wd * dl) * g[3]);
    return dl;
  }
};

}  // namespace taut::elements
