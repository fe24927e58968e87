#pragma once
// The one table of element types. Every consumer that works element by element (the incremental
// potential and the solvers built on it, the PBD/XPBD multipliers and residuals, the diagnostics,
// the colouring of prepare_batches) iterates ElementTypes instead of naming batches, so a new
// element is one traits struct here (its mathematics in its own header) plus one list entry.
//
// A traits struct E has, all static:
//   Batch, kind (its ElementKind = its index in the list), arity (particles per element)
//   batches(model)           the model's batches of this type (one, or one per material)
//   particles(b, j)          the element's particles; moved(b, j) the ones its projection moves
//   in_energy(b, j)          an element of E (compliant) rather than a hard constraint
//   has_energy               whether any element of the type can be one (tethers: never)
//   constraint_reason        why a hard element of the type is not an energy (nullptr: never hard)
//   energy_terms(...)        E_e, its gradient and Hessian blocks (psd: each as Newton assembles it)
//   multipliers(b)           XPBD multipliers per element (the constraint form's rows)
//   constraint_force(...)    grad C^T lambda per particle and |C + alpha~ lambda|^2
//   constraint_value(...)    the constraint form's rows C (multipliers(b) of them)
//   constraint_energy(...)   1/2 C^T alpha^-1 C: the element's energy up to a constant
//   violation(...)           |C| of a hard element (0 for compliant ones)
//   constraint_scale/_curvature  a hard equality row of newton's SQP: C's unit, lambda d2C (PSD)
//   pbd_stiffness(b, j)      PBD's per-iteration stiffness k (1: none)
//   label                    what the type is as an energy, in a solver's refusal
//   count_name(b)            the batch's key in stats.json's constraint and colour counts
//   hard_form                what a hard element of the type is: an equality (a row of newton's
//                            SQP and of fast projection), an inequality (pbd/xpbd only), or none
//   projective_refusal(b)    why projective dynamics cannot take the batch (nullptr: it can; its
//                            energy is of projective form, Bouaziz et al. 2014 eq. 5)
//   kkt_row                  stable-constrained keeps the type as a compliant row of its KKT
//                            system (Tournier et al. 2015: the stiff constraints), not an energy
//   constraint_hessian(...)  sum_r lambda_r d2C_r, exact (kkt_row types: stable-constrained's
//                            geometric stiffness; constraint_curvature is its PSD part)
//   projective_system(b,j,w,L)  the element's share w A^T A of projective dynamics' matrix
//                            (Bouaziz et al. 2014, eq. 13) over its particles, row-major; false
//                            where it has none (dihedral bending, tethers; volume unless w.volume)
//   projective_rhs(...)      its local step, w A^T p with p the projection of A x onto the
//                            element's constraint set (eq. 12), per particle (only the types
//                            projective dynamics takes; isometric bending has p = 0 and none)
//   permute(b, order)        reorders every per-element array (colouring)
//   projection_cost          work of one projection relative to a distance's (thread counts)
// The XPBD projection kernels stay with each element's mathematics (distance.hpp, bending.hpp,
// ...); how they are swept (lanes, colours, threads) is the solver's scheme.
#include <taut/model.hpp>
#include <taut/potential.hpp>

#include "elements/bending.hpp"
#include "elements/distance.hpp"
#include "elements/isometric_bending.hpp"
#include "elements/membrane.hpp"
#include "elements/pin.hpp"
#include "elements/tet.hpp"
#include "elements/tet_constraints.hpp"
#include "elements/tether.hpp"
#include "elements/projective_weights.hpp"
#include "model/coloring.hpp"

#include <span>
#include <tuple>
#include <utility>

namespace taut::elements {

/// What an element reads besides the positions: the step's compliant pin targets.
struct ElementContext {
  const Vec3* pin_target = nullptr;
  const Vec3* rest_position = nullptr;  // the model's (projective_rhs of coincident spring ends)
};

template <std::size_t N>
using Nodes = std::array<Vec3, N>;

/// What a hard (compliance 0) element of a type is to the solvers.
enum class HardForm : std::uint8_t {
  none,        // the type is never hard (or, pins, hard means kinematic)
  equality,    // C(x) = 0: newton's SQP rows, fast projection, stable-constrained's hard rows
  inequality,  // C(x) <= 0: projected by pbd/xpbd only
};

template <std::size_t N>
Nodes<N> gather(const std::vector<Vec3>& x, const std::array<Index, N>& p) {
  Nodes<N> xe;
  for (std::size_t k = 0; k < N; ++k) xe[k] = x[p[k]];
  return xe;
}

/// Calls f(material tag) with the tag type of a solid material.
template <class F>
decltype(auto) with_material(SolidMaterial m, F&& f) {
  switch (m) {
    case SolidMaterial::stvk: return f(StVK{});
    case SolidMaterial::neo_hookean: return f(NeoHookean{});
    case SolidMaterial::corotated: break;
  }
  return f(Corotated{});
}

/// Distance springs and inextensible edges: C = |x_a - x_b| - l0, E = C^2 / (2 alpha).
struct SpringElement {
  using Batch = DistanceBatch;
  static constexpr ElementKind kind = ElementKind::spring;
  static constexpr int arity = 2;
  static constexpr int projection_cost = 1;  // relative to one distance projection
  static constexpr bool has_energy = true;
  static constexpr const char* constraint_reason =
      "inextensible (hard) stretch constraints: give stretch_compliance > 0 or young";
  static constexpr const char* label = "compliant stretch (stretch_compliance > 0 or young)";
  static const char* count_name(const Batch&) { return "distance"; }  // its key in stats.json's counts
  static constexpr HardForm hard_form = HardForm::equality;
  static constexpr bool kkt_row = true;
  static const char* projective_refusal(const Batch&) { return nullptr; }  // A x = x_a - x_b
  static std::span<const Batch> batches(const Model& m) { return {&m.distance, 1}; }
  static std::span<Batch> batches(Model& m) { return {&m.distance, 1}; }
  static std::array<Index, 2> particles(const Batch& b, Index j) { return b.particles[j]; }
  static std::array<Index, 2> moved(const Batch& b, Index j) { return b.particles[j]; }
  static bool in_energy(const Batch& b, Index j) { return b.compliance[j] != 0; }
  static Real pbd_stiffness(const Batch& b, Index j) { return b.pbd_stiffness[j]; }
  static int multipliers(const Batch&) { return 1; }
  static Real energy_terms(const Batch& b, Index j, const Nodes<2>& x, const ElementContext&, Vec3* grad, Mat3* hess,
                           bool psd) {
    const Real alpha = b.compliance[j];
    const Real c = Distance::value(x[0], x[1], b.rest_length[j]);
    if (grad) {
      Distance::gradient(x[0], x[1], grad[0], grad[1]);
      grad[0] *= c / alpha;
      grad[1] *= c / alpha;
    }
    if (hess) {
      const Mat3 K = Distance::hessian_block(x[0], x[1], b.rest_length[j], alpha, psd);
      hess[0] = hess[3] = K;
      hess[1] = hess[2] = -K;
    }
    return c * c / (2 * alpha);
  }
  static Real constraint_force(const Batch& b, Index j, const Nodes<2>& x, const ElementContext&, Real inv_h2,
                               const Real* lambda, Vec3* f) {
    Distance::gradient(x[0], x[1], f[0], f[1]);
    f[0] *= lambda[0];
    f[1] *= lambda[0];
    const Real r = Distance::value(x[0], x[1], b.rest_length[j]) + b.compliance[j] * inv_h2 * lambda[0];
    return r * r;
  }
  /// The constraint form: rows C (multipliers() of them) and 1/2 C^T alpha^-1 C, which equals
  /// energy_terms' E up to a constant (tests/elements/test_element_table.cpp).
  static void constraint_value(const Batch& b, Index j, const Nodes<2>& x, const ElementContext&, Real* c) {
    c[0] = Distance::value(x[0], x[1], b.rest_length[j]);
  }
  static Real constraint_energy(const Batch& b, Index j, const Nodes<2>& x, const ElementContext& ctx) {
    Real c;
    constraint_value(b, j, x, ctx, &c);
    return c * c / (2 * b.compliance[j]);
  }
  /// As an equality of newton's SQP (hard_constraints.hpp): C / scale is a strain, and the
  /// curvature lambda d2C, (lambda / |d|)(I - n n^T) (x) [[1, -1], [-1, 1]], PSD for lambda >= 0
  /// and dropped otherwise.
  static Real constraint_scale(const Batch& b, Index j) { return b.rest_length[j]; }
  static void constraint_curvature(const Batch&, Index, const Nodes<2>& x, Real lambda, Mat3* blocks) {
    const Mat3 K = lambda > 0 ? Mat3(lambda * Distance::constraint_hessian_block(x[0], x[1])) : Mat3::Zero();
    blocks[0] = blocks[3] = K;
    blocks[1] = blocks[2] = -K;
  }
  static void constraint_hessian(const Batch&, Index, const Nodes<2>& x, const Real* lambda, Mat3* blocks) {
    const Mat3 K = lambda[0] * Distance::constraint_hessian_block(x[0], x[1]);
    blocks[0] = blocks[3] = K;
    blocks[1] = blocks[2] = -K;
  }
  /// A x = x_a - x_b with weight k = 1/alpha; p = l0 (x_a - x_b)/|x_a - x_b| (Liu et al. 2013,
  /// eq. 12), the rest direction where the ends coincide (any direction is a projection there).
  static bool projective_system(const Batch& b, Index j, const ProjectiveWeights&, Real* L) {
    const Real k = 1 / b.compliance[j];
    L[0] = L[3] = k;
    L[1] = L[2] = -k;
    return true;
  }
  static void projective_rhs(const Batch& b, Index j, const Nodes<2>& x, const ElementContext& ctx,
                             const ProjectiveWeights&, Vec3* r) {
    Vec3 e = x[0] - x[1];
    const Real len = e.norm();
    if (len > 0)
      e /= len;
    else
      e = (ctx.rest_position[b.particles[j][0]] - ctx.rest_position[b.particles[j][1]]).normalized();
    r[0] = (b.rest_length[j] / b.compliance[j]) * e;
    r[1] = -r[0];
  }
  static Real violation(const Batch& b, Index j, const Nodes<2>& x, const ElementContext&) {
    return b.compliance[j] == 0 ? std::abs(Distance::value(x[0], x[1], b.rest_length[j])) : Real(0);
  }
  static void permute(Batch& b, const std::vector<Index>& order) {
    taut::permute(b.particles, order);
    taut::permute(b.rest_length, order);
    taut::permute(b.compliance, order);
    taut::permute(b.pbd_stiffness, order);
  }
};

/// Plane-stress St. Venant-Kirchhoff triangles (membrane.hpp): always an energy.
struct MembraneElement {
  using Batch = MembraneBatch;
  static constexpr ElementKind kind = ElementKind::membrane;
  static constexpr int arity = 3;
  static constexpr int projection_cost = 4;  // relative to one distance projection
  static constexpr bool has_energy = true;
  static constexpr const char* constraint_reason = nullptr;
  static constexpr const char* label = "St. Venant-Kirchhoff membranes (an energy)";
  static const char* count_name(const Batch&) { return "membrane_stvk"; }  // its key in stats.json's counts
  static constexpr HardForm hard_form = HardForm::none;
  static constexpr bool kkt_row = false;
  static const char* projective_refusal(const Batch&) {
    return "St. Venant-Kirchhoff membranes are not of projective form; give the cloth stretch springs, or use "
           "quasi-newton or newton";
  }
  static std::span<const Batch> batches(const Model& m) { return {&m.membranes, 1}; }
  static std::span<Batch> batches(Model& m) { return {&m.membranes, 1}; }
  static std::array<Index, 3> particles(const Batch& b, Index j) { return b.particles[j]; }
  static std::array<Index, 3> moved(const Batch& b, Index j) { return b.particles[j]; }
  static bool in_energy(const Batch&, Index) { return true; }
  static Real pbd_stiffness(const Batch& b, Index j) { return b.pbd_stiffness[j]; }
  static int multipliers(const Batch&) { return 3; }
  static Real energy_terms(const Batch& b, Index j, const Nodes<3>& x, const ElementContext&, Vec3* grad, Mat3* hess,
                           bool psd) {
    const Mat2 B = Membrane::rest_matrix(b.rest_inverse[j]);
    const Lame l{b.mu[j], b.lambda[j]};
    if (grad) {
      const Vec9 ge = Membrane::gradient(x, B, b.measure[j], l);
      for (int a = 0; a < 3; ++a) grad[a] = ge.segment<3>(3 * a);
    }
    if (hess) {
      Mat9 He = Membrane::hessian(x, B, b.measure[j], l);
      if (psd) He = project_psd(He);
      for (int a = 0; a < 3; ++a)
        for (int c = 0; c < 3; ++c) hess[3 * a + c] = He.block<3, 3>(3 * a, 3 * c);
    }
    return Membrane::energy(x, B, b.measure[j], l);
  }
  /// The triangle's Laplacian with the tets' Lame weighting: quasi-newton's initial Hessian
  /// (projective dynamics itself refuses membranes: no projective_rhs).
  static bool projective_system(const Batch& b, Index j, const ProjectiveWeights& w, Real* L) {
    const auto g = Membrane::shape_gradients(Membrane::rest_matrix(b.rest_inverse[j]));
    const Real wj = (w.tet_mu * b.mu[j] + w.tet_lambda * b.lambda[j]) * b.measure[j];
    for (int k = 0; k < 3; ++k)
      for (int l = 0; l < 3; ++l) L[3 * k + l] = wj * g[k].dot(g[l]);
    return true;
  }
  static Real constraint_force(const Batch& b, Index j, const Nodes<3>& x, const ElementContext&, Real inv_h2,
                               const Real* lambda, Vec3* f) {
    std::array<Vec3, 3> g;
    Real r2 = 0;
    Membrane::constraint_force(x, Membrane::rest_matrix(b.rest_inverse[j]), b.measure[j], {b.mu[j], b.lambda[j]}, inv_h2,
                               lambda, g, r2);
    for (int k = 0; k < 3; ++k) f[k] = g[k];
    return r2;
  }
  /// C = (e00, e11, 2 e01), alpha = (A t K)^-1.
  static void constraint_value(const Batch& b, Index j, const Nodes<3>& x, const ElementContext&, Real* c) {
    Eigen::Map<Vec3> rows(c);
    rows = Membrane::value(Membrane::deformation_gradient(x, Membrane::rest_matrix(b.rest_inverse[j])));
  }
  static Real constraint_energy(const Batch& b, Index j, const Nodes<3>& x, const ElementContext& ctx) {
    Vec3 c;
    constraint_value(b, j, x, ctx, c.data());
    return Real(0.5) * b.measure[j] * c.dot(Membrane::inverse_stiffness({b.mu[j], b.lambda[j]}).inverse() * c);
  }
  static Real violation(const Batch&, Index, const Nodes<3>&, const ElementContext&) { return 0; }
  static void permute(Batch& b, const std::vector<Index>& order) {
    taut::permute(b.particles, order);
    taut::permute(b.rest_inverse, order);
    taut::permute(b.measure, order);
    taut::permute(b.mu, order);
    taut::permute(b.lambda, order);
    taut::permute(b.pbd_stiffness, order);
  }
};

/// Dihedral bending: C = theta - theta0; exact gradient, Gauss-Newton Hessian (PSD).
struct BendingElement {
  using Batch = BendingBatch;
  static constexpr ElementKind kind = ElementKind::bending;
  static constexpr int arity = 4;
  static constexpr int projection_cost = 1;  // relative to one distance projection
  static constexpr bool has_energy = true;
  static constexpr const char* constraint_reason = "hard bending constraints";
  static constexpr const char* label = "compliant bending";
  static const char* count_name(const Batch&) { return "bending"; }  // its key in stats.json's counts
  static constexpr HardForm hard_form = HardForm::equality;
  static constexpr bool kkt_row = false;
  static const char* projective_refusal(const Batch&) {
    return "dihedral bending is not of projective form and is not supported; give the cloth \"bending\": "
           "\"isometric\" (quadratic: exact in projective dynamics) or \"none\", or use quasi-newton or newton";
  }
  static std::span<const Batch> batches(const Model& m) { return {&m.bending, 1}; }
  static std::span<Batch> batches(Model& m) { return {&m.bending, 1}; }
  static std::array<Index, 4> particles(const Batch& b, Index j) { return b.particles[j]; }
  static std::array<Index, 4> moved(const Batch& b, Index j) { return b.particles[j]; }
  static bool in_energy(const Batch& b, Index j) { return b.compliance[j] != 0; }
  static Real pbd_stiffness(const Batch& b, Index j) { return b.pbd_stiffness[j]; }
  static int multipliers(const Batch&) { return 1; }
  static Real energy_terms(const Batch& b, Index j, const Nodes<4>& x, const ElementContext&, Vec3* grad, Mat3* hess,
                           bool) {
    const Real c = Bending::value(x[0], x[1], x[2], x[3], b.rest_angle[j]);
    const Real k = 1 / b.compliance[j];
    if (grad || hess) {
      Vec3 gr[4];
      Bending::gradient(x[0], x[1], x[2], x[3], gr[0], gr[1], gr[2], gr[3]);
      for (int a = 0; a < 4; ++a) {
        if (grad) grad[a] = k * c * gr[a];
        if (hess)
          for (int d = 0; d < 4; ++d) hess[4 * a + d] = k * gr[a] * gr[d].transpose();
      }
    }
    return Real(0.5) * k * c * c;
  }
  /// The vertex block of energy_terms' Gauss-Newton pieces, bit for bit: dE/dx_a = k C grad_a C,
  /// the block k grad_a C grad_a C^T (one outer product, not the element's sixteen).
  static void vertex_terms(const Batch& b, Index j, const Nodes<4>& x, const ElementContext&, int local, Vec3& grad,
                           Mat3& hess) {
    const Real c = Bending::value(x[0], x[1], x[2], x[3], b.rest_angle[j]);
    const Real k = 1 / b.compliance[j];
    Vec3 gr[4];
    Bending::gradient(x[0], x[1], x[2], x[3], gr[0], gr[1], gr[2], gr[3]);
    grad = k * c * gr[local];
    hess = k * gr[local] * gr[local].transpose();
  }
  static Real constraint_force(const Batch& b, Index j, const Nodes<4>& x, const ElementContext&, Real inv_h2,
                               const Real* lambda, Vec3* f) {
    Bending::gradient(x[0], x[1], x[2], x[3], f[0], f[1], f[2], f[3]);
    for (int k = 0; k < 4; ++k) f[k] *= lambda[0];
    const Real r = Bending::value(x[0], x[1], x[2], x[3], b.rest_angle[j]) + b.compliance[j] * inv_h2 * lambda[0];
    return r * r;
  }
  static void constraint_value(const Batch& b, Index j, const Nodes<4>& x, const ElementContext&, Real* c) {
    c[0] = Bending::value(x[0], x[1], x[2], x[3], b.rest_angle[j]);
  }
  static Real constraint_energy(const Batch& b, Index j, const Nodes<4>& x, const ElementContext& ctx) {
    Real c;
    constraint_value(b, j, x, ctx, &c);
    return c * c / (2 * b.compliance[j]);
  }
  /// Curvature dropped (Gauss-Newton: no closed-form Hessian of the dihedral angle here).
  static Real constraint_scale(const Batch&, Index) { return 1; }
  static void constraint_curvature(const Batch&, Index, const Nodes<4>&, Real, Mat3* blocks) {
    for (int k = 0; k < 16; ++k) blocks[k].setZero();
  }
  static Real violation(const Batch& b, Index j, const Nodes<4>& x, const ElementContext&) {
    return b.compliance[j] == 0 ? std::abs(Bending::value(x[0], x[1], x[2], x[3], b.rest_angle[j])) : Real(0);
  }
  static void permute(Batch& b, const std::vector<Index>& order) {
    taut::permute(b.particles, order);
    taut::permute(b.rest_angle, order);
    taut::permute(b.compliance, order);
    taut::permute(b.pbd_stiffness, order);
  }
};

/// Isometric bending (isometric_bending.hpp, Bergou et al. 2006): C = sum_i K_i x_i (3 rows),
/// E = 1/2 |C|^2 / alpha, quadratic with the constant Hessian (1/alpha) K_i K_j I. Always an
/// energy (build_model gives it no hard form).
struct IsometricBendingElement {
  using Batch = IsometricBendingBatch;
  static constexpr ElementKind kind = ElementKind::isometric_bending;
  static constexpr int arity = 4;
  static constexpr int projection_cost = 1;  // relative to one distance projection
  static constexpr bool has_energy = true;
  static constexpr const char* constraint_reason = nullptr;
  static constexpr const char* label = "isometric bending (an energy)";
  static const char* count_name(const Batch&) { return "bending_isometric"; }  // its key in stats.json's counts
  static constexpr HardForm hard_form = HardForm::none;
  static constexpr bool kkt_row = false;
  static const char* projective_refusal(const Batch&) { return nullptr; }  // A x = K x, p = 0
  static std::span<const Batch> batches(const Model& m) { return {&m.isometric_bending, 1}; }
  static std::span<Batch> batches(Model& m) { return {&m.isometric_bending, 1}; }
  static std::array<Index, 4> particles(const Batch& b, Index j) { return b.particles[j]; }
  static std::array<Index, 4> moved(const Batch& b, Index j) { return b.particles[j]; }
  static bool in_energy(const Batch&, Index) { return true; }
  static Real pbd_stiffness(const Batch& b, Index j) { return b.pbd_stiffness[j]; }
  static int multipliers(const Batch&) { return 3; }
  static Real energy_terms(const Batch& b, Index j, const Nodes<4>& x, const ElementContext&, Vec3* grad, Mat3* hess,
                           bool) {
    const auto& K = b.weight[j];
    const Real k = 1 / b.compliance[j];
    const Vec3 c = IsometricBending::value(x, K);
    for (int a = 0; a < 4; ++a) {
      if (grad) grad[a] = (k * K[a]) * c;
      if (hess)
        for (int d = 0; d < 4; ++d) hess[4 * a + d] = (k * K[a] * K[d]) * Mat3::Identity();
    }
    return Real(0.5) * k * c.squaredNorm();
  }
  /// The exact vertex block: dE/dx_a = k K_a C, d2E/dx_a2 = k K_a^2 I.
  static void vertex_terms(const Batch& b, Index j, const Nodes<4>& x, const ElementContext&, int local, Vec3& grad,
                           Mat3& hess) {
    const auto& K = b.weight[j];
    const Real k = 1 / b.compliance[j];
    grad = (k * K[local]) * IsometricBending::value(x, K);
    hess = (k * K[local] * K[local]) * Mat3::Identity();
  }
  /// E = k/2 |K x|^2 is of projective form with A x = K x and the constant projection p = 0: it
  /// lies in S exactly and needs no local step (no projective_rhs).
  static bool projective_system(const Batch& b, Index j, const ProjectiveWeights&, Real* L) {
    const Real k = 1 / b.compliance[j];
    const auto& K = b.weight[j];
    for (int a = 0; a < 4; ++a)
      for (int c = 0; c < 4; ++c) L[4 * a + c] = k * K[a] * K[c];
    return true;
  }
  static Real constraint_force(const Batch& b, Index j, const Nodes<4>& x, const ElementContext&, Real inv_h2,
                               const Real* lambda, Vec3* f) {
    const Eigen::Map<const Vec3> lam(lambda);
    const auto& K = b.weight[j];
    for (int a = 0; a < 4; ++a) f[a] = K[a] * lam;
    return (IsometricBending::value(x, K) + Vec3(b.compliance[j] * inv_h2 * lam)).squaredNorm();
  }
  static void constraint_value(const Batch& b, Index j, const Nodes<4>& x, const ElementContext&, Real* c) {
    Eigen::Map<Vec3> rows(c);
    rows = IsometricBending::value(x, b.weight[j]);
  }
  static Real constraint_energy(const Batch& b, Index j, const Nodes<4>& x, const ElementContext&) {
    return IsometricBending::value(x, b.weight[j]).squaredNorm() / (2 * b.compliance[j]);
  }
  static Real violation(const Batch&, Index, const Nodes<4>&, const ElementContext&) { return 0; }
  static void permute(Batch& b, const std::vector<Index>& order) {
    taut::permute(b.particles, order);
    taut::permute(b.weight, order);
    taut::permute(b.compliance, order);
    taut::permute(b.pbd_stiffness, order);
  }
};

/// Linear tetrahedra of a hyperelastic material (tet.hpp), one batch per material in use; as
/// constraints, the material's pair or block of tet_constraints.hpp.
struct SolidElement {
  using Batch = TetBatch;
  static constexpr ElementKind kind = ElementKind::tet;
  static constexpr int arity = 4;
  static constexpr int projection_cost = 8;  // relative to one distance projection
  static constexpr bool has_energy = true;
  static constexpr const char* constraint_reason = nullptr;
  static constexpr const char* label = "elastic solids (tetrahedra)";
  static const char* count_name(const Batch& b) {  // its key in stats.json's counts
    switch (b.material) {
      case SolidMaterial::stvk: return "tet_stvk";
      case SolidMaterial::neo_hookean: return "tet_neo_hookean";
      case SolidMaterial::corotated: break;
    }
    return "tet_corotated";
  }
  static constexpr HardForm hard_form = HardForm::none;
  static constexpr bool kkt_row = false;
  /// Corotated only: its energy is mu |F - R|^2 + ..., a distance to the rotations (ARAP).
  static const char* projective_refusal(const Batch& b) {
    switch (b.material) {
      case SolidMaterial::corotated: return nullptr;
      case SolidMaterial::stvk:
        return "stvk tetrahedra are not of projective form (projective dynamics takes the corotated material "
               "only); use quasi-newton or newton";
      case SolidMaterial::neo_hookean: break;
    }
    return "neo-hookean tetrahedra are not of projective form (projective dynamics takes the corotated material "
           "only); use quasi-newton or newton";
  }
  static std::span<const Batch> batches(const Model& m) { return {m.tets.data(), m.tets.size()}; }
  static std::span<Batch> batches(Model& m) { return {m.tets.data(), m.tets.size()}; }
  static std::array<Index, 4> particles(const Batch& b, Index j) { return b.particles[j]; }
  static std::array<Index, 4> moved(const Batch& b, Index j) { return b.particles[j]; }
  static bool in_energy(const Batch&, Index) { return true; }
  static Real pbd_stiffness(const Batch&, Index) { return 1; }
  static int multipliers(const Batch& b) { return tet_lambda_stride(b.material); }
  static Real energy_terms(const Batch& t, Index j, const Nodes<4>& x, const ElementContext&, Vec3* grad, Mat3* hess,
                           bool psd) {
    const Lame l{t.mu[j], t.lambda[j]};
    return with_material(t.material, [&](auto material) {
      using M = TetElement<decltype(material)>;
      if (grad) {
        const Vec12 ge = M::gradient(x, t.rest_inverse[j], t.rest_volume[j], l);
        for (int a = 0; a < 4; ++a) grad[a] = ge.segment<3>(3 * a);
      }
      if (hess) {
        Mat12 He = M::hessian(x, t.rest_inverse[j], t.rest_volume[j], l);
        if (psd) He = project_psd(He);
        for (int a = 0; a < 4; ++a)
          for (int c = 0; c < 4; ++c) hess[4 * a + c] = He.block<3, 3>(3 * a, 3 * c);
      }
      return M::energy(x, t.rest_inverse[j], t.rest_volume[j], l);
    });
  }
  /// dE/dx_a and the exact 3 x 3 block d2E/dx_a2 (3 stress differentials, not 12), clamped to PSD.
  static void vertex_terms(const Batch& t, Index j, const Nodes<4>& x, const ElementContext&, int local, Vec3& grad,
                           Mat3& hess) {
    const Lame l{t.mu[j], t.lambda[j]};
    with_material(t.material, [&](auto material) {
      using Material = decltype(material);
      const Mat3 F = deformation_gradient(x, t.rest_inverse[j]);
      grad = t.rest_volume[j] * (Material::stress(F, l) * shape_gradients(t.rest_inverse[j])[local]);
      hess = project_psd(TetElement<Material>::vertex_hessian(x, t.rest_inverse[j], t.rest_volume[j], l, local));
      return 0;
    });
  }
  /// A x = F = sum_k x_k b_k^T with w = (w.tet_mu mu + w.tet_lambda lambda) V (Bouaziz et al.
  /// 2014, sec. 5.3); every material has it (quasi-newton's initial Hessian), only the corotated
  /// one a local step.
  static bool projective_system(const Batch& t, Index j, const ProjectiveWeights& w, Real* L) {
    const auto g = shape_gradients(t.rest_inverse[j]);
    const Real wj = (w.tet_mu * t.mu[j] + w.tet_lambda * t.lambda[j]) * t.rest_volume[j];
    for (int k = 0; k < 4; ++k)
      for (int l = 0; l < 4; ++l) L[4 * k + l] = wj * g[k].dot(g[l]);
    return true;
  }
  /// The corotated local step: p = w_dev R + w_vol (F + c R), R = rotation_of(F) (the energy's
  /// own polar decomposition), c = (3 - tr(R^T F)) / 3, so that w_vol |F - p|^2 / 2 is the
  /// volumetric term lambda V (tr(R^T F) - 3)^2 / 2; r_k = p b_k. Corotated batches only
  /// (projective_refusal).
  static void projective_rhs(const Batch& t, Index j, const Nodes<4>& x, const ElementContext&,
                             const ProjectiveWeights& w, Vec3* r) {
    const Mat3 F = deformation_gradient(x, t.rest_inverse[j]);
    const Real V = t.rest_volume[j], w_dev = w.tet_mu * t.mu[j] * V, w_vol = w.tet_lambda * t.lambda[j] * V;
    const Mat3 R = rotation_of(F);
    Mat3 P = w_dev * R;
    if (w_vol > 0) P += w_vol * (F + ((3 - (R.transpose() * F).trace()) / 3) * R);
    const auto g = shape_gradients(t.rest_inverse[j]);
    for (int k = 0; k < 4; ++k) r[k] = P * g[k];
  }
  static Real constraint_force(const Batch& t, Index j, const Nodes<4>& x, const ElementContext&, Real inv_h2,
                               const Real* lambda, Vec3* f) {
    std::array<Vec3, 4> g;
    Real r2 = 0;
    tet_constraint_force(t.material, x, t.rest_inverse[j], t.rest_volume[j], {t.mu[j], t.lambda[j]}, inv_h2, lambda, g, r2);
    for (int k = 0; k < 4; ++k) f[k] = g[k];
    return r2;
  }
  /// The material's rows (tet_constraints.hpp): StVK Voigt(E) with alpha = (V K)^-1; neo-Hookean
  /// (sqrt(f_s), det F - 1) with (1/(mu V), 1/((lambda - s mu) V)) (NeoHookeanRows); corotated (F - R column-major, tr(R^T F) - 3)
  /// with (1/(2 mu V), 1/(lambda V)), R the rotation of F (held fixed by the projection).
  static void constraint_value(const Batch& t, Index j, const Nodes<4>& x, const ElementContext&, Real* c) {
    const Mat3 F = deformation_gradient(x, t.rest_inverse[j]);
    switch (t.material) {
      case SolidMaterial::stvk: {
        Eigen::Map<Vec6> rows(c);
        rows = StvkConstraint::value(F);
        return;
      }
      case SolidMaterial::neo_hookean:
        c[0] = NeoHookeanRows::deviatoric(F, {t.mu[j], t.lambda[j]}, nullptr);
        c[1] = NeoHookeanRows::volume_change(F);
        return;
      case SolidMaterial::corotated: {
        const Mat3 R = rotation_of(F);
        Eigen::Map<Mat3> rows(c);
        rows = F - R;
        c[9] = (R.transpose() * F).trace() - 3;
        return;
      }
    }
  }
  static Real constraint_energy(const Batch& t, Index j, const Nodes<4>& x, const ElementContext& ctx) {
    Real c[10];
    constraint_value(t, j, x, ctx, c);
    const Real V = t.rest_volume[j], mu = t.mu[j], lambda = t.lambda[j];
    switch (t.material) {
      case SolidMaterial::stvk: {
        const Eigen::Map<const Vec6> cv(c);
        return Real(0.5) * V * cv.dot(StvkConstraint::inverse_stiffness({mu, lambda}).inverse() * cv);
      }
      case SolidMaterial::neo_hookean:
        return Real(0.5) * V * (mu * c[0] * c[0] + NeoHookeanRows::hydrostatic_modulus({mu, lambda}) * c[1] * c[1]);
      case SolidMaterial::corotated: break;
    }
    const Real dev = Eigen::Map<const Eigen::Matrix<Real, 9, 1>>(c).squaredNorm();
    return mu * V * dev + Real(0.5) * lambda * V * c[9] * c[9];  // nu = 0: lambda = 0, no volume row
  }
  static Real violation(const Batch&, Index, const Nodes<4>&, const ElementContext&) { return 0; }
  static void permute(Batch& b, const std::vector<Index>& order) {
    taut::permute(b.particles, order);
    taut::permute(b.rest_inverse, order);
    taut::permute(b.rest_volume, order);
    taut::permute(b.mu, order);
    taut::permute(b.lambda, order);
  }
};

/// Volume preservation C = det F - 1 (hard, or compliant: E = C^2 / (2 alpha)); Gauss-Newton
/// Hessian as an energy.
struct VolumeElement {
  using Batch = VolumeBatch;
  static constexpr ElementKind kind = ElementKind::volume;
  static constexpr int arity = 4;
  static constexpr int projection_cost = 8;  // relative to one distance projection
  static constexpr bool has_energy = true;
  static constexpr const char* constraint_reason = "hard volume constraints (volume_compliance 0)";
  static constexpr const char* label = "compliant volume constraints";
  static const char* count_name(const Batch&) { return "volume"; }  // its key in stats.json's counts
  static constexpr HardForm hard_form = HardForm::equality;
  static constexpr bool kkt_row = true;
  static const char* projective_refusal(const Batch&) {
    return "volume constraints (volume_compliance) are not supported; use quasi-newton or newton";
  }
  static std::span<const Batch> batches(const Model& m) { return {&m.volume, 1}; }
  static std::span<Batch> batches(Model& m) { return {&m.volume, 1}; }
  static std::array<Index, 4> particles(const Batch& b, Index j) { return b.particles[j]; }
  static std::array<Index, 4> moved(const Batch& b, Index j) { return b.particles[j]; }
  static bool in_energy(const Batch& b, Index j) { return b.compliance[j] != 0; }
  static Real pbd_stiffness(const Batch&, Index) { return 1; }
  static int multipliers(const Batch&) { return 1; }
  static Real energy_terms(const Batch& v, Index j, const Nodes<4>& x, const ElementContext&, Vec3* grad, Mat3* hess,
                           bool) {
    const Mat3 F = deformation_gradient(x, v.rest_inverse[j]);
    const Real c = VolumeConstraint::value(F), k = 1 / v.compliance[j];
    if (grad || hess) {
      const auto gr = VolumeConstraint::gradient(F, v.rest_inverse[j]);
      for (int a = 0; a < 4; ++a) {
        if (grad) grad[a] = k * c * gr[a];
        if (hess)
          for (int d = 0; d < 4; ++d) hess[4 * a + d] = k * gr[a] * gr[d].transpose();
      }
    }
    return Real(0.5) * k * c * c;
  }
  static Real constraint_force(const Batch& v, Index j, const Nodes<4>& x, const ElementContext&, Real inv_h2,
                               const Real* lambda, Vec3* f) {
    const Mat3 F = deformation_gradient(x, v.rest_inverse[j]);
    const auto gr = VolumeConstraint::gradient(F, v.rest_inverse[j]);
    for (int k = 0; k < 4; ++k) f[k] = lambda[0] * gr[k];
    const Real r = VolumeConstraint::value(F) + v.compliance[j] * inv_h2 * lambda[0];
    return r * r;
  }
  static void constraint_value(const Batch& v, Index j, const Nodes<4>& x, const ElementContext&, Real* c) {
    c[0] = VolumeConstraint::value(deformation_gradient(x, v.rest_inverse[j]));
  }
  static Real constraint_energy(const Batch& v, Index j, const Nodes<4>& x, const ElementContext& ctx) {
    Real c;
    constraint_value(v, j, x, ctx, &c);
    return c * c / (2 * v.compliance[j]);
  }
  /// lambda d2(det F), the blocks -lambda [F (b_a x b_c)]_x, projected to PSD by eigenvalue clamping.
  static Real constraint_scale(const Batch&, Index) { return 1; }
  static void constraint_curvature(const Batch& v, Index j, const Nodes<4>& x, Real lambda, Mat3* blocks) {
    constraint_hessian(v, j, x, &lambda, blocks);
    Mat12 K;
    for (int a = 0; a < 4; ++a)
      for (int c = 0; c < 4; ++c) K.block<3, 3>(3 * a, 3 * c) = blocks[4 * a + c];
    K = project_psd(K);
    for (int a = 0; a < 4; ++a)
      for (int c = 0; c < 4; ++c) blocks[4 * a + c] = K.block<3, 3>(3 * a, 3 * c);
  }
  static void constraint_hessian(const Batch& v, Index j, const Nodes<4>& x, const Real* lambda, Mat3* blocks) {
    const Mat3 F = deformation_gradient(x, v.rest_inverse[j]);
    const auto b = shape_gradients(v.rest_inverse[j]);
    for (int a = 0; a < 4; ++a)
      for (int c = 0; c < 4; ++c) blocks[4 * a + c] = lambda[0] * det_hessian_block(F, b[a], b[c]);
  }
  /// As a tetrahedron with weight 1/alpha, where w.volume (quasi-newton's initial Hessian only:
  /// projective dynamics refuses volume constraints).
  static bool projective_system(const Batch& v, Index j, const ProjectiveWeights& w, Real* L) {
    if (!w.volume) return false;
    const auto g = shape_gradients(v.rest_inverse[j]);
    const Real k = 1 / v.compliance[j];
    for (int a = 0; a < 4; ++a)
      for (int c = 0; c < 4; ++c) L[4 * a + c] = k * g[a].dot(g[c]);
    return true;
  }
  static Real violation(const Batch& v, Index j, const Nodes<4>& x, const ElementContext&) {
    return v.compliance[j] == 0 ? std::abs(VolumeConstraint::value(deformation_gradient(x, v.rest_inverse[j]))) : Real(0);
  }
  static void permute(Batch& b, const std::vector<Index>& order) {
    taut::permute(b.particles, order);
    taut::permute(b.rest_inverse, order);
    taut::permute(b.rest_volume, order);
    taut::permute(b.compliance, order);
  }
};

/// Compliant pins C = x - target (3 rows, the target from the step): E = |C|^2 / (2 alpha).
struct PinElement {
  using Batch = PinBatch;
  static constexpr ElementKind kind = ElementKind::pin;
  static constexpr int arity = 1;
  static constexpr int projection_cost = 1;  // relative to one distance projection
  static constexpr bool has_energy = true;
  static constexpr const char* constraint_reason = nullptr;
  static constexpr const char* label = "compliant pins";
  static const char* count_name(const Batch&) { return "pin"; }  // its key in stats.json's counts
  static constexpr HardForm hard_form = HardForm::none;
  static constexpr bool kkt_row = true;
  static const char* projective_refusal(const Batch&) { return nullptr; }  // A x = x, p = target  // hard pins are kinematic particles
  static std::span<const Batch> batches(const Model& m) { return {&m.pins, 1}; }
  static std::span<Batch> batches(Model& m) { return {&m.pins, 1}; }
  static std::array<Index, 1> particles(const Batch& b, Index j) { return {b.particle[j]}; }
  static std::array<Index, 1> moved(const Batch& b, Index j) { return {b.particle[j]}; }
  static bool in_energy(const Batch&, Index) { return true; }
  static Real pbd_stiffness(const Batch&, Index) { return 1; }
  static int multipliers(const Batch&) { return 3; }
  static Real energy_terms(const Batch& b, Index j, const Nodes<1>& x, const ElementContext& ctx, Vec3* grad,
                           Mat3* hess, bool) {
    const Real k = 1 / b.compliance[j];
    const Vec3 c = Pin::value(x[0], ctx.pin_target[j]);
    if (grad) grad[0] = k * c;
    if (hess) hess[0] = k * Mat3::Identity();
    return Real(0.5) * k * c.squaredNorm();
  }
  static Real constraint_force(const Batch& b, Index j, const Nodes<1>& x, const ElementContext& ctx, Real inv_h2,
                               const Real* lambda, Vec3* f) {
    const Eigen::Map<const Vec3> lam(lambda);
    f[0] = lam;
    const Vec3 r = Pin::value(x[0], ctx.pin_target[j]) + Vec3(b.compliance[j] * inv_h2 * lam);
    return r.squaredNorm();
  }
  static void constraint_value(const Batch&, Index j, const Nodes<1>& x, const ElementContext& ctx, Real* c) {
    Eigen::Map<Vec3> rows(c);
    rows = Pin::value(x[0], ctx.pin_target[j]);
  }
  static Real constraint_energy(const Batch& b, Index j, const Nodes<1>& x, const ElementContext& ctx) {
    return Pin::value(x[0], ctx.pin_target[j]).squaredNorm() / (2 * b.compliance[j]);
  }
  static void constraint_hessian(const Batch&, Index, const Nodes<1>&, const Real*, Mat3* blocks) {
    blocks[0].setZero();  // C = x - target is linear
  }
  /// A x = x with weight k = 1/alpha and the constant projection p = target.
  static bool projective_system(const Batch& b, Index j, const ProjectiveWeights&, Real* L) {
    L[0] = 1 / b.compliance[j];
    return true;
  }
  static void projective_rhs(const Batch& b, Index j, const Nodes<1>&, const ElementContext& ctx,
                             const ProjectiveWeights&, Vec3* r) {
    r[0] = ctx.pin_target[j] / b.compliance[j];
  }
  static Real violation(const Batch&, Index, const Nodes<1>&, const ElementContext&) { return 0; }
  static void permute(Batch& b, const std::vector<Index>& order) {
    taut::permute(b.particle, order);
    taut::permute(b.target, order);
    taut::permute(b.compliance, order);
    taut::permute(b.motion, order);
  }
};

/// Long-range attachments |x - a| - d <= 0 (tether.hpp): hard and unilateral, never an energy;
/// the anchor a is kinematic, so only the free particle moves.
struct TetherElement {
  using Batch = TetherBatch;
  static constexpr ElementKind kind = ElementKind::tether;
  static constexpr int arity = 2;
  static constexpr int projection_cost = 1;  // relative to one distance projection
  static constexpr bool has_energy = false;
  static constexpr const char* constraint_reason = "tethers (long-range attachments are inequality constraints)";
  static constexpr const char* label = "tethers (inequality constraints)";
  static const char* count_name(const Batch&) { return "tether"; }  // its key in stats.json's counts
  static constexpr HardForm hard_form = HardForm::inequality;
  static constexpr bool kkt_row = false;
  static const char* projective_refusal(const Batch&) { return constraint_reason; }
  static std::span<const Batch> batches(const Model& m) { return {&m.tethers, 1}; }
  static std::span<Batch> batches(Model& m) { return {&m.tethers, 1}; }
  static std::array<Index, 2> particles(const Batch& b, Index j) { return b.particles[j]; }
  static std::array<Index, 1> moved(const Batch& b, Index j) { return {b.particles[j][0]}; }
  static bool in_energy(const Batch&, Index) { return false; }
  static Real pbd_stiffness(const Batch&, Index) { return 1; }
  static int multipliers(const Batch&) { return 0; }
  /// No multiplier: the residual is the violation of C <= 0, and no force.
  static Real constraint_force(const Batch& b, Index j, const Nodes<2>& x, const ElementContext&, Real, const Real*,
                               Vec3* f) {
    f[0] = f[1] = Vec3::Zero();
    const Real c = std::max(Real(0), Tether::value(x[0], x[1], b.max_length[j]));
    return c * c;
  }
  static Real violation(const Batch& b, Index j, const Nodes<2>& x, const ElementContext&) {
    return std::max(Real(0), Tether::value(x[0], x[1], b.max_length[j]));
  }
  static void permute(Batch& b, const std::vector<Index>& order) {
    taut::permute(b.particles, order);
    taut::permute(b.max_length, order);
  }
};

template <class... E>
struct TypeList {
  static constexpr std::size_t size = sizeof...(E);
};

/// Every element type, in the order solvers sweep them (and the potential assembles them).
using ElementTypes =
    TypeList<SpringElement, MembraneElement, BendingElement, IsometricBendingElement, SolidElement, VolumeElement,
             PinElement, TetherElement>;
inline constexpr std::size_t element_type_count = ElementTypes::size;

namespace detail {
template <class... E, std::size_t... I>
constexpr bool kinds_in_list_order(TypeList<E...>, std::index_sequence<I...>) {
  return ((std::size_t(E::kind) == I) && ...);
}
template <class F, class... E>
void for_each_type(TypeList<E...>, F& f) {
  (f.template operator()<E>(), ...);
}
template <class F, class... E, std::size_t... I>
void for_each_type_reverse(TypeList<E...>, F& f, std::index_sequence<I...>) {
  using T = std::tuple<E...>;
  (f.template operator()<std::tuple_element_t<sizeof...(E) - 1 - I, T>>(), ...);
}
}  // namespace detail
static_assert(element_type_count == element_kind_count, "one ElementKind per element type");
static_assert(detail::kinds_in_list_order(ElementTypes{}, std::make_index_sequence<element_type_count>{}),
              "ElementKind (include/taut/potential.hpp) must list the element types in ElementTypes' order");

/// f.template operator()<E>() for every element type E, in list order (backward: reversed).
template <class F>
void for_each_element_type(F&& f, bool backward = false) {
  if (backward) detail::for_each_type_reverse(ElementTypes{}, f, std::make_index_sequence<element_type_count>{});
  else detail::for_each_type(ElementTypes{}, f);
}

/// f.template operator()<E>() for the element type of kind k.
template <class F>
void with_element_type(ElementKind k, F&& f) {
  for_each_element_type([&]<class E>() {
    if (E::kind == k) f.template operator()<E>();
  });
}

/// The first element type (list order) of which the model has an element that `refuses`,
/// called as refuses.template operator()<E>(batch, element_index), says something about (a
/// non-null const char*); nullptr when none does.
template <class F>
const char* first_refusal(const Model& model, F&& refuses) {
  const char* reason = nullptr;
  for_each_element_type([&]<class E>() {
    const auto batches = E::batches(model);
    for (std::size_t b = 0; b < batches.size() && !reason; ++b)
      for (std::size_t j = 0; j < batches[b].size() && !reason; ++j)
        reason = refuses.template operator()<E>(batches[b], Index(j));
  });
  return reason;
}

/// f(batch, batch_index, element_index) for every element of type E.
template <class E, class M, class F>
void for_each_element_of(M& model, F&& f) {
  const auto batches = E::batches(model);
  for (std::size_t b = 0; b < batches.size(); ++b)
    for (std::size_t j = 0; j < batches[b].size(); ++j) f(batches[b], b, Index(j));
}

}  // namespace taut::elements
