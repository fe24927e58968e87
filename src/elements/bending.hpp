#pragma once
// Dihedral-angle bending between the two triangles (a, b, c) and (b, a, d) sharing edge (a, b)
// (Mueller et al. 2007, appendix; gradients in the closed form of Bridson et al. 2003, sec. 4).
//   theta = atan2((n1 x n2) . e_hat, n1 . n2)   signed angle between the face normals, 0 if flat
//   C(x)  = theta - theta_rest                  (radians)
//   E     = 1/2 C^2 / alpha                     (alpha in 1/(N m))
// With unnormalised normals n1 = (xa - xc) x (xb - xc), n2 = (xb - xd) x (xa - xd), e = xb - xa:
//   dtheta/dxc = -|e| n1/|n1|^2,  dtheta/dxd = -|e| n2/|n2|^2,
//   dtheta/dxa, dtheta/dxb from the projections of the wings on the edge (see gradient()).
#include <taut/types.hpp>

#include <cmath>

namespace taut::elements {

struct Bending {
  static constexpr int arity = 4;

  static Real angle(const Vec3& xa, const Vec3& xb, const Vec3& xc, const Vec3& xd) {
    const Vec3 e = xb - xa;
    const Vec3 n1 = (xa - xc).cross(xb - xc);
    const Vec3 n2 = (xb - xd).cross(xa - xd);
    const Real el = e.norm();
    if (el <= 0) return 0;
    return std::atan2(n1.cross(n2).dot(e) / el, n1.dot(n2));
  }

  static Real value(const Vec3& xa, const Vec3& xb, const Vec3& xc, const Vec3& xd, Real rest) {
    return wrap(angle(xa, xb, xc, xd) - rest);
  }

  // Maps an angle difference to (-pi, pi], so a fold through +-pi does not jump by 2 pi.
  static Real wrap(Real d) {
    constexpr Real pi = 3.14159265358979323846;
    if (d > pi) d -= 2 * pi;
    if (d <= -pi) d += 2 * pi;
    return d;
  }

  /// Angle and its gradient from one set of normals; returns false for a degenerate
  /// (zero-area) wing or edge, leaving the gradient zero.
  static bool angle_and_gradient(const Vec3& xa, const Vec3& xb, const Vec3& xc, const Vec3& xd,
                                 Real& theta, Vec3& ga, Vec3& gb, Vec3& gc, Vec3& gd) {
    const Vec3 e = xb - xa;
    const Vec3 n1 = (xa - xc).cross(xb - xc);
    const Vec3 n2 = (xb - xd).cross(xa - xd);
    const Real el2 = e.squaredNorm(), n1l2 = n1.squaredNorm(), n2l2 = n2.squaredNorm();
    if (el2 <= 0 || n1l2 <= Real(1e-300) || n2l2 <= Real(1e-300)) {
      ga.setZero(); gb.setZero(); gc.setZero(); gd.setZero();
      theta = 0;
      return false;
    }
    const Real inv_el = 1 / std::sqrt(el2);
    theta = std::atan2(n1.cross(n2).dot(e) * inv_el, n1.dot(n2));
    const Real el = el2 * inv_el;
    const Vec3 u1 = n1 * (1 / n1l2), u2 = n2 * (1 / n2l2);
    gc = -el * u1;
    gd = -el * u2;
    ga = -((xc - xb).dot(e) * inv_el) * u1 - ((xd - xb).dot(e) * inv_el) * u2;
    gb = ((xc - xa).dot(e) * inv_el) * u1 + ((xd - xa).dot(e) * inv_el) * u2;
    return true;
  }

  static bool gradient(const Vec3& xa, const Vec3& xb, const Vec3& xc, const Vec3& xd,
                       Vec3& ga, Vec3& gb, Vec3& gc, Vec3& gd) {
    Real theta;
    return angle_and_gradient(xa, xb, xc, xd, theta, ga, gb, gc, gd);
  }

  /// One XPBD projection (PBD: alpha_tilde = lambda = 0). Returns dlambda, writes dx.
  static Real project(const Vec3& xa, const Vec3& xb, const Vec3& xc, const Vec3& xd,
                      Real wa, Real wb, Real wc, Real wd, Real rest, Real alpha_tilde,
                      Real lambda, Vec3& dxa, Vec3& dxb, Vec3& dxc, Vec3& dxd) {
    Vec3 ga, gb, gc, gd;
    Real theta;
    if (!angle_and_gradient(xa, xb, xc, xd, theta, ga, gb, gc, gd)) {
      dxa.setZero(); dxb.setZero(); dxc.setZero(); dxd.setZero();
      return 0;
    }
    const Real denom = wa * ga.squaredNorm() + wb * gb.squaredNorm() + wc * gc.squaredNorm() +
                       wd * gd.squaredNorm() + alpha_tilde;
    if (denom <= Real(1e-300)) {
      dxa.setZero(); dxb.setZero(); dxc.setZero(); dxd.setZero();
      return 0;
    }
    const Real dlambda = (-wrap(theta - rest) - alpha_tilde * lambda) / denom;
    dxa = (wa * dlambda) * ga;
    dxb = (wb * dlambda) * gb;
    dxc = (wc * dlambda) * gc;
    dxd = (wd * dlambda) * gd;
    return dlambda;
  }
};

}  // namespace taut::elements
