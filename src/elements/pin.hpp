#pragma once
// Compliant pin: a particle attached to a world point, a 3-row linear constraint
//   C(x) = x - target,  grad C = I,  E = 1/2 |C|^2 / alpha   (alpha in m/N)
// Because C is linear, one XPBD projection solves it exactly.
#include <taut/types.hpp>

namespace taut::elements {

struct Pin {
  static Vec3 value(const Vec3& x, const Vec3& target) { return x - target; }

  /// XPBD projection of the three rows at once; returns dlambda (3) and writes dx.
  static Vec3 project(const Vec3& x, Real w, const Vec3& target, Real alpha_tilde,
                      const Vec3& lambda, Vec3& dx) {
    const Real denom = w + alpha_tilde;
    if (denom <= 0) {
      dx.setZero();
      return Vec3::Zero();
    }
    const Vec3 dlambda = (-(x - target) - alpha_tilde * lambda) / denom;
    dx = w * dlambda;
    return dlambda;
  }
};

}  // namespace taut::elements
