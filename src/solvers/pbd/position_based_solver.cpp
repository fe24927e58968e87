// The position-based step (METHODS.md sections 3-4), per substep of size h:
//   predict   v <- exp(-c h) v;  y = x + h v + h^2 g;  x <- y
//   iterate   project distance, bending, pins (scheme: Gauss-Seidel or Jacobi), then contacts
//   update    v = (x - x_start) / h
#include "solvers/pbd/position_based_solver.hpp"

#include <taut/error.hpp>

#include "collision/contacts.hpp"
#include "elements/bending.hpp"
#include "elements/distance.hpp"
#include "elements/pin.hpp"

#include <algorithm>
#include <cmath>

namespace taut {

using elements::Bending;
using elements::Distance;
using elements::Pin;

IterationScheme parse_scheme(const std::string& name) {
  if (name == "gauss-seidel") return IterationScheme::gauss_seidel;
  if (name == "jacobi") return IterationScheme::jacobi;
  throw InputError("solver.scheme", "unknown scheme '" + name + "'");
}

PositionBasedSolver::PositionBasedSolver(PositionBasedKind kind, const SolverDesc& desc,
                                         const Model& model)
    : kind_(kind), scheme_(parse_scheme(desc.scheme)), relaxation_(desc.relaxation),
      primal_correction_(desc.primal_correction && kind == PositionBasedKind::xpbd) {
  const std::size_t n = model.particle_count();
  x_start_.resize(n);
  y_.resize(n);
  contact_dx_.resize(n);
  jacobi_dx_.resize(n);
  lambda_distance_.resize(model.distance.size());
  lambda_bending_.resize(model.bending.size());
  lambda_pin_.resize(model.pins.size());
  // Jacobi: each constraint's correction (and multiplier increment) is scaled by
  // omega / (largest number of constraints on any of its particles). One factor per constraint
  // keeps the correction along M^-1 grad C^T, so momentum is conserved and the XPBD relation
  // x - y = M^-1 grad C^T lambda still holds, unlike per-particle averaging.
  if (scheme_ == IterationScheme::jacobi) {
    std::vector<int> count(n, 0);
    for (const auto& p : model.distance.particles) for (Index i : p) ++count[i];
    for (const auto& p : model.bending.particles) for (Index i : p) ++count[i];
    for (Index i : model.pins.particle) ++count[i];
    auto scale = [&](auto begin, auto end) {
      int c = 1;
      for (auto it = begin; it != end; ++it) c = std::max(c, count[*it]);
      return relaxation_ / c;
    };
    for (const auto& p : model.distance.particles) jacobi_scale_distance_.push_back(scale(p.begin(), p.end()));
    for (const auto& p : model.bending.particles) jacobi_scale_bending_.push_back(scale(p.begin(), p.end()));
    for (Index i : model.pins.particle) jacobi_scale_pin_.push_back(relaxation_ / std::max(1, count[i]));
  }
}

std::string PositionBasedSolver::name() const {
  return kind_ == PositionBasedKind::pbd ? "pbd" : "xpbd";
}

std::string PositionBasedSolver::residual_name() const {
  return kind_ == PositionBasedKind::pbd ? "constraint_norm" : "xpbd_primal";
}

// PBD stiffness k acts per iteration; k' = 1 - (1 - k)^(1/n) makes the total effect after n
// iterations independent of n (Mueller et al. 2007, sec. 3.3) -- but not of h.
void PositionBasedSolver::update_pbd_stiffness(const Model& model, int iterations) {
  if (iterations == pbd_k_iterations_) return;
  pbd_k_iterations_ = iterations;
  auto correct = [&](const std::vector<Real>& k, std::vector<Real>& out) {
    out.resize(k.size());
    for (std::size_t j = 0; j < k.size(); ++j) out[j] = 1 - std::pow(1 - k[j], Real(1) / iterations);
  };
  correct(model.distance.pbd_stiffness, pbd_k_distance_);
  correct(model.bending.pbd_stiffness, pbd_k_bending_);
}

void PositionBasedSolver::predict(const Model& model, State& state, Real h) {
  const Real decay = std::exp(-model.damping * h);
  auto& x = state.position;
  auto& v = state.velocity;
  for (std::size_t i = 0; i < x.size(); ++i) {
    x_start_[i] = x[i];
    if (model.inverse_mass[i] == 0) {
      v[i].setZero();
      y_[i] = x[i];
      continue;
    }
    v[i] *= decay;
    y_[i] = x[i] + h * v[i] + (h * h) * model.gravity;
    x[i] = y_[i];
  }
  std::fill(contact_dx_.begin(), contact_dx_.end(), Vec3::Zero());
  std::fill(lambda_distance_.begin(), lambda_distance_.end(), Real(0));
  std::fill(lambda_bending_.begin(), lambda_bending_.end(), Real(0));
  std::fill(lambda_pin_.begin(), lambda_pin_.end(), Vec3::Zero());
}

void PositionBasedSolver::iterate_gauss_seidel(const Model& model, std::vector<Vec3>& x, Real h) {
  const auto& w = model.inverse_mass;
  const bool xpbd = kind_ == PositionBasedKind::xpbd;
  const Real inv_h2 = 1 / (h * h);
  const auto& d = model.distance;
  for (std::size_t j = 0; j < d.size(); ++j) {
    const Index a = d.particles[j][0], b = d.particles[j][1];
    Vec3 dxa, dxb;
    if (xpbd) {
      lambda_distance_[j] += Distance::project(x[a], x[b], w[a], w[b], d.rest_length[j],
                                               d.compliance[j] * inv_h2, lambda_distance_[j], dxa, dxb);
      x[a] += dxa;
      x[b] += dxb;
    } else {
      Distance::project(x[a], x[b], w[a], w[b], d.rest_length[j], 0, 0, dxa, dxb);
      x[a] += pbd_k_distance_[j] * dxa;
      x[b] += pbd_k_distance_[j] * dxb;
    }
  }
  const auto& bb = model.bending;
  for (std::size_t j = 0; j < bb.size(); ++j) {
    const auto& p = bb.particles[j];
    Vec3 dx[4];
    const Real at = xpbd ? bb.compliance[j] * inv_h2 : 0;
    const Real dl = Bending::project(x[p[0]], x[p[1]], x[p[2]], x[p[3]], w[p[0]], w[p[1]], w[p[2]], w[p[3]],
                                     bb.rest_angle[j], at, xpbd ? lambda_bending_[j] : 0, dx[0], dx[1],
                                     dx[2], dx[3]);
    const Real s = xpbd ? 1 : pbd_k_bending_[j];
    if (xpbd) lambda_bending_[j] += dl;
    for (int k = 0; k < 4; ++k) x[p[k]] += s * dx[k];
  }
  const auto& pins = model.pins;
  for (std::size_t j = 0; j < pins.size(); ++j) {
    const Index i = pins.particle[j];
    Vec3 dx;
    // PBD treats a compliant pin as hard (PBD has no compliance).
    const Real at = xpbd ? pins.compliance[j] * inv_h2 : 0;
    const Vec3 dl = Pin::project(x[i], w[i], pins.target[j], at, xpbd ? lambda_pin_[j] : Vec3::Zero(), dx);
    if (xpbd) lambda_pin_[j] += dl;
    x[i] += dx;
  }
}

void PositionBasedSolver::iterate_jacobi(const Model& model, std::vector<Vec3>& x, Real h) {
  const auto& w = model.inverse_mass;
  const bool xpbd = kind_ == PositionBasedKind::xpbd;
  const Real inv_h2 = 1 / (h * h);
  std::fill(jacobi_dx_.begin(), jacobi_dx_.end(), Vec3::Zero());
  auto& acc = jacobi_dx_;
  const auto& d = model.distance;
  for (std::size_t j = 0; j < d.size(); ++j) {
    const Index a = d.particles[j][0], b = d.particles[j][1];
    Vec3 dxa, dxb;
    const Real at = xpbd ? d.compliance[j] * inv_h2 : 0;
    const Real dl = Distance::project(x[a], x[b], w[a], w[b], d.rest_length[j], at,
                                      xpbd ? lambda_distance_[j] : 0, dxa, dxb);
    const Real s = jacobi_scale_distance_[j] * (xpbd ? 1 : pbd_k_distance_[j]);
    if (xpbd) lambda_distance_[j] += s * dl;
    acc[a] += s * dxa;
    acc[b] += s * dxb;
  }
  const auto& bb = model.bending;
  for (std::size_t j = 0; j < bb.size(); ++j) {
    const auto& p = bb.particles[j];
    Vec3 dx[4];
    const Real at = xpbd ? bb.compliance[j] * inv_h2 : 0;
    const Real dl = Bending::project(x[p[0]], x[p[1]], x[p[2]], x[p[3]], w[p[0]], w[p[1]], w[p[2]], w[p[3]],
                                     bb.rest_angle[j], at, xpbd ? lambda_bending_[j] : 0, dx[0], dx[1],
                                     dx[2], dx[3]);
    const Real s = jacobi_scale_bending_[j] * (xpbd ? 1 : pbd_k_bending_[j]);
    if (xpbd) lambda_bending_[j] += s * dl;
    for (int k = 0; k < 4; ++k) acc[p[k]] += s * dx[k];
  }
  const auto& pins = model.pins;
  for (std::size_t j = 0; j < pins.size(); ++j) {
    const Index i = pins.particle[j];
    Vec3 dx;
    const Real at = xpbd ? pins.compliance[j] * inv_h2 : 0;
    const Vec3 dl = Pin::project(x[i], w[i], pins.target[j], at, xpbd ? lambda_pin_[j] : Vec3::Zero(), dx);
    const Real s = jacobi_scale_pin_[j];
    if (xpbd) lambda_pin_[j] += s * dl;
    acc[i] += s * dx;
  }
  for (std::size_t i = 0; i < x.size(); ++i) x[i] += acc[i];
}

// Contacts touch one particle each, so Gauss-Seidel and Jacobi visit them alike.
void PositionBasedSolver::project_contacts(const Model& model, std::vector<Vec3>& x) {
  if (model.colliders.empty()) return;
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (model.inverse_mass[i] == 0) continue;
    for (const Collider& c : model.colliders) contact_dx_[i] += collision::project_contact(c, x[i], x_start_[i]);
  }
}

// x <- y + M^-1 grad C(x)^T lambda + (contact displacement): removes the primal residual that
// plain XPBD assumes zero (Macklin et al. 2016, eq. 15 with g kept), so the fixed point is the
// exact minimiser of G.
void PositionBasedSolver::restore_primal(const Model& model, std::vector<Vec3>& x) {
  const auto& w = model.inverse_mass;
  std::fill(jacobi_dx_.begin(), jacobi_dx_.end(), Vec3::Zero());
  auto& f = jacobi_dx_;  // grad C^T lambda per particle
  const auto& d = model.distance;
  for (std::size_t j = 0; j < d.size(); ++j) {
    const Index a = d.particles[j][0], b = d.particles[j][1];
    Vec3 ga, gb;
    Distance::gradient(x[a], x[b], ga, gb);
    f[a] += lambda_distance_[j] * ga;
    f[b] += lambda_distance_[j] * gb;
  }
  const auto& bb = model.bending;
  for (std::size_t j = 0; j < bb.size(); ++j) {
    const auto& p = bb.particles[j];
    Vec3 g[4];
    Bending::gradient(x[p[0]], x[p[1]], x[p[2]], x[p[3]], g[0], g[1], g[2], g[3]);
    for (int k = 0; k < 4; ++k) f[p[k]] += lambda_bending_[j] * g[k];
  }
  for (std::size_t j = 0; j < model.pins.size(); ++j) f[model.pins.particle[j]] += lambda_pin_[j];
  for (std::size_t i = 0; i < x.size(); ++i)
    if (w[i] > 0) x[i] = y_[i] + w[i] * f[i] + contact_dx_[i];
}

void PositionBasedSolver::residuals(const Model& model, const std::vector<Vec3>& x, Real h,
                                    StepReport& report) {
  const auto& w = model.inverse_mass;
  const bool xpbd = kind_ == PositionBasedKind::xpbd;
  const Real inv_h2 = 1 / (h * h);
  // Constraint residual r = C + alpha~ lambda (XPBD) or C (PBD).
  Real r2 = 0;
  const auto& d = model.distance;
  for (std::size_t j = 0; j < d.size(); ++j) {
    const Index a = d.particles[j][0], b = d.particles[j][1];
    const Real r = Distance::value(x[a], x[b], d.rest_length[j]) +
                   (xpbd ? d.compliance[j] * inv_h2 * lambda_distance_[j] : 0);
    r2 += r * r;
  }
  const auto& bb = model.bending;
  for (std::size_t j = 0; j < bb.size(); ++j) {
    const auto& p = bb.particles[j];
    const Real r = Bending::value(x[p[0]], x[p[1]], x[p[2]], x[p[3]], bb.rest_angle[j]) +
                   (xpbd ? bb.compliance[j] * inv_h2 * lambda_bending_[j] : 0);
    r2 += r * r;
  }
  for (std::size_t j = 0; j < model.pins.size(); ++j) {
    const Vec3 r = Pin::value(x[model.pins.particle[j]], model.pins.target[j]) +
                   (xpbd ? Vec3(model.pins.compliance[j] * inv_h2 * lambda_pin_[j]) : Vec3::Zero());
    r2 += r.squaredNorm();
  }
  report.constraint_residual = std::sqrt(r2);
  if (!xpbd) {
    report.primal_residual = report.constraint_residual;
    return;
  }
  // Primal residual g = M (x - y) - grad C^T lambda - M (contact displacement).
  std::vector<Vec3>& g = jacobi_dx_;  // scratch, sized once
  std::fill(g.begin(), g.end(), Vec3::Zero());
  for (std::size_t j = 0; j < d.size(); ++j) {
    const Index a = d.particles[j][0], b = d.particles[j][1];
    Vec3 ga, gb;
    Distance::gradient(x[a], x[b], ga, gb);
    g[a] -= lambda_distance_[j] * ga;
    g[b] -= lambda_distance_[j] * gb;
  }
  for (std::size_t j = 0; j < bb.size(); ++j) {
    const auto& p = bb.particles[j];
    Vec3 gr[4];
    Bending::gradient(x[p[0]], x[p[1]], x[p[2]], x[p[3]], gr[0], gr[1], gr[2], gr[3]);
    for (int k = 0; k < 4; ++k) g[p[k]] -= lambda_bending_[j] * gr[k];
  }
  for (std::size_t j = 0; j < model.pins.size(); ++j) g[model.pins.particle[j]] -= lambda_pin_[j];
  Real g2 = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (w[i] == 0) continue;
    const Real m = model.mass[i];
    g2 += (g[i] + m * (x[i] - y_[i] - contact_dx_[i])).squaredNorm();
  }
  report.primal_residual = std::sqrt(g2);
}

void PositionBasedSolver::iterate(const Model& model, std::vector<Vec3>& x, Real h) {
  if (scheme_ == IterationScheme::gauss_seidel) iterate_gauss_seidel(model, x, h);
  else iterate_jacobi(model, x, h);
  project_contacts(model, x);
}

StepReport PositionBasedSolver::step(const Model& model, State& state, const StepOptions& options) {
  const int substeps = std::max(1, options.substeps);
  const int iterations = std::max(1, options.iterations);
  const Real h = options.dt / substeps;
  if (kind_ == PositionBasedKind::pbd) update_pbd_stiffness(model, iterations);
  StepReport report;
  auto& x = state.position;
  for (int s = 0; s < substeps; ++s) {
    predict(model, state, h);
    for (int k = 0; k < iterations; ++k) {
      if (primal_correction_ && k > 0) restore_primal(model, x);
      iterate(model, x, h);
    }
    for (std::size_t i = 0; i < x.size(); ++i) state.velocity[i] = (x[i] - x_start_[i]) / h;
    state.time += h;
  }
  report.iterations = iterations;
  residuals(model, x, h, report);
  return report;
}

}  // namespace taut
