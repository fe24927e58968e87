#pragma once
// The lane machinery of the position-based schedules: the solver's particle rows (x, y, z and the
// inverse mass w, 32 bytes each), the gathers and stores of a block of `lanes` constraints'
// particles (AVX-512 transposes where available, lane by lane otherwise), and where a
// projection's correction goes (Gauss-Seidel: into x; Jacobi: into an accumulator). Written once
// over every element kernel (src/solvers/pbd/projection_blocks.hpp); the seam a GPU schedule
// replaces.
#include <taut/types.hpp>

#include "elements/lane_math.hpp"

// The AVX-512 gathers convert native_simd<double> to and from __m512d, so they need stdx lanes.
#if TAUT_STDX_LANES && defined(__AVX512F__) && defined(__AVX512VL__) && defined(__AVX512DQ__) && \
    !defined(TAUT_NO_INTRINSICS)
#include <immintrin.h>
#define TAUT_AVX512_LANES 1
#else
#define TAUT_AVX512_LANES 0
#endif

#include <algorithm>
#include <array>
#include <vector>

namespace taut::schedule {

using elements::RealLanes;
using elements::V3T;
inline constexpr int lanes = int(RealLanes::size());

// The sweeps work on the solver's own copy of the positions, four reals per particle: x, y, z
// and the inverse mass w. One 32-byte row per particle lets a block load a lane's particle, w
// included, in one aligned access and turn eight rows into x, y, z, w lanes with a 4 x 4
// transpose in registers; the state's array of Vec3 (24 bytes, w elsewhere) took 1.4x as long
// per distance projection (docs/benchmarks.md).
constexpr int row = 4;
inline Eigen::Map<Vec3> at(Real* x, Index i) { return Eigen::Map<Vec3>(x + row * std::size_t(i)); }
inline Eigen::Map<const Vec3> at(const Real* x, Index i) { return Eigen::Map<const Vec3>(x + row * std::size_t(i)); }

// Lane access for T = Real (one lane) and T = RealLanes: gathers and stores of particle rows by
// index (lane l's particle is idx[S * l]: S is the constraint's arity and idx points into the
// model's index rows, so full blocks read their indices in place), and contiguous loads and
// stores of per-constraint data (a tail block of `count` < width lanes repeats its last
// constraint in the spare lanes).
template <class T> struct LaneOps;
template <> struct LaneOps<Real> {
  static constexpr int width = 1;
  template <int S> static void gather(const Real* x, const Index* idx, V3T<Real>& p, Real& w) {
    const Real* r = x + row * std::size_t(idx[0]);
    p = {r[0], r[1], r[2]};
    w = r[3];
  }
  template <int S> static void store(Real* x, const Index* idx, const V3T<Real>& p, Real w, int) {
    Real* r = x + row * std::size_t(idx[0]);
    r[0] = p.x, r[1] = p.y, r[2] = p.z, r[3] = w;
  }
  static Real load(const Real* v, int) { return *v; }
  static void store(Real* v, Real value, int) { *v = value; }
};
template <> struct LaneOps<RealLanes> {
  static constexpr int width = int(RealLanes::size());
  TAUT_KERNEL static RealLanes load(const Real* v, int count) {
    if (count == width) return RealLanes(v, elements::element_aligned);
    return RealLanes([&](auto l) { return v[std::min(int(l), count - 1)]; });
  }
  TAUT_KERNEL static void store(Real* v, const RealLanes& value, int count) {
    if (count == width) return value.copy_to(v, elements::element_aligned);
    for (int l = 0; l < count; ++l) v[l] = value[l];
  }
#if TAUT_AVX512_LANES
  static_assert(std::is_same_v<Real, double> && width == 8, "the transposes assume 8 double lanes");
  // Rows k and k+4 share a 512-bit register; unpacks and two-source permutes finish the 4 x 4
  // transposes (12 shuffles for 32 values).
  TAUT_KERNEL static __m512i lo() { return _mm512_setr_epi64(0, 1, 8, 9, 4, 5, 12, 13); }
  TAUT_KERNEL static __m512i hi() { return _mm512_setr_epi64(2, 3, 10, 11, 6, 7, 14, 15); }
  template <int S>
  TAUT_KERNEL static void gather(const Real* x, const Index* idx, V3T<RealLanes>& p, RealLanes& w) {
    auto r = [&](int l) { return _mm256_load_pd(x + row * std::size_t(idx[S * l])); };
    __m512d z[4];
    for (int k = 0; k < 4; ++k) z[k] = _mm512_insertf64x4(_mm512_castpd256_pd512(r(k)), r(k + 4), 1);
    const __m512d t0 = _mm512_unpacklo_pd(z[0], z[1]);  // x0 x1 z0 z1 | x4 x5 z4 z5
    const __m512d t1 = _mm512_unpackhi_pd(z[0], z[1]);  // y0 y1 w0 w1 | y4 y5 w4 w5
    const __m512d t2 = _mm512_unpacklo_pd(z[2], z[3]);  // x2 x3 z2 z3 | x6 x7 z6 z7
    const __m512d t3 = _mm512_unpackhi_pd(z[2], z[3]);
    p = {RealLanes(_mm512_permutex2var_pd(t0, lo(), t2)), RealLanes(_mm512_permutex2var_pd(t1, lo(), t3)),
         RealLanes(_mm512_permutex2var_pd(t0, hi(), t2))};
    w = RealLanes(_mm512_permutex2var_pd(t1, hi(), t3));
  }
  // The inverse transpose and eight aligned row stores. All lanes are stored: a tail block's
  // spare lanes repeat its last constraint, so they store that row's value again.
  template <int S>
  TAUT_KERNEL static void store(Real* x, const Index* idx, const V3T<RealLanes>& p, const RealLanes& w, int) {
    const __m512d X = static_cast<__m512d>(p.x), Y = static_cast<__m512d>(p.y), Z = static_cast<__m512d>(p.z),
                  W = static_cast<__m512d>(w);
    const __m512d t0 = _mm512_permutex2var_pd(X, lo(), Z), t2 = _mm512_permutex2var_pd(X, hi(), Z);
    const __m512d t1 = _mm512_permutex2var_pd(Y, lo(), W), t3 = _mm512_permutex2var_pd(Y, hi(), W);
    const __m512d z[4] = {_mm512_unpacklo_pd(t0, t1), _mm512_unpackhi_pd(t0, t1), _mm512_unpacklo_pd(t2, t3),
                          _mm512_unpackhi_pd(t2, t3)};
    for (int k = 0; k < 4; ++k) {
      _mm256_store_pd(x + row * std::size_t(idx[S * k]), _mm512_castpd512_pd256(z[k]));
      _mm256_store_pd(x + row * std::size_t(idx[S * (k + 4)]), _mm512_extractf64x4_pd(z[k], 1));
    }
  }
#else
  template <int S>
  TAUT_KERNEL static void gather(const Real* x, const Index* idx, V3T<RealLanes>& p, RealLanes& w) {
    auto lane = [&](int c) { return RealLanes([&](auto l) { return x[row * std::size_t(idx[S * int(l)]) + c]; }); };
    p = {lane(0), lane(1), lane(2)};
    w = lane(3);
  }
  template <int S>
  TAUT_KERNEL static void store(Real* x, const Index* idx, const V3T<RealLanes>& p, const RealLanes& w, int count) {
    for (int l = 0; l < count; ++l) {
      Real* r = x + row * std::size_t(idx[S * l]);
      r[0] = p.x[l], r[1] = p.y[l], r[2] = p.z[l], r[3] = w[l];
    }
  }
#endif
};

// Where corrections go: straight into x (Gauss-Seidel) or into an accumulator (Jacobi). Both
// are particle rows (`row` reals each).
struct Sweep {
  Real* x;             // positions read (and written, Gauss-Seidel)
  Real* out;           // positions or accumulator written
  const Real* w;       // inverse masses (the model's; the rows carry a copy)
  Real inv_h2;         // 1/h^2 for XPBD, 0 for PBD (alpha~ = 0)
  bool xpbd;
  const Vec3* pin_target;  // (pins) this substep's compliant pin targets
  Vec3* inequality_dx;     // (n) displacement of the inequality projections (tethers, contacts)
};

// out[idx] += d: Gauss-Seidel adds to the rows (p, w) it gathered (no second load), Jacobi to
// its accumulator.
template <class T, int S>
TAUT_KERNEL void add_correction(const Sweep& s, const Index* idx, const V3T<T>& p, const T& w, const V3T<T>& d,
                                int count) {
  using L = LaneOps<T>;
  if (s.out == s.x) return L::template store<S>(s.out, idx, p + d, w, count);
  V3T<T> acc;
  T unused;
  L::template gather<S>(s.out, idx, acc, unused);
  L::template store<S>(s.out, idx, acc + d, unused, count);
}

// The index rows of a block: the model's own for a full block, else the tail's rows with the
// last one repeated into the spare lanes.
template <int W, std::size_t N>
TAUT_KERNEL const Index* block_indices(const std::vector<std::array<Index, N>>& particles, Index j0, int count,
                                       std::array<Index, N> (&tail)[W]) {
  if (count == W) return particles[j0].data();
  for (int l = 0; l < W; ++l) tail[l] = particles[j0 + std::min(l, count - 1)];
  return tail[0].data();
}

}  // namespace taut::schedule
