#pragma once
// Long-range attachment (Kim, King-Wilson, Kuang 2012, "Long range attachments - a method to
// simulate inextensible clothing in computer games", sec. 4): a unilateral constraint from a
// particle to the pinned particle nearest along the mesh,
//   C(x) = |x - a| - d <= 0,   grad_x C = (x - a) / |x - a|,
// d the rest geodesic distance between them (shortest path along the edges). It is an
// inequality, hard, and the anchor a is kinematic (inverse mass 0), so one projection moves x
// onto the sphere |x - a| = d exactly when outside it and does nothing inside.
#include <taut/types.hpp>

namespace taut::elements {

struct Tether {
  /// C(x); > 0: stretched beyond the geodesic.
  static Real value(const Vec3& x, const Vec3& anchor, Real max_length) { return (x - anchor).norm() - max_length; }

  /// The projection's displacement of x (zero while C <= 0).
  static Vec3 project(const Vec3& x, const Vec3& anchor, Real max_length) {
    const Vec3 r = x - anchor;
    const Real len = r.norm();
    if (!(len > max_length)) return Vec3::Zero();
    return ((max_length - len) / len) * r;
  }
};

}  // namespace taut::elements
