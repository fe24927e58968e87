#pragma once
// Math for constraint kernels, written once as templates on the scalar type T: T = Real for the
// scalar API, T = std::experimental::native_simd<Real> for the solvers' lane loops, which run one
// constraint per SIMD lane. Branch-free: conditions are masks and `select`, divisions get safe
// denominators.
#include <taut/types.hpp>

#include <cmath>
#include <experimental/simd>
#include <limits>

// Kernels are small and called inside lane loops: always inline them (GCC otherwise keeps
// SIMD-typed helpers out of line and pays a call per block).
#define TAUT_KERNEL __attribute__((always_inline)) inline

namespace taut::elements {

namespace stdx = std::experimental;
using RealLanes = stdx::native_simd<Real>;

template <class T>
struct V3T {
  T x, y, z;
};
using V3 = V3T<Real>;

template <class T> TAUT_KERNEL V3T<T> operator+(const V3T<T>& a, const V3T<T>& b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
template <class T> TAUT_KERNEL V3T<T> operator-(const V3T<T>& a, const V3T<T>& b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
template <class T> TAUT_KERNEL V3T<T> operator*(const T& s, const V3T<T>& a) { return {s * a.x, s * a.y, s * a.z}; }
template <class T> TAUT_KERNEL T dot(const V3T<T>& a, const V3T<T>& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
template <class T> TAUT_KERNEL V3T<T> cross(const V3T<T>& a, const V3T<T>& b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
inline V3 v3(const Vec3& v) { return {v[0], v[1], v[2]}; }
inline Vec3 vec3(const V3& v) { return Vec3(v.x, v.y, v.z); }

/// The scalar type of a lane type: T itself, or the element type of a simd.
template <class T> struct lane_scalar { using type = T; };
template <class T, class A> struct lane_scalar<stdx::simd<T, A>> { using type = T; };
template <class T> using lane_scalar_t = typename lane_scalar<T>::type;

/// c ? a : b, per lane.
TAUT_KERNEL Real select(bool c, Real a, Real b) { return c ? a : b; }
TAUT_KERNEL float select(bool c, float a, float b) { return c ? a : b; }
template <class T, class A>
TAUT_KERNEL stdx::simd<T, A> select(const stdx::simd_mask<T, A>& c, const stdx::simd<T, A>& a, const stdx::simd<T, A>& b) {
  stdx::simd<T, A> r = b;
  stdx::where(c, r) = a;
  return r;
}

/// atan2 without branches or library calls, within 2 ulp of libm (Cephes atan: reduction to
/// |t| <= tan(pi/8) and a [4/5] rational approximation, Moshier 1989), so it vectorises. Two
/// divisions (test LaneMath.Atan2MatchesLibm).
template <class T>
TAUT_KERNEL T atan2_lane(const T& y, const T& x) {
  using std::abs, std::copysign, std::max, std::min;
  const T pi(3.14159265358979323846), pi_2(1.57079632679489661923), pi_4(0.78539816339744830962);
  const T more_bits(6.123233995736765886130e-17);  // pi/2 - double(pi/2)
  const T zero(0), one(1);
  const T ax = abs(x), ay = abs(y);
  const T hi = max(ax, ay), lo = min(ax, ay);
  // a = lo / hi in [0, 1] (0 when x = y = 0); above 0.66 reduced to t = (a - 1) / (a + 1),
  // written as (lo - hi) / (lo + hi) so both cases take one division.
  const auto reduce = lo > T(0.66) * hi;
  const T t = select(reduce, lo - hi, lo) / select(reduce, lo + hi, select(hi > zero, hi, one));
  const T z = t * t;
  const T p = (((T(-8.750608600031904122785e-1) * z - T(1.615753718733365076637e1)) * z -
                T(7.500855792314704667340e1)) * z - T(1.228866684490136173410e2)) * z -
              T(6.485021904942025371773e1);
  const T q = ((((z + T(2.485846490142306297962e1)) * z + T(1.650270098316988542046e2)) * z +
                T(4.328810604912902668951e2)) * z + T(4.853903996359136964868e2)) * z +
              T(1.945506571482613964425e2);
  T r = t + t * z * p / q;
  r = select(reduce, r + pi_4 + T(0.5) * more_bits, r);
  r = select(ay > ax, pi_2 - r + more_bits, r);
  r = select(x < zero, pi - r, r);
  return copysign(r, y);
}

}  // namespace taut::elements
