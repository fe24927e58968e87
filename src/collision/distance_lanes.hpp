#pragma once
// The squared point-triangle and segment-segment distances without branches, templated on the
// scalar type T as the constraint kernels are (elements/lane_math.hpp): T = Real for one pair,
// T = RealLanes for one pair per SIMD lane. The detection's pair loop measures its candidates a
// batch of lanes at a time with these (body_contact.cpp, DistanceBatch): Ericson's Voronoi-region
// branches (distance_kernels.hpp) are data-dependent and mispredict on a cloth's neighbours.
//
// Point-triangle: the minimum over the triangle of |p - q| lies either inside (then p projects
// into the triangle and the distance is p's height over its plane) or on the boundary (the
// nearest of the three edges), so d^2 = min(edges, height^2 where p projects inside): exact, and
// a zero-area triangle (or a sliver, as closest_point_triangle_weights takes it) is its edges.
// Segment-segment: Ericson 5.1.9 with every branch a select (the same arithmetic as
// closest_segment_parameters). tests/collision/test_body_contact.cpp checks both against those
// kernels, degenerate cases included.
#include "collision/distance_kernels.hpp"
#include "elements/lane_math.hpp"

namespace taut::collision {

using elements::V3T;

/// Squared distance from p to segment a-b (a point where a = b).
template <class T>
TAUT_KERNEL T point_segment_distance2_lane(const V3T<T>& p, const V3T<T>& a, const V3T<T>& b) {
  using std::max, std::min;
  using elements::select;
  const V3T<T> ab = b - a, ap = p - a;
  const T ll = elements::dot(ab, ab);
  const T t = min(max(elements::dot(ap, ab) / select(ll > T(0), ll, T(1)), T(0)), T(1));
  const V3T<T> d = ap - t * ab;
  return elements::dot(d, d);
}

/// Squared distance from p to triangle (a, b, c).
template <class T>
TAUT_KERNEL T point_triangle_distance2_lane(const V3T<T>& p, const V3T<T>& a, const V3T<T>& b, const V3T<T>& c) {
  using std::min;
  using elements::select;
  const T edges = min(min(point_segment_distance2_lane(p, a, b), point_segment_distance2_lane(p, b, c)),
                      point_segment_distance2_lane(p, c, a));
  const V3T<T> n = elements::cross(b - a, c - a);
  const T nn = elements::dot(n, n);
  // p's projection lies inside where it is on the inner side of every edge (the component of p
  // along n drops out of each triple product).
  const T ea = elements::dot(elements::cross(b - a, p - a), n), eb = elements::dot(elements::cross(c - b, p - b), n),
          ec = elements::dot(elements::cross(a - c, p - c), n);
  // A sliver (distance_kernels.hpp, sliver_sin2): its edges alone, as there.
  const T flat = T(sliver_sin2) * elements::dot(b - a, b - a) * elements::dot(c - a, c - a);
  const auto inside = (ea >= T(0)) && (eb >= T(0)) && (ec >= T(0)) && (nn > flat);
  const T h = elements::dot(p - a, n);
  const T height2 = h * h / select(nn > T(0), nn, T(1));
  return select(inside, min(height2, edges), edges);
}

/// Squared distance between segments p0-p1 and q0-q1.
template <class T>
TAUT_KERNEL T segment_segment_distance2_lane(const V3T<T>& p0, const V3T<T>& p1, const V3T<T>& q0, const V3T<T>& q1) {
  using std::max, std::min;
  using elements::select;
  const V3T<T> d1 = p1 - p0, d2 = q1 - q0, r = p0 - q0;
  const T a = elements::dot(d1, d1), e = elements::dot(d2, d2), f = elements::dot(d2, r), c = elements::dot(d1, r),
          b = elements::dot(d1, d2);
  const T tiny(1e-30), zero(0), one(1);
  const auto p_point = a <= tiny, q_point = e <= tiny;
  const T a_safe = select(p_point, one, a), e_safe = select(q_point, one, e);
  auto clamp01 = [&](const T& v) { return min(max(v, zero), one); };
  const T denom = a * e - b * b;
  const T s0 = select(denom > T(1e-14) * a * e, clamp01((b * f - c * e) / select(denom > zero, denom, one)), zero);
  const T t0 = (b * s0 + f) / e_safe;
  T s = select(t0 < zero, clamp01(-c / a_safe), select(t0 > one, clamp01((b - c) / a_safe), s0));
  T t = clamp01(t0);
  // A segment that is a point: the other's closest point to it (both points: the two).
  s = select(p_point, zero, select(q_point, clamp01(-c / a_safe), s));
  t = select(p_point, select(q_point, zero, clamp01(f / e_safe)), select(q_point, zero, t));
  const V3T<T> diff = r + s * d1 - t * d2;
  return elements::dot(diff, diff);
}

}  // namespace taut::collision
