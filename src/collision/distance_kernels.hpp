#pragma once
// Distance kernels between surface primitives, in double precision: point-triangle and
// segment-segment (edge-edge) closest points, their distances and gradients, and the orientation
// test behind the crossing check. Pure functions with no state, shared by the contact between
// bodies (src/collision/body_contact.hpp) and usable by a barrier energy.
//
// Closest points follow Ericson, "Real-Time Collision Detection" (2005), sec. 5.1.5 (point-
// triangle, by Voronoi regions) and 5.1.9 (segment-segment, clamped). Gradients use Danskin's
// theorem: d(x) = min over the fixed set of barycentric weights w of |sum_k c_k(w) x_k|, so where
// the minimiser is unique and d > 0, grad_k d = c_k(w*) n with n the unit closest direction
// (the weights' own variation does not enter). tests/collision/test_body_contact.cpp checks both
// against brute force and finite differences.
#include <taut/types.hpp>

#include <algorithm>
#include <array>
#include <cmath>

namespace taut::collision {

/// Below this sin^2 of a triangle's angle at a, its normal is mostly round-off (a cross product
/// of nearly parallel edges): the kernels take such a sliver for its edges.
inline constexpr Real sliver_sin2 = 1e-12;

/// Closest point of triangle (a, b, c) to p as barycentric weights: q = w[0] a + w[1] b + w[2] c.
/// An edge's region needs its length^2 (d1 - d3 = |ab|^2, d2 - d6 = |ac|^2, (d4 - d3) + (d5 - d6)
/// = |bc|^2) positive: an edge of coinciding ends (a cloth's triangle crushed to two points)
/// divides by none and the triangle goes on to the zero-area case (not a 0/0 weight).
inline Vec3 closest_point_triangle_weights(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 ab = b - a, ac = c - a, ap = p - a;
  const Real d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return {1, 0, 0};  // vertex a
  const Vec3 bp = p - b;
  const Real d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return {0, 1, 0};  // vertex b
  const Real vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0 && d1 - d3 > 0) {  // edge ab
    const Real v = d1 / (d1 - d3);
    return {1 - v, v, 0};
  }
  const Vec3 cp = p - c;
  const Real d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return {0, 0, 1};  // vertex c
  const Real vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0 && d2 - d6 > 0) {  // edge ac
    const Real w = d2 / (d2 - d6);
    return {1 - w, 0, w};
  }
  const Real va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0 && (d4 - d3) + (d5 - d6) > 0) {  // edge bc
    const Real w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return {0, 1 - w, w};
  }
  const Real denom = va + vb + vc;  // |ab x ac|^2 = |ab|^2 |ac|^2 sin^2 of the angle at a
  if (!(denom > sliver_sin2 * ab.squaredNorm() * ac.squaredNorm())) {
    // A degenerate triangle (zero area, or so thin that its plane is round-off): the nearest of
    // its three edges, within its width (below 1e-6 of its edges) of the exact distance.
    Vec3 best{1, 0, 0};
    Real best_d2 = (p - a).squaredNorm();
    const Vec3* v[3] = {&a, &b, &c};
    for (int e = 0; e < 3; ++e) {
      const Vec3& s = *v[e];
      const Vec3& t = *v[(e + 1) % 3];
      const Real ll = (t - s).squaredNorm();
      const Real u = ll > 0 ? std::clamp((p - s).dot(t - s) / ll, Real(0), Real(1)) : Real(0);
      const Real d = (p - (s + u * (t - s))).squaredNorm();
      if (d < best_d2) {
        best_d2 = d;
        best = Vec3::Zero();
        best[e] = 1 - u;
        best[(e + 1) % 3] = u;
      }
    }
    return best;
  }
  const Real v = vb / denom, w = vc / denom;  // interior
  return {1 - v - w, v, w};
}

/// Squared distance from p to triangle (a, b, c).
inline Real point_triangle_distance2(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 w = closest_point_triangle_weights(p, a, b, c);
  return (p - (w[0] * a + w[1] * b + w[2] * c)).squaredNorm();
}

/// Closest points of segments p0-p1 and q0-q1: P = p0 + s (p1 - p0), Q = q0 + t (q1 - q0),
/// (s, t) in [0, 1]^2 minimising |P - Q|. Parallel segments: one of the minimisers.
inline std::array<Real, 2> closest_segment_parameters(const Vec3& p0, const Vec3& p1, const Vec3& q0, const Vec3& q1) {
  const Vec3 d1 = p1 - p0, d2 = q1 - q0, r = p0 - q0;
  const Real a = d1.squaredNorm(), e = d2.squaredNorm(), f = d2.dot(r);
  // Relative to the segments' size, below which a segment is a point.
  const Real tiny = 1e-30;
  Real s = 0, t = 0;
  if (a <= tiny && e <= tiny) return {0, 0};
  if (a <= tiny) {
    t = std::clamp(f / e, Real(0), Real(1));
    return {0, t};
  }
  const Real c = d1.dot(r);
  if (e <= tiny) {
    s = std::clamp(-c / a, Real(0), Real(1));
    return {s, 0};
  }
  const Real b = d1.dot(d2), denom = a * e - b * b;  // >= 0
  // Non-parallel: the closest point of the infinite lines, clamped to segment p; parallel
  // (denom ~ 0 relative to a e): any s, take 0.
  s = denom > 1e-14 * a * e ? std::clamp((b * f - c * e) / denom, Real(0), Real(1)) : Real(0);
  t = (b * s + f) / e;
  if (t < 0) {
    t = 0;
    s = std::clamp(-c / a, Real(0), Real(1));
  } else if (t > 1) {
    t = 1;
    s = std::clamp((b - c) / a, Real(0), Real(1));
  }
  return {s, t};
}

/// Squared distance between segments p0-p1 and q0-q1.
inline Real segment_segment_distance2(const Vec3& p0, const Vec3& p1, const Vec3& q0, const Vec3& q1) {
  const auto [s, t] = closest_segment_parameters(p0, p1, q0, q1);
  return ((p0 + s * (p1 - p0)) - (q0 + t * (q1 - q0))).squaredNorm();
}

/// The coefficients c_k of a primitive pair's closest-point difference r = sum_k c_k x_k over
/// its four particles: vertex-triangle (p; a, b, c): (1, -w_a, -w_b, -w_c), r = p - q;
/// edge-edge (p0, p1; q0, q1): (1 - s, s, -(1 - t), -t), r = P - Q.
inline std::array<Real, 4> vertex_triangle_coefficients(const Vec3& w) { return {1, -w[0], -w[1], -w[2]}; }
inline std::array<Real, 4> edge_edge_coefficients(Real s, Real t) { return {1 - s, s, -(1 - t), -t}; }

/// Distance from p to triangle (a, b, c) and its gradient (3 x 4 entries, p, a, b, c) by
/// Danskin's theorem; the gradient is zero where the distance is (not differentiable there).
inline Real point_triangle_distance_gradient(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c,
                                             std::array<Vec3, 4>& gradient) {
  const Vec3 w = closest_point_triangle_weights(p, a, b, c);
  const Vec3 r = p - (w[0] * a + w[1] * b + w[2] * c);
  const Real d = r.norm();
  const Vec3 n = d > 0 ? Vec3(r / d) : Vec3::Zero();
  const auto k = vertex_triangle_coefficients(w);
  for (int i = 0; i < 4; ++i) gradient[std::size_t(i)] = k[std::size_t(i)] * n;
  return d;
}

/// Distance between segments p0-p1 and q0-q1 and its gradient (p0, p1, q0, q1), as above.
inline Real segment_segment_distance_gradient(const Vec3& p0, const Vec3& p1, const Vec3& q0, const Vec3& q1,
                                              std::array<Vec3, 4>& gradient) {
  const auto [s, t] = closest_segment_parameters(p0, p1, q0, q1);
  const Vec3 r = (p0 + s * (p1 - p0)) - (q0 + t * (q1 - q0));
  const Real d = r.norm();
  const Vec3 n = d > 0 ? Vec3(r / d) : Vec3::Zero();
  const auto k = edge_edge_coefficients(s, t);
  for (int i = 0; i < 4; ++i) gradient[std::size_t(i)] = k[std::size_t(i)] * n;
  return d;
}

// --- Second derivatives (the contact barrier between bodies, src/collision/barrier.hpp) ---
//
// In each region of a pair the squared distance is the minimum over that region's free
// parameters alpha (m <= 2: a face's two barycentric weights, an edge's one, none at a vertex;
// both edge parameters, one, or none where the other is clamped) of f(x, alpha) = |r|^2,
// r = sum_k c_k(alpha) x_k, c affine in alpha. Danskin gives grad d^2 = f_x = 2 c_k r, and the
// implicit function theorem on f_alpha = 0 its Hessian,
//   grad^2 d^2 = f_xx - f_xalpha f_alphaalpha^-1 f_alphax,
//   f_xx = 2 c c^T (x) I3,  f_alphaalpha = 2 J^T J (J = dr/dalpha = sum_k dc_k x_k),
//   (f_xalpha)_(k, j) = 2 (dc_kj r + c_k J_j),
// exact wherever the region is that of a neighbourhood (the formulas ipc-toolkit writes out
// region by region: point-point, point-line, point-plane, line-line; Li et al. 2020 sec. 4.1).
// Across a region's border d^2 is C1 only. Nearly parallel edges (sin^2 of their angle below
// parallel_sin2, where f_alphaalpha becomes singular and d^2 is not C2 at parallel) keep s fixed
// and take the point-line part alone: the Hessian then exceeds the exact one by a PSD term
// (an upper bound, as Newton wants it), while the value and gradient stay exact. IPC instead
// mollifies the edge-edge barrier there (Li et al. 2020 sec. 4.3).
using Vec12 = Eigen::Matrix<Real, 12, 1>;
using Mat12 = Eigen::Matrix<Real, 12, 12>;

inline constexpr Real parallel_sin2 = 1e-8;

/// d^2 = |sum_k c_k x_k|^2 with its gradient and Hessian over (x0..x3) for a region whose m
/// free parameters move the coefficients by dc[k][j] (see above); hess optional.
inline Real region_distance2(const std::array<Vec3, 4>& x, const std::array<Real, 4>& c, const Real (&dc)[4][2], int m,
                             Vec12* grad, Mat12* hess) {
  Vec3 r = Vec3::Zero();
  for (std::size_t k = 0; k < 4; ++k) r += c[k] * x[k];
  if (grad)
    for (int k = 0; k < 4; ++k) grad->segment<3>(3 * k) = 2 * c[std::size_t(k)] * r;
  if (!hess) return r.squaredNorm();
  for (int a = 0; a < 4; ++a)
    for (int b = 0; b < 4; ++b)
      hess->block<3, 3>(3 * a, 3 * b) = (2 * c[std::size_t(a)] * c[std::size_t(b)]) * Mat3::Identity();
  if (m == 0) return r.squaredNorm();
  Eigen::Matrix<Real, 3, 2> J = Eigen::Matrix<Real, 3, 2>::Zero();
  for (int j = 0; j < m; ++j)
    for (std::size_t k = 0; k < 4; ++k) J.col(j) += dc[k][j] * x[k];
  Eigen::Matrix<Real, 12, 2> F = Eigen::Matrix<Real, 12, 2>::Zero();
  for (int j = 0; j < m; ++j)
    for (int k = 0; k < 4; ++k)
      F.block<3, 1>(3 * k, j) = 2 * (dc[std::size_t(k)][j] * r + c[std::size_t(k)] * J.col(j));
  if (m == 1) {
    const Real A = 2 * J.col(0).squaredNorm();
    if (A > 0) *hess -= F.col(0) * F.col(0).transpose() / A;
  } else {
    const Eigen::Matrix2d A = 2 * J.transpose() * J;
    const Real det = A.determinant();
    if (det > 0) {
      Eigen::Matrix2d inv;
      inv << A(1, 1), -A(0, 1), -A(1, 0), A(0, 0);
      inv /= det;
      *hess -= F * inv * F.transpose();
    }
  }
  return r.squaredNorm();
}

/// Squared distance from p to triangle (a, b, c), its gradient and (optional) Hessian over
/// (p, a, b, c), region by region (face, edge, vertex) as above.
inline Real point_triangle_distance2_derivatives(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c, Vec12* grad,
                                                 Mat12* hess) {
  const Vec3 w = closest_point_triangle_weights(p, a, b, c);
  const std::array<Real, 4> k = vertex_triangle_coefficients(w);
  Real dc[4][2] = {{0, 0}, {0, 0}, {0, 0}, {0, 0}};
  int free[3], n = 0;
  for (int i = 0; i < 3; ++i)
    if (w[i] > 0) free[n++] = i;
  // Weights w_free[0] = 1 - sum of the others; each other weight is a parameter: c_(1+i) = -w_i.
  for (int j = 0; j + 1 < n; ++j) {
    dc[1 + free[0]][j] = 1;
    dc[1 + free[j + 1]][j] = -1;
  }
  return region_distance2({p, a, b, c}, k, dc, std::max(n - 1, 0), grad, hess);
}

/// Squared distance between segments p0-p1 and q0-q1, its gradient and (optional) Hessian over
/// (p0, p1, q0, q1): each parameter strictly inside (0, 1) is free; nearly parallel segments
/// hold s (above).
inline Real segment_segment_distance2_derivatives(const Vec3& p0, const Vec3& p1, const Vec3& q0, const Vec3& q1,
                                                  Vec12* grad, Mat12* hess) {
  const auto [s, t] = closest_segment_parameters(p0, p1, q0, q1);
  const std::array<Real, 4> k = edge_edge_coefficients(s, t);
  const Vec3 d1 = p1 - p0, d2 = q1 - q0;
  const bool parallel = d1.cross(d2).squaredNorm() <= parallel_sin2 * d1.squaredNorm() * d2.squaredNorm();
  Real dc[4][2] = {{0, 0}, {0, 0}, {0, 0}, {0, 0}};
  int m = 0;
  if (s > 0 && s < 1 && !parallel) {
    dc[0][m] = -1;
    dc[1][m] = 1;
    ++m;
  }
  if (t > 0 && t < 1) {
    dc[2][m] = 1;
    dc[3][m] = -1;
    ++m;
  }
  return region_distance2({p0, p1, q0, q1}, k, dc, m, grad, hess);
}

/// From d^2 and its derivatives to those of d = sqrt(d^2) (d > 0): grad d = grad d^2 / (2 d),
/// grad^2 d = grad^2 d^2 / (2 d) - grad d^2 grad d^2^T / (4 d^3).
inline Real distance_from_squared(Real d2, Vec12& grad, Mat12* hess) {
  const Real d = std::sqrt(d2);
  if (hess) *hess = *hess / (2 * d) - grad * grad.transpose() / (4 * d * d2);
  grad /= 2 * d;
  return d;
}

/// Sign of the orientation determinant det[a - d, b - d, c - d] (> 0: d below the plane of
/// a, b, c seen counter-clockwise). Double precision with Shewchuk's static error bound for
/// orient3d (1997, "Adaptive precision floating-point arithmetic", errboundA = (7 + 56 eps) eps
/// times the permanent); where that cannot decide, re-evaluated in 128-bit floating point
/// (113-bit significand: the differences of double coordinates of like magnitude are exact
/// there, the products carry ~2^-113 relative error instead of 2^-53).
inline int orientation(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
  const Vec3 u = a - d, v = b - d, w = c - d;
  const Real det = u.dot(v.cross(w));
  const Real permanent = (std::abs(u[0]) * (std::abs(v[1] * w[2]) + std::abs(v[2] * w[1])) +
                          std::abs(u[1]) * (std::abs(v[0] * w[2]) + std::abs(v[2] * w[0])) +
                          std::abs(u[2]) * (std::abs(v[0] * w[1]) + std::abs(v[1] * w[0])));
  constexpr Real eps = 1.1102230246251565e-16;  // 2^-53
  const Real bound = (7 + 56 * eps) * eps * permanent;
  if (det > bound) return 1;
  if (det < -bound) return -1;
#if defined(__SIZEOF_FLOAT128__)
  using Q = __float128;
#else
  using Q = long double;
#endif
  const Q ux = Q(a[0]) - Q(d[0]), uy = Q(a[1]) - Q(d[1]), uz = Q(a[2]) - Q(d[2]);
  const Q vx = Q(b[0]) - Q(d[0]), vy = Q(b[1]) - Q(d[1]), vz = Q(b[2]) - Q(d[2]);
  const Q wx = Q(c[0]) - Q(d[0]), wy = Q(c[1]) - Q(d[1]), wz = Q(c[2]) - Q(d[2]);
  const Q q = ux * (vy * wz - vz * wy) + uy * (vz * wx - vx * wz) + uz * (vx * wy - vy * wx);
  return q > 0 ? 1 : q < 0 ? -1 : 0;
}

/// Whether segment s0-s1 crosses triangle (a, b, c): its ends strictly on opposite sides of
/// the triangle's plane and the line through it strictly inside the three edges. Touching and
/// coplanar configurations do not count (a crossing of two triangles shows as a strict
/// crossing of one's edge through the other in general position).
inline bool segment_crosses_triangle(const Vec3& s0, const Vec3& s1, const Vec3& a, const Vec3& b, const Vec3& c) {
  const int o0 = orientation(a, b, c, s0), o1 = orientation(a, b, c, s1);
  if (o0 == 0 || o1 == 0 || o0 == o1) return false;
  const int e0 = orientation(s0, s1, a, b), e1 = orientation(s0, s1, b, c), e2 = orientation(s0, s1, c, a);
  return e0 != 0 && e0 == e1 && e1 == e2;
}

/// Whether triangles t and u cross: an edge of one crosses the other.
inline bool triangles_cross(const std::array<Vec3, 3>& t, const std::array<Vec3, 3>& u) {
  for (int k = 0; k < 3; ++k) {
    if (segment_crosses_triangle(t[std::size_t(k)], t[std::size_t((k + 1) % 3)], u[0], u[1], u[2])) return true;
    if (segment_crosses_triangle(u[std::size_t(k)], u[std::size_t((k + 1) % 3)], t[0], t[1], t[2])) return true;
  }
  return false;
}

}  // namespace taut::collision
