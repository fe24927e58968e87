#pragma once
// Math for constraint kernels, written once as templates on the scalar type T: T = Real for the
// scalar API, T = RealLanes for the solvers' lane loops, which run one constraint per SIMD lane.
// Branch-free: conditions are masks and `select`, divisions get safe denominators.
//
// RealLanes is std::experimental::native_simd<Real> where <experimental/simd> exists, else (or
// with TAUT_PORTABLE_LANES defined) FixedLanes below, a plain fixed-width array type that the
// compiler vectorises on its own.
#include <taut/types.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <type_traits>

#if !defined(TAUT_PORTABLE_LANES) && defined(__has_include)
#if __has_include(<experimental/simd>)
#include <experimental/simd>
#define TAUT_STDX_LANES 1
#endif
#endif
#ifndef TAUT_STDX_LANES
#define TAUT_STDX_LANES 0
#endif

// Kernels are small and called inside lane loops: always inline them (GCC otherwise keeps
// SIMD-typed helpers out of line and pays a call per block).
#if defined(__GNUC__) || defined(__clang__)
#define TAUT_KERNEL __attribute__((always_inline)) inline
#elif defined(_MSC_VER)
#define TAUT_KERNEL __forceinline
#else
#define TAUT_KERNEL inline
#endif

namespace taut::elements {

/// W lanes of T in an array; every operation is a loop over the lanes. Comparisons give a
/// FixedMask. The interface is the part of std::experimental::simd the kernels use.
template <int W>
struct FixedMask {
  bool m[W];
  TAUT_KERNEL bool operator[](int l) const { return m[l]; }
  TAUT_KERNEL friend FixedMask operator&&(const FixedMask& a, const FixedMask& b) {
    FixedMask r;
    for (int l = 0; l < W; ++l) r.m[l] = a.m[l] && b.m[l];
    return r;
  }
  TAUT_KERNEL friend FixedMask operator||(const FixedMask& a, const FixedMask& b) {
    FixedMask r;
    for (int l = 0; l < W; ++l) r.m[l] = a.m[l] || b.m[l];
    return r;
  }
  TAUT_KERNEL friend FixedMask operator!(const FixedMask& a) {
    FixedMask r;
    for (int l = 0; l < W; ++l) r.m[l] = !a.m[l];
    return r;
  }
};

/// Tag of the contiguous load constructor and copy_to (as stdx::element_aligned).
struct FixedElementAligned {};

template <class T, int W>
struct FixedLanes {
  static_assert(W > 0 && (W & (W - 1)) == 0, "lane widths are powers of two");
  using value_type = T;
  using mask_type = FixedMask<W>;
  alignas(sizeof(T) * W) T v[W];

  static constexpr std::size_t size() { return W; }
  FixedLanes() = default;
  TAUT_KERNEL FixedLanes(T s) {  // broadcast (implicit, as in stdx::simd)
    for (int l = 0; l < W; ++l) v[l] = s;
  }
  /// Lane l = gen(l).
  template <class G, std::enable_if_t<std::is_invocable_v<const G&, int>, int> = 0>
  TAUT_KERNEL explicit FixedLanes(const G& gen) {
    for (int l = 0; l < W; ++l) v[l] = T(gen(l));
  }
  TAUT_KERNEL FixedLanes(const T* p, FixedElementAligned) {
    for (int l = 0; l < W; ++l) v[l] = p[l];
  }
  TAUT_KERNEL void copy_to(T* p, FixedElementAligned) const {
    for (int l = 0; l < W; ++l) p[l] = v[l];
  }
  TAUT_KERNEL T operator[](int l) const { return v[l]; }

#define TAUT_FIXED_LANES_BINARY(op)                                                  \
  TAUT_KERNEL friend FixedLanes operator op(const FixedLanes& a, const FixedLanes& b) { \
    FixedLanes r;                                                                    \
    for (int l = 0; l < W; ++l) r.v[l] = a.v[l] op b.v[l];                           \
    return r;                                                                        \
  }
  TAUT_FIXED_LANES_BINARY(+)
  TAUT_FIXED_LANES_BINARY(-)
  TAUT_FIXED_LANES_BINARY(*)
  TAUT_FIXED_LANES_BINARY(/)
#undef TAUT_FIXED_LANES_BINARY
#define TAUT_FIXED_LANES_COMPARE(op)                                                 \
  TAUT_KERNEL friend mask_type operator op(const FixedLanes& a, const FixedLanes& b) { \
    mask_type r;                                                                     \
    for (int l = 0; l < W; ++l) r.m[l] = a.v[l] op b.v[l];                           \
    return r;                                                                        \
  }
  TAUT_FIXED_LANES_COMPARE(<)
  TAUT_FIXED_LANES_COMPARE(<=)
  TAUT_FIXED_LANES_COMPARE(>)
  TAUT_FIXED_LANES_COMPARE(>=)
  TAUT_FIXED_LANES_COMPARE(==)
  TAUT_FIXED_LANES_COMPARE(!=)
#undef TAUT_FIXED_LANES_COMPARE
  TAUT_KERNEL friend FixedLanes operator-(const FixedLanes& a) {
    FixedLanes r;
    for (int l = 0; l < W; ++l) r.v[l] = -a.v[l];
    return r;
  }
  // Hidden friends, found by ADL beside `using std::sqrt` etc. (non-templates win over std's).
  TAUT_KERNEL friend FixedLanes sqrt(const FixedLanes& a) {
    FixedLanes r;
    for (int l = 0; l < W; ++l) r.v[l] = std::sqrt(a.v[l]);
    return r;
  }
  TAUT_KERNEL friend FixedLanes abs(const FixedLanes& a) {
    FixedLanes r;
    for (int l = 0; l < W; ++l) r.v[l] = std::abs(a.v[l]);
    return r;
  }
  TAUT_KERNEL friend FixedLanes copysign(const FixedLanes& a, const FixedLanes& b) {
    FixedLanes r;
    for (int l = 0; l < W; ++l) r.v[l] = std::copysign(a.v[l], b.v[l]);
    return r;
  }
  // As std::min/max and stdx::min/max for ordered values: max(a, b) = a < b ? b : a.
  TAUT_KERNEL friend FixedLanes max(const FixedLanes& a, const FixedLanes& b) {
    FixedLanes r;
    for (int l = 0; l < W; ++l) r.v[l] = a.v[l] < b.v[l] ? b.v[l] : a.v[l];
    return r;
  }
  TAUT_KERNEL friend FixedLanes min(const FixedLanes& a, const FixedLanes& b) {
    FixedLanes r;
    for (int l = 0; l < W; ++l) r.v[l] = b.v[l] < a.v[l] ? b.v[l] : a.v[l];
    return r;
  }
  /// c ? a : b, per lane.
  TAUT_KERNEL friend FixedLanes select(const mask_type& c, const FixedLanes& a, const FixedLanes& b) {
    FixedLanes r;
    for (int l = 0; l < W; ++l) r.v[l] = c.m[l] ? a.v[l] : b.v[l];
    return r;
  }
};

/// The widest vector register of the target, in lanes of T (FixedLanes' native width).
template <class T>
inline constexpr int native_lane_count =
#if defined(__AVX512F__)
    int(64 / sizeof(T));
#elif defined(__AVX__)
    int(32 / sizeof(T));
#else
    int(16 / sizeof(T));
#endif

/// The kernels' lane type for scalar type S, and the tag of its contiguous loads and stores.
#if TAUT_STDX_LANES
namespace stdx = std::experimental;
template <class S> using NativeLanes = stdx::native_simd<S>;
inline constexpr stdx::element_aligned_tag element_aligned{};
#else
template <class S> using NativeLanes = FixedLanes<S, native_lane_count<S>>;
inline constexpr FixedElementAligned element_aligned{};
#endif
using RealLanes = NativeLanes<Real>;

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
template <class T, int W> struct lane_scalar<FixedLanes<T, W>> { using type = T; };
#if TAUT_STDX_LANES
template <class T, class A> struct lane_scalar<stdx::simd<T, A>> { using type = T; };
#endif
template <class T> using lane_scalar_t = typename lane_scalar<T>::type;

/// c ? a : b, per lane.
TAUT_KERNEL Real select(bool c, Real a, Real b) { return c ? a : b; }
TAUT_KERNEL float select(bool c, float a, float b) { return c ? a : b; }
#if TAUT_STDX_LANES
template <class T, class A>
TAUT_KERNEL stdx::simd<T, A> select(const stdx::simd_mask<T, A>& c, const stdx::simd<T, A>& a, const stdx::simd<T, A>& b) {
#if defined(__clang__) && defined(__GLIBCXX__)
  // Not where(): libstdc++'s masked assignment ends in _S_blend_avx512 (GCC 12's
  // experimental/bits/simd_x86.h:623-625), which under clang is `k ? a : b` on the whole
  // AVX-512 bitmask, one choice for all lanes, and the wrong one: where(c, r) = a left r = b
  // whenever any lane of c was set, so every distance and bending kernel returned 0 for all
  // lanes. A per-lane choice through the generator is correct for every ABI.
  return stdx::simd<T, A>([&](auto l) { return c[l] ? a[l] : b[l]; });
#else
  stdx::simd<T, A> r = b;
  stdx::where(c, r) = a;
  return r;
#endif
}
#endif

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
