// The position-based solve (METHODS.md sections 3-4) of one substep of the step pipeline
// (include/taut/solver.hpp), which has predicted y and found the contacts:
//   start     x <- y, lambda <- 0
//   iterate   project distance, bending and pin batches colour by colour, then the contacts
// (the pipeline then sets v = (x - x_n) / h).
// Constraints are stored colour by colour (model/coloring.hpp). A sweep takes each colour in
// blocks of `lanes` constraints: gather the particles' rows (the solver's copy of x with the
// inverse masses), run the kernel across the lanes (vectorised), store the corrected rows.
// Constraints of one colour share no particle, so a block is exact Gauss-Seidel, and blocks of
// one colour may run on different threads with bit-identical results.
#include "solvers/pbd/position_based_solver.hpp"

#include <taut/error.hpp>

#include "collision/contacts.hpp"
#include "elements/element_types.hpp"

#include <omp.h>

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
#include <cmath>

namespace taut {

using elements::Pin;

namespace {

using elements::RealLanes;
using elements::V3T;
constexpr int lanes = int(RealLanes::size());

// The sweeps work on the solver's own copy of the positions, four reals per particle: x, y, z
// and the inverse mass w. One 32-byte row per particle lets a block load a lane's particle, w
// included, in one aligned access and turn eight rows into x, y, z, w lanes with a 4 x 4
// transpose in registers; the state's array of Vec3 (24 bytes, w elsewhere) took 1.4x as long
// per distance projection (docs/benchmarks.md).
constexpr int row = 4;
Eigen::Map<Vec3> at(Real* x, Index i) { return Eigen::Map<Vec3>(x + row * std::size_t(i)); }
Eigen::Map<const Vec3> at(const Real* x, Index i) { return Eigen::Map<const Vec3>(x + row * std::size_t(i)); }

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

// Distance constraints [begin, end) of one colour, `width` at a time (T = Real: one at a time,
// for the overflow group). The tail block repeats the last constraint in its spare lanes.
template <class T>
void distance_block(const DistanceBatch& d, Index begin, Index end, const Real* scale, Real* lambda, const Sweep& s) {
  using L = LaneOps<T>;
  constexpr int W = L::width;
  std::array<Index, 2> tail[W];
  for (Index j0 = begin; j0 < end; j0 += W) {
    const int count = int(std::min<Index>(W, end - j0));
    const Index* p = block_indices<W>(d.particles, j0, count, tail);
    const Index *ia = p, *ib = p + 1;
    V3T<T> xa, xb;
    T wa, wb;
    L::template gather<2>(s.x, ia, xa, wa);
    L::template gather<2>(s.x, ib, xb, wb);
    const T at = L::load(d.compliance.data() + j0, count) * T(s.inv_h2);
    const T lam = L::load(lambda + j0, count);
    V3T<T> n;
    const T dl = elements::Distance::solve<T>(xa, xb, wa, wb, L::load(d.rest_length.data() + j0, count), at, lam, n);
    const T sdl = L::load(scale + j0, count) * dl;
    if (s.xpbd) L::store(lambda + j0, lam + sdl, count);
    add_correction<T, 2>(s, ia, xa, wa, (wa * sdl) * n, count);
    add_correction<T, 2>(s, ib, xb, wb, (-(wb * sdl)) * n, count);
  }
}

template <class T>
void bending_block(const BendingBatch& b, Index begin, Index end, const Real* scale, Real* lambda, const Sweep& s) {
  using L = LaneOps<T>;
  constexpr int W = L::width;
  std::array<Index, 4> tail[W];
  for (Index j0 = begin; j0 < end; j0 += W) {
    const int count = int(std::min<Index>(W, end - j0));
    const Index* p = block_indices<W>(b.particles, j0, count, tail);
    V3T<T> x[4];
    T w[4];
    for (int k = 0; k < 4; ++k) L::template gather<4>(s.x, p + k, x[k], w[k]);
    const T at = L::load(b.compliance.data() + j0, count) * T(s.inv_h2);
    const T lam = L::load(lambda + j0, count);
    V3T<T> g[4];
    const T dl = elements::Bending::solve<T>(x[0], x[1], x[2], x[3], w[0], w[1], w[2], w[3],
                                             L::load(b.rest_angle.data() + j0, count), at, lam, g[0], g[1], g[2], g[3]);
    const T sdl = L::load(scale + j0, count) * dl;
    if (s.xpbd) L::store(lambda + j0, lam + sdl, count);
    for (int k = 0; k < 4; ++k) add_correction<T, 4>(s, p + k, x[k], w[k], (w[k] * sdl) * g[k], count);
  }
}

void pin_block(const PinBatch& pins, Index begin, Index end, const Real* scale, Real* lambdas, const Sweep& s) {
  for (Index j = begin; j < end; ++j) {
    const Index i = pins.particle[j];
    Eigen::Map<Vec3> lambda(lambdas + 3 * std::size_t(j));
    Vec3 dx;
    // PBD has no compliance: it treats a compliant pin as hard (alpha~ = 0).
    const Vec3 dl = Pin::project(at(s.x, i), s.w[i], s.pin_target[j], pins.compliance[j] * s.inv_h2,
                                 s.xpbd ? Vec3(lambda) : Vec3::Zero(), dx);
    if (s.xpbd) lambda += scale[j] * dl;
    at(s.out, i) += scale[j] * dx;
  }
}

// Tethers [begin, end) of one colour: hard and unilateral (no multiplier); the displacement is
// kept with the contacts' (`inequality_dx`) for the primal residual and correction.
void tether_block(const TetherBatch& t, Index begin, Index end, const Real* scale, const Sweep& s) {
  for (Index j = begin; j < end; ++j) {
    const Index i = t.particles[j][0], a = t.particles[j][1];
    const Vec3 dx = scale[j] * elements::Tether::project(at(s.x, i), at(s.x, a), t.max_length[j]);
    at(s.out, i) += dx;
    s.inequality_dx[i] += dx;
  }
}

// Tetrahedra [begin, end) of one colour, one at a time (a block solve each).
template <class Constraint>
void tet_block(const TetBatch& t, Index begin, Index end, const Real* scale, Real* lambda, const Sweep& s) {
  const int stride = elements::tet_lambda_stride(t.material);
  for (Index j = begin; j < end; ++j) {
    const auto& p = t.particles[j];
    const std::array<Vec3, 4> x{at(s.x, p[0]), at(s.x, p[1]), at(s.x, p[2]), at(s.x, p[3])};
    const Real w[4] = {s.w[p[0]], s.w[p[1]], s.w[p[2]], s.w[p[3]]};
    std::array<Vec3, 4> dx;
    Constraint::project(x, w, t.rest_inverse[j], t.rest_volume[j], {t.mu[j], t.lambda[j]}, s.inv_h2,
                        lambda + std::size_t(j) * stride, scale[j], dx);
    for (int k = 0; k < 4; ++k) at(s.out, p[k]) += dx[k];
  }
}

// Membranes [begin, end) of one colour, one 3 x 3 block solve each.
void membrane_block(const MembraneBatch& t, Index begin, Index end, const Real* scale, Real* lambda, const Sweep& s) {
  for (Index j = begin; j < end; ++j) {
    const auto& p = t.particles[j];
    const std::array<Vec3, 3> x{at(s.x, p[0]), at(s.x, p[1]), at(s.x, p[2])};
    const Real w[3] = {s.w[p[0]], s.w[p[1]], s.w[p[2]]};
    std::array<Vec3, 3> dx;
    elements::Membrane::project(x, w, elements::Membrane::rest_matrix(t.rest_inverse[j]), t.measure[j],
                                {t.mu[j], t.lambda[j]}, s.inv_h2, lambda + 3 * std::size_t(j), scale[j], dx);
    for (int k = 0; k < 3; ++k) at(s.out, p[k]) += dx[k];
  }
}

void volume_block(const VolumeBatch& v, Index begin, Index end, const Real* scale, Real* lambda, const Sweep& s) {
  for (Index j = begin; j < end; ++j) {
    const auto& p = v.particles[j];
    const std::array<Vec3, 4> x{at(s.x, p[0]), at(s.x, p[1]), at(s.x, p[2]), at(s.x, p[3])};
    const Real w[4] = {s.w[p[0]], s.w[p[1]], s.w[p[2]], s.w[p[3]]};
    std::array<Vec3, 4> dx;
    elements::VolumeConstraint::project(x, w, v.rest_inverse[j], v.compliance[j] * s.inv_h2, lambda[j], scale[j], dx);
    for (int k = 0; k < 4; ++k) at(s.out, p[k]) += dx[k];
  }
}

// Runs `block(begin, end)` over every colour of a batch. Parallel: called inside a parallel
// region, each colour's blocks are shared among the threads (`omp for` ends with a barrier).
// Serial: no OpenMP construct at all (small models would pay for its bookkeeping per colour).
template <bool Parallel, class Batch, class Block, class Single>
void for_each_color(const Batch& batch, bool backward, const Block& block, const Single& single) {
  const std::size_t groups = batch.color_count();
  for (std::size_t step = 0; step < groups; ++step) {
    const std::size_t c = backward ? groups - 1 - step : step;
    const Index begin = batch.color_begin[c], end = batch.color_begin[c + 1];
    if (batch.has_overflow && c + 1 == groups) {
      // Constraints that found no free colour: serial, one at a time.
      if constexpr (Parallel) {
#pragma omp single
        single(begin, end);
      } else {
        single(begin, end);
      }
      continue;
    }
    if constexpr (Parallel) {
      // Each thread takes one contiguous run of whole blocks (one call, not one per block).
      const Index blocks = (end - begin + lanes - 1) / lanes;
      const Index t = omp_get_thread_num(), threads = omp_get_num_threads();
      const Index first = begin + blocks * t / threads * lanes, last = begin + blocks * (t + 1) / threads * lanes;
      if (first < last) block(first, std::min(end, last));
#pragma omp barrier
    } else {
      block(begin, end);
    }
  }
}

// One batch of each element type through its block function, colour by colour: distance and
// bending constraints `lanes` at a time (one at a time in the serial overflow group), the others
// one at a time.
template <bool Parallel>
void sweep_batch(const DistanceBatch& d, Real* lambda, const Real* scale, const Sweep& s, bool backward) {
  for_each_color<Parallel>(
      d, backward, [&](Index b, Index e) { distance_block<RealLanes>(d, b, e, scale, lambda, s); },
      [&](Index b, Index e) { distance_block<Real>(d, b, e, scale, lambda, s); });
}
template <bool Parallel>
void sweep_batch(const BendingBatch& bb, Real* lambda, const Real* scale, const Sweep& s, bool backward) {
  for_each_color<Parallel>(
      bb, backward, [&](Index b, Index e) { bending_block<RealLanes>(bb, b, e, scale, lambda, s); },
      [&](Index b, Index e) { bending_block<Real>(bb, b, e, scale, lambda, s); });
}
template <bool Parallel>
void sweep_batch(const PinBatch& pins, Real* lambda, const Real* scale, const Sweep& s, bool backward) {
  auto block = [&](Index b, Index e) { pin_block(pins, b, e, scale, lambda, s); };
  for_each_color<Parallel>(pins, backward, block, block);
}
template <bool Parallel>
void sweep_batch(const TetherBatch& t, Real*, const Real* scale, const Sweep& s, bool backward) {
  auto block = [&](Index b, Index e) { tether_block(t, b, e, scale, s); };
  for_each_color<Parallel>(t, backward, block, block);
}
template <bool Parallel>
void sweep_batch(const MembraneBatch& m, Real* lambda, const Real* scale, const Sweep& s, bool backward) {
  auto block = [&](Index b, Index e) { membrane_block(m, b, e, scale, lambda, s); };
  for_each_color<Parallel>(m, backward, block, block);
}
template <bool Parallel>
void sweep_batch(const VolumeBatch& v, Real* lambda, const Real* scale, const Sweep& s, bool backward) {
  auto block = [&](Index b, Index e) { volume_block(v, b, e, scale, lambda, s); };
  for_each_color<Parallel>(v, backward, block, block);
}
template <bool Parallel>
void sweep_batch(const TetBatch& t, Real* lambda, const Real* scale, const Sweep& s, bool backward) {
  auto run = [&](auto constraint) {
    auto block = [&](Index b, Index e) { tet_block<decltype(constraint)>(t, b, e, scale, lambda, s); };
    for_each_color<Parallel>(t, backward, block, block);
  };
  switch (t.material) {
    case SolidMaterial::stvk: run(elements::StvkConstraint{}); break;
    case SolidMaterial::neo_hookean: run(elements::NeoHookeanConstraints{}); break;
    case SolidMaterial::corotated: run(elements::CorotatedConstraints{}); break;
  }
}

// Every index in [0, n): shared among the threads (Parallel) or in one loop.
template <bool Parallel, class F>
void for_each_index(Index n, const F& f) {
  if constexpr (Parallel) {
#pragma omp for schedule(static)
    for (Index i = 0; i < n; ++i) f(i);
  } else {
    for (Index i = 0; i < n; ++i) f(i);
  }
}

}  // namespace

IterationScheme parse_scheme(const std::string& name) {
  if (name == "gauss-seidel") return IterationScheme::gauss_seidel;
  if (name == "colored-gauss-seidel") return IterationScheme::colored_gauss_seidel;
  if (name == "symmetric-gauss-seidel") return IterationScheme::symmetric_gauss_seidel;
  if (name == "colored-symmetric-gauss-seidel") return IterationScheme::colored_symmetric_gauss_seidel;
  if (name == "jacobi") return IterationScheme::jacobi;
  throw InputError("solver.scheme", "unknown scheme '" + name + "'");
}

PositionBasedSolver::PositionBasedSolver(PositionBasedKind kind, const SolverDesc& desc, const Model& model)
    : kind_(kind), scheme_(parse_scheme(desc.scheme)), relaxation_(desc.relaxation),
      primal_correction_(desc.primal_correction && kind == PositionBasedKind::xpbd), desc_(desc) {
  prepare(model);
}

void PositionBasedSolver::prepare(const Model& model) {
  if (kind_ == PositionBasedKind::pbd)
    for (const auto& t : model.tets)
      if (t.material == SolidMaterial::neo_hookean)
        throw InputError("solver.name", "pbd projects constraints as hard, and neo-Hookean's pair cannot both hold "
                                        "(|F| = 0 and det F = gamma); use xpbd, or a stvk/corotated material");
  const std::size_t n = model.particle_count();
  contact_dx_.resize(n);
  accumulated_dx_.resize(n);
  rows_.resize(row * n);
  accumulated_rows_.assign(row * n, Real(0));
  scales_for_iterations_ = -1;
  // Multipliers and scales per element type and batch; threads pay a barrier per colour: below
  // ~4k constraints per thread they cost more than they save, so small models run on fewer
  // threads (results do not depend on the count).
  work_ = model.particle_count();
  elements::for_each_element_type([&]<class E>() {
    const auto batches = E::batches(model);
    auto& lambda = lambda_[std::size_t(E::kind)];
    auto& scale = scale_[std::size_t(E::kind)];
    lambda.assign(batches.size(), {});
    scale.assign(batches.size(), {});
    for (std::size_t b = 0; b < batches.size(); ++b) {
      lambda[b].assign(batches[b].size() * std::size_t(E::multipliers(batches[b])), Real(0));
      scale[b].assign(batches[b].size(), Real(0));
      work_ += std::size_t(E::projection_cost) * batches[b].size();
    }
  });
  if (desc_.chebyshev) {
    for (int k = 0; k < 2; ++k) {
      cheb_x_[k].resize(n);
      cheb_lambda_[k] = lambda_;
    }
    cheb_rho_ = desc_.chebyshev_auto ? 0 : desc_.chebyshev_rho;
  }
  prepared(model);
}

std::string PositionBasedSolver::name() const { return kind_ == PositionBasedKind::pbd ? "pbd" : "xpbd"; }

std::string PositionBasedSolver::residual_name() const {
  return kind_ == PositionBasedKind::pbd ? "constraint_norm" : "xpbd_primal";
}

// PBD: stiffness k acts per iteration; k' = 1 - (1 - k)^(1/n) makes the total effect after n
// iterations independent of n (Mueller et al. 2007, sec. 3.3) -- but not of h.
// Jacobi: each constraint's step is scaled by omega / (largest number of constraints on any of
// its particles). One factor per constraint keeps the correction along M^-1 grad C^T, so momentum
// is conserved and XPBD's x - y = M^-1 grad C^T lambda still holds, unlike per-particle averaging.
void PositionBasedSolver::update_scales(const Model& model, int iterations) {
  if (iterations == scales_for_iterations_) return;
  scales_for_iterations_ = iterations;
  const bool pbd = kind_ == PositionBasedKind::pbd;
  std::vector<int> valence;
  if (scheme_ == IterationScheme::jacobi) {
    valence.assign(model.particle_count(), 0);
    elements::for_each_element_type([&]<class E>() {
      elements::for_each_element_of<E>(model, [&](const auto& batch, std::size_t, Index j) {
        for (Index i : E::moved(batch, j)) ++valence[i];
      });
    });
  }
  elements::for_each_element_type([&]<class E>() {
    elements::for_each_element_of<E>(model, [&](const auto& batch, std::size_t b, Index j) {
      Real k = relaxation_ * (pbd ? 1 - std::pow(1 - E::pbd_stiffness(batch, j), Real(1) / iterations) : Real(1));
      if (!valence.empty()) {
        int most = 1;
        for (Index i : E::moved(batch, j)) most = std::max(most, valence[i]);
        k /= most;
      }
      scale_[std::size_t(E::kind)][b][std::size_t(j)] = k;
    });
  });
}

void PositionBasedSolver::zero_multipliers() {
  for (auto& type : lambda_)
    for (auto& batch : type) std::fill(batch.begin(), batch.end(), Real(0));
}

// The iteration starts from the prediction, every multiplier from 0.
void PositionBasedSolver::start(const Model& model, const StepData& data, std::vector<Vec3>& x) {
  for (std::size_t i = 0; i < x.size(); ++i)
    if (model.inverse_mass[i] != 0) x[i] = data.inertial_target[i];
  std::fill(contact_dx_.begin(), contact_dx_.end(), Vec3::Zero());
  zero_multipliers();
  // The neo-Hookean pair is not zero at rest (C_D = sqrt(3), C_H = 1 - gamma): from lambda = 0 it
  // needs iterations to build the balancing multipliers (docs/solvers.md).
}

void PositionBasedSolver::load_rows(const Model& model, const std::vector<Vec3>& x) {
  for (std::size_t i = 0; i < x.size(); ++i) {
    at(rows_.data(), Index(i)) = x[i];
    rows_[row * i + 3] = model.inverse_mass[i];
  }
}

void PositionBasedSolver::store_rows(std::vector<Vec3>& x) const {
  for (std::size_t i = 0; i < x.size(); ++i) x[i] = at(rows_.data(), Index(i));
}

void PositionBasedSolver::iterate(const Model& model, const StepData& data, std::vector<Vec3>& x, int threads) {
  load_rows(model, x);
  iterate_rows(model, data, threads);
  store_rows(x);
}

void PositionBasedSolver::iterate_rows(const Model& model, const StepData& data, int threads) {
  const bool serial = scheme_ == IterationScheme::gauss_seidel || scheme_ == IterationScheme::symmetric_gauss_seidel;
  const bool symmetric = scheme_ == IterationScheme::symmetric_gauss_seidel ||
                         scheme_ == IterationScheme::colored_symmetric_gauss_seidel;
  if (serial) threads = 1;
  if (threads > 1) {
#pragma omp parallel num_threads(threads)
    {
      sweep<true>(model, data, false);
      if (symmetric) sweep<true>(model, data, true);
    }
  } else {
    sweep<false>(model, data, false);
    if (symmetric) sweep<false>(model, data, true);
  }
}

// One sweep over every batch; backward visits batches and colours in reverse (the second half
// of a symmetric Gauss-Seidel iteration).
template <bool Parallel>
void PositionBasedSolver::sweep(const Model& model, const StepData& data, bool backward) {
  const Real h = data.h;
  const bool xpbd = kind_ == PositionBasedKind::xpbd;
  const bool jacobi = scheme_ == IterationScheme::jacobi;
  Real* x = rows_.data();
  Real* acc = accumulated_rows_.data();
  const Sweep s{x, jacobi ? acc : x, model.inverse_mass.data(), xpbd ? 1 / (h * h) : Real(0), xpbd,
                data.pin_target.data(), contact_dx_.data()};
  const Index n = Index(model.particle_count());
  if (jacobi) for_each_index<Parallel>(n, [&](Index i) { at(acc, i).setZero(); });
  // Every element type in list order (backward: types, batches and colours reversed).
  elements::for_each_element_type(
      [&]<class E>() {
        const auto batches = E::batches(model);
        for (std::size_t k = 0; k < batches.size(); ++k) {
          const std::size_t b = backward ? batches.size() - 1 - k : k;
          sweep_batch<Parallel>(batches[b], lambda_[std::size_t(E::kind)][b].data(),
                                scale_[std::size_t(E::kind)][b].data(), s, backward);
        }
      },
      backward);
  if (jacobi) for_each_index<Parallel>(n, [&](Index i) { at(x, i) += at(acc, i); });
  // Contacts (the collide stage's list, sorted by particle) touch one particle each: every
  // scheme visits them alike, one particle's run of contacts per task, in parallel.
  const std::vector<Contact>& contacts = data.contacts;
  const Index nc = Index(contacts.size());
  if (nc > 0)
    for_each_index<Parallel>(nc, [&](Index k) {
      const Index i = contacts[std::size_t(k)].particle;
      if (k > 0 && contacts[std::size_t(k) - 1].particle == i) return;  // not the first of its run
      Vec3 p = at(x, i);
      for (Index q = k; q < nc && contacts[std::size_t(q)].particle == i; ++q)
        contact_dx_[std::size_t(i)] += collision::project_contact(model.colliders[contacts[std::size_t(q)].collider],
                                                                  data.collider_pose[contacts[std::size_t(q)].collider], p,
                                                                  data.start_position[std::size_t(i)]);
      at(x, i) = p;
    });
}

// Chebyshev semi-iterative acceleration (Wang 2015, eq. 11-12) after iteration k produced q^:
//   q_(k+1) = omega_(k+1) (q^_(k+1) - q_(k-1)) + q_(k-1),
//   omega = 1 for k < delay, 2/(2 - rho^2) at k = delay, then 4/(4 - rho^2 omega).
// Multipliers are extrapolated with the positions, which keeps x - y = M^-1 grad C^T lambda.
void PositionBasedSolver::chebyshev(const Model& model, std::vector<Vec3>& x, int k) {
  (void)model;
  auto& [prev_x, cur_x] = cheb_x_;
  if (k == 0) {
    cur_x = x;
    cheb_lambda_[1] = lambda_;
    cheb_omega_ = 1;
    return;
  }
  const int delay = desc_.chebyshev_delay;
  if (k < delay) cheb_omega_ = 1;
  else if (k == delay) cheb_omega_ = 2 / (2 - cheb_rho_ * cheb_rho_);
  else cheb_omega_ = 4 / (4 - cheb_rho_ * cheb_rho_ * cheb_omega_);
  const Real w = cheb_omega_;
  auto extrapolate = [w](auto& now, auto& prev, auto& cur) {
    for (std::size_t i = 0; i < now.size(); ++i) {
      if (w != 1) now[i] = w * (now[i] - prev[i]) + prev[i];
      prev[i] = cur[i];
      cur[i] = now[i];
    }
  };
  extrapolate(x, prev_x, cur_x);
  for (std::size_t t = 0; t < lambda_.size(); ++t)
    for (std::size_t b = 0; b < lambda_[t].size(); ++b)
      extrapolate(lambda_[t][b], cheb_lambda_[0][t][b], cheb_lambda_[1][t][b]);
}

// chebyshev "auto": the spectral radius of the plain iteration, estimated once, at the first
// substep, like a power method: run `probe` plain iterations from the prediction and take
// rho = (|dq_K| / |dq_(K-m)|)^(1/m) over the last m updates (|.| mass-weighted), times 0.95
// because overestimating rho makes the acceleration diverge (Wang 2015, sec. 4.2). The state
// is restored afterwards, so the step itself is unchanged apart from the acceleration.
void PositionBasedSolver::estimate_spectral_radius(const Model& model, const StepData& data, std::vector<Vec3>& x,
                                                   int threads) {
  constexpr int probe = 24, window = 8;
  const std::vector<Vec3> x0 = x, contact0 = contact_dx_;
  std::vector<Vec3> previous = x;
  std::vector<Real> update(probe);
  for (int k = 0; k < probe; ++k) {
    iterate(model, data, x, threads);
    Real u = 0;
    for (std::size_t i = 0; i < x.size(); ++i) u += model.mass[i] * (x[i] - previous[i]).squaredNorm();
    update[k] = std::sqrt(u);
    previous = x;
  }
  const Real ratio = update[probe - 1 - window] > 0
                         ? std::pow(update[probe - 1] / update[probe - 1 - window], Real(1) / window) : 0;
  cheb_rho_ = std::clamp(Real(0.95) * ratio, Real(0), Real(0.99));
  x = x0;
  contact_dx_ = contact0;
  zero_multipliers();
}

// grad C(x)^T lambda of every element into f (per particle); returns the sum of |C + alpha~ lambda|^2
// (inv_h2 = 1/h^2 for XPBD's residual, 0 for PBD's |C|; tethers: their violation of C <= 0).
Real PositionBasedSolver::constraint_forces(const Model& model, const std::vector<Vec3>& x, const StepData& data,
                                            Real inv_h2, std::vector<Vec3>& f) const {
  std::fill(f.begin(), f.end(), Vec3::Zero());
  Real residual2 = 0;
  const elements::ElementContext context{data.pin_target.data()};
  elements::for_each_element_type([&]<class E>() {
    elements::for_each_element_of<E>(model, [&](const auto& batch, std::size_t b, Index j) {
      const auto p = E::particles(batch, j);
      const Real* lambda = lambda_[std::size_t(E::kind)][b].data() + std::size_t(j) * std::size_t(E::multipliers(batch));
      Vec3 fe[E::arity];
      residual2 += E::constraint_force(batch, j, elements::gather(x, p), context, inv_h2, lambda, fe);
      for (int k = 0; k < E::arity; ++k) f[p[k]] += fe[k];
    });
  });
  return residual2;
}

// x <- y + M^-1 grad C(x)^T lambda + (contact displacement): removes the primal residual that
// plain XPBD assumes zero (Macklin et al. 2016, eq. 15 with g kept), so the fixed point is the
// exact minimiser of G.
void PositionBasedSolver::restore_primal(const Model& model, const StepData& data, std::vector<Vec3>& x) {
  const auto& w = model.inverse_mass;
  auto& f = accumulated_dx_;  // grad C^T lambda per particle
  constraint_forces(model, x, data, 1 / (data.h * data.h), f);
  for (std::size_t i = 0; i < x.size(); ++i)
    if (w[i] > 0) x[i] = data.inertial_target[i] + w[i] * f[i] + contact_dx_[i];
}

void PositionBasedSolver::residuals(const Model& model, const State& state, const StepData& data, StepReport& report) {
  const auto& x = state.position;
  const Real h = data.h;
  if (h <= 0) return;  // no step yet
  const auto& w = model.inverse_mass;
  const bool xpbd = kind_ == PositionBasedKind::xpbd;
  // Constraint residual r = C + alpha~ lambda (XPBD) or C (PBD), and grad C^T lambda.
  std::vector<Vec3>& f = accumulated_dx_;  // scratch, sized once
  report.constraint_residual = std::sqrt(constraint_forces(model, x, data, xpbd ? 1 / (h * h) : Real(0), f));
  if (!xpbd) {
    report.primal_residual = report.constraint_residual;
    return;
  }
  // Primal residual g = M (x - y) - grad C^T lambda - M (contact displacement).
  Real g2 = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (w[i] == 0) continue;
    g2 += (model.mass[i] * (x[i] - data.inertial_target[i] - contact_dx_[i]) - f[i]).squaredNorm();
  }
  report.primal_residual = std::sqrt(g2);
}

void PositionBasedSolver::solve(const Model& model, const StepData& data, State& state, StepReport& report) {
  const int iterations = data.iterations;
  const int threads = std::max(1, std::min<int>(data.threads, int(work_ / 4096)));
  update_scales(model, iterations);
  auto& x = state.position;
  start(model, data, x);
  if (desc_.chebyshev) {
    if (desc_.chebyshev_auto) {
      // Estimated once, at the first substep of a run, and carried in the state.
      if (!state.memory.spectral_radius) {
        estimate_spectral_radius(model, data, x, threads);
        state.memory.spectral_radius = cheb_rho_;
      }
      cheb_rho_ = *state.memory.spectral_radius;
    }
    chebyshev(model, x, 0);  // q_0 = the prediction
  }
  // The iterations run on rows_; the steps between them that work on x (primal correction,
  // Chebyshev extrapolation) see it written back first.
  load_rows(model, x);
  for (int k = 0; k < iterations; ++k) {
    if (primal_correction_ && k > 0) {
      store_rows(x);
      restore_primal(model, data, x);
      load_rows(model, x);
    }
    iterate_rows(model, data, threads);
    if (desc_.chebyshev) {
      store_rows(x);
      chebyshev(model, x, k + 1);
      load_rows(model, x);
    }
  }
  store_rows(x);
  report.iterations = iterations;
}

}  // namespace taut
