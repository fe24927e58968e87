#pragma once
// Isometric bending (Bergou, Wardetzky, Harmon, Zorin & Grinspun 2006, "A quadratic bending
// model for inextensible surfaces"): for a flat rest shape and isometric deformations
// the discrete-shells energy of a hinge is quadratic in the positions. The hinge (a, b, c, d),
// triangles (a, b, c) and (b, a, d) as for the dihedral hinge, gets the cotangent weights of its
// 4-vertex stencil (cot_x^t the cotangent of the rest angle at x in triangle t):
//   K = (cot_b^1 + cot_b^2,  cot_a^1 + cot_a^2,  -(cot_a^1 + cot_b^1),  -(cot_a^2 + cot_b^2))
// K sums to 0 and annihilates every affine map of the flat rest stencil, so
//   C(x) = sum_i K_i x_i      (3 rows, metres; 0 at a flat rest and under rigid motions of it)
//   E    = k/2 |C|^2,   k = beta D / (A_1 + A_2)      (alpha = 1/k, m/N)
// which is 1/2 x^T Q x with Q = sum_e k K^T K (x) I_3: Bergou's Q with beta = 3. |C| = |e| theta
// to first order (K_c = -|e|/h_c, h_c the height of c over the edge), so E linearises to the
// dihedral hinge's D/2 beta |e|^2/A theta^2, and beta = 6/5 (build_model.cpp, kHingeWeight,
// derived there) gives Kirchhoff's plate stiffness on taut's cloth grid as it does for that hinge.
// The model needs a flat rest: a bent rest stencil has C != 0, a force at rest (build_model
// refuses it). The Hessian k K_i K_j I is constant, and C is linear, so one XPBD projection of
// a hinge solves its three rows exactly.
#include <taut/types.hpp>

#include <array>
#include <cmath>

namespace taut::elements {

struct IsometricBending {
  static constexpr int arity = 4;

  /// Cotangent of the angle at o in the triangle (o, p, q); 0 for a degenerate triangle.
  static Real cotangent(const Vec3& o, const Vec3& p, const Vec3& q) {
    const Vec3 u = p - o, v = q - o;
    const Real s = u.cross(v).norm();
    return s > 0 ? u.dot(v) / s : Real(0);
  }

  /// The stencil weights K of the rest hinge (a, b, c, d).
  static std::array<Real, 4> weights(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
    const Real ca1 = cotangent(a, b, c), cb1 = cotangent(b, a, c);
    const Real ca2 = cotangent(a, b, d), cb2 = cotangent(b, a, d);
    return {cb1 + cb2, ca1 + ca2, -(ca1 + cb1), -(ca2 + cb2)};
  }

  static Vec3 value(const std::array<Vec3, 4>& x, const std::array<Real, 4>& K) {
    return K[0] * x[0] + K[1] * x[1] + K[2] * x[2] + K[3] * x[3];
  }

  /// XPBD projection of the three rows at once (grad_i C = K_i I, so the rows decouple and
  /// share one denominator sum_i w_i K_i^2 + alpha~): returns dlambda and writes dx_i = w_i K_i dlambda
  /// times `scale`. An immovable stencil gets dlambda = 0.
  static Vec3 project(const std::array<Vec3, 4>& x, const Real* w, const std::array<Real, 4>& K, Real alpha_tilde,
                      const Vec3& lambda, Real scale, std::array<Vec3, 4>& dx) {
    const Real denom = w[0] * K[0] * K[0] + w[1] * K[1] * K[1] + w[2] * K[2] * K[2] + w[3] * K[3] * K[3] + alpha_tilde;
    if (!(denom > 0)) {
      for (auto& d : dx) d.setZero();
      return Vec3::Zero();
    }
    const Vec3 dlambda = scale * (-value(x, K) - alpha_tilde * lambda) / denom;
    for (int i = 0; i < 4; ++i) dx[i] = (w[i] * K[i]) * dlambda;
    return dlambda;
  }
};

}  // namespace taut::elements
