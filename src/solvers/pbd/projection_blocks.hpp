#pragma once
// The XPBD/PBD projection of each element type's batch (Macklin et al. 2016, eq. 18): one block
// function per type gathers its particles' rows, runs the element's kernel (src/elements/), adds
// the scaled dlambda to the multipliers and the correction to the rows, and sweep_batch runs it
// colour by colour through the schedule (src/solvers/schedule/).
#include <taut/model.hpp>

#include "elements/element_types.hpp"
#include "solvers/schedule/colors.hpp"
#include "solvers/schedule/rows.hpp"

namespace taut::pbd {

using elements::Pin;
using elements::RealLanes;
using elements::V3T;
using schedule::add_correction;
using schedule::at;
using schedule::block_indices;
using schedule::for_each_color;
using schedule::LaneOps;
using schedule::Sweep;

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

inline void pin_block(const PinBatch& pins, Index begin, Index end, const Real* scale, Real* lambdas, const Sweep& s) {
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

// Isometric bending hinges [begin, end) of one colour, one at a time: C is linear, so each
// projection solves its three rows exactly (isometric_bending.hpp).
inline void isometric_bending_block(const IsometricBendingBatch& b, Index begin, Index end, const Real* scale,
                                    Real* lambdas, const Sweep& s) {
  for (Index j = begin; j < end; ++j) {
    const auto& p = b.particles[j];
    const std::array<Vec3, 4> x{at(s.x, p[0]), at(s.x, p[1]), at(s.x, p[2]), at(s.x, p[3])};
    const Real w[4] = {s.w[p[0]], s.w[p[1]], s.w[p[2]], s.w[p[3]]};
    Eigen::Map<Vec3> lambda(lambdas + 3 * std::size_t(j));
    std::array<Vec3, 4> dx;
    // PBD: inv_h2 = 0, the hinge projected as hard (alpha~ = 0) with its stiffness factor.
    const Vec3 dl = elements::IsometricBending::project(x, w, b.weight[j], b.compliance[j] * s.inv_h2,
                                                        s.xpbd ? Vec3(lambda) : Vec3::Zero(), scale[j], dx);
    if (s.xpbd) lambda += dl;
    for (int k = 0; k < 4; ++k) at(s.out, p[k]) += dx[k];
  }
}

// Tethers [begin, end) of one colour: hard and unilateral (no multiplier); the displacement is
// kept with the contacts' (`inequality_dx`) for the primal residual and correction.
inline void tether_block(const TetherBatch& t, Index begin, Index end, const Real* scale, const Sweep& s) {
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
inline void membrane_block(const MembraneBatch& t, Index begin, Index end, const Real* scale, Real* lambda, const Sweep& s) {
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

inline void volume_block(const VolumeBatch& v, Index begin, Index end, const Real* scale, Real* lambda, const Sweep& s) {
  for (Index j = begin; j < end; ++j) {
    const auto& p = v.particles[j];
    const std::array<Vec3, 4> x{at(s.x, p[0]), at(s.x, p[1]), at(s.x, p[2]), at(s.x, p[3])};
    const Real w[4] = {s.w[p[0]], s.w[p[1]], s.w[p[2]], s.w[p[3]]};
    std::array<Vec3, 4> dx;
    elements::VolumeConstraint::project(x, w, v.rest_inverse[j], v.compliance[j] * s.inv_h2, lambda[j], scale[j], dx);
    for (int k = 0; k < 4; ++k) at(s.out, p[k]) += dx[k];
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
void sweep_batch(const IsometricBendingBatch& ib, Real* lambda, const Real* scale, const Sweep& s, bool backward) {
  auto block = [&](Index b, Index e) { isometric_bending_block(ib, b, e, scale, lambda, s); };
  for_each_color<Parallel>(ib, backward, block, block);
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

}  // namespace taut::pbd
