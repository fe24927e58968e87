#include "solvers/stable_constrained/stable_constrained_solver.hpp"

#include <taut/error.hpp>

#include "elements/element_types.hpp"

#include <array>
#include <cassert>
#include <cmath>

namespace taut {

namespace {

// f.template operator()<E>(batch, j) for every element of a kkt_row type (a row of the KKT
// system: springs, volume, pins), in table order.
template <class F>
void for_each_row_element(const Model& model, F&& f) {
  elements::for_each_element_type([&]<class E>() {
    if constexpr (E::kkt_row)
      elements::for_each_element_of<E>(model, [&](const auto& batch, std::size_t, Index j) {
        f.template operator()<E>(batch, j);
      });
  });
}

}  // namespace

StableConstrainedSolver::StableConstrainedSolver(const SolverDesc& desc, const Model& model)
    : tolerance_(desc.tolerance), potential_(model) {
  prepare(model);
}

void StableConstrainedSolver::prepare(const Model& model) {
  model_ = &model;
  potential_ = IncrementalPotential(model);
  energies_.clear();
  pattern_analyzed_ = false;
  // Its KKT system keeps the stiff constraints (springs, volume, pins: kkt_row in the element
  // table) as compliant rows and every other type as an energy of the Hessian, so a hard
  // element of another type, or an inequality, has no place in it.
  if (const char* why = elements::first_refusal(model, []<class E>(const typename E::Batch& b, Index j) -> const char* {
        if constexpr (E::hard_form == elements::HardForm::inequality) return E::constraint_reason;
        if constexpr (!E::kkt_row && E::constraint_reason != nullptr)
          if (!E::in_energy(b, j)) return E::constraint_reason;
        return nullptr;
      }))
    throw InputError("solver.name", std::string("stable-constrained takes rows of springs, volume and pins and every other "
                                                "element as an energy; this scene has ") +
                                        why + " (pbd and xpbd take it)");
  std::array<bool, elements::element_type_count> row_kind{};
  elements::for_each_element_type([&]<class E>() { row_kind[std::size_t(E::kind)] = E::kkt_row; });
  for (const ElementRef& e : potential_.elements())
    if (!row_kind[std::size_t(e.kind)]) energies_.push_back(e);
  // The rows: every element's multipliers() rows, kkt_row types in table order, each with its
  // element's compliance.
  rows_ = 0;
  for_each_row_element(model, [&]<class E>(const auto& batch, Index) { rows_ += E::multipliers(batch); });
  alpha_.resize(rows_);
  Eigen::Index row = 0;
  for_each_row_element(model, [&]<class E>(const auto& batch, Index j) {
    for (int q = 0; q < E::multipliers(batch); ++q) alpha_[row++] = batch.compliance[std::size_t(j)];
  });
  Real mass = 0;
  Index free = 0;
  for (std::size_t i = 0; i < model.particle_count(); ++i)
    if (model.inverse_mass[i] > 0) {
      mass += model.mass[i];
      ++free;
    }
  scale_ = free > 0 ? mass / free : 1;  // times 1/h^2 in set_step
  trial_.resize(model.particle_count());
  const Eigen::Index n = potential_.dofs() + rows_;
  lambda_.resize(rows_);
  lambda_trial_.resize(rows_);
  r_.resize(n);
  r_trial_.resize(n);
  rhs_.resize(n);
  sol_.resize(n);
  dx_.resize(potential_.dofs());
  kkt_.resize(n, n);
  prepared(model);
}



void StableConstrainedSolver::set_step(const State& start, Real h) {
  potential_.set_step(start, h);
  h_ = h;
}

Real StableConstrainedSolver::merit(const Eigen::VectorXd& r) const {
  const Eigen::Index d = potential_.dofs();
  const Real s = scale_ / (h_ * h_);
  return r.head(d).squaredNorm() + s * s * r.tail(rows_).squaredNorm();
}

Real StableConstrainedSolver::residual(const std::vector<Vec3>& x, const Eigen::VectorXd& lambda, Eigen::VectorXd& r,
                                       Eigen::SparseMatrix<Real>* kkt, Real hard_regularisation) {
  const Model& model = *model_;
  const Eigen::Index d = potential_.dofs();
  const Real inv_h2 = 1 / (h_ * h_);
  const Real s = scale_ * inv_h2;
  const auto& y = potential_.inertial_target();
  r.setZero(d + rows_);
  if (kkt) triplets_.clear();
  auto dof = [&](Index p) { return potential_.dof(p); };
  auto add_r = [&](Index p, const Vec3& v) {
    if (dof(p) >= 0) r.segment<3>(dof(p)) += v;
  };
  // Every entry, zeros included: the pattern is analysed once.
  auto add_block = [&](Index a, Index b, const Mat3& K) {
    if (dof(a) < 0 || dof(b) < 0) return;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) triplets_.emplace_back(dof(a) + i, dof(b) + j, K(i, j));
  };
  // Row `row` of J at particle p (and its transpose).
  auto add_jacobian = [&](Eigen::Index row, Index p, const Vec3& g) {
    if (dof(p) < 0) return;
    for (int i = 0; i < 3; ++i) {
      triplets_.emplace_back(d + row, dof(p) + i, g[i]);
      triplets_.emplace_back(dof(p) + i, d + row, g[i]);
    }
  };
  auto add_diagonal = [&](Eigen::Index row, Real gradient2) {
    // -alpha; a hard row gets -eps |grad C|^2 h^2 / m (relative eps to J A^-1 J^T), so that
    // redundant hard constraints keep the matrix regular. The residual keeps alpha exact.
    const Real a = alpha_[row] > 0 ? alpha_[row] : hard_regularisation * gradient2 / s;
    triplets_.emplace_back(d + row, d + row, -a);
  };
  // Inertia.
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (dof(Index(i)) < 0) continue;
    const Real m = model.mass[i] * inv_h2;
    add_r(Index(i), m * (x[i] - y[i]));
    if (kkt) add_block(Index(i), Index(i), m * Mat3::Identity());
  }
  // Energies: tetrahedra and membranes (exact Hessians) and bending (Gauss-Newton).
  for (const ElementRef& e : energies_) {
    Index p[4];
    Vec3 g[4];
    Mat3 H[16];
    const int n = potential_.element_particles(e, p);
    potential_.element_terms(e, x, g, kkt ? H : nullptr, false);
    for (int a = 0; a < n; ++a) add_r(p[a], g[a]);
    if (kkt)
      for (int a = 0; a < n; ++a)
        for (int b = 0; b < n; ++b) add_block(p[a], p[b], H[a * n + b]);
  }
  // Contacts: the barrier and lagged friction of every pair (PSD blocks; a body pair's zeros
  // too, so the pattern changes only with the potential's pattern_revision).
  potential_.contact_terms(x, &r, kkt ? &triplets_ : nullptr);
  // The rows (springs C = |x_a - x_b| - l, volume C = det F - 1, pins C = x - target): C + alpha
  // lambda, the Jacobian rows (grad C_q as constraint_force at a unit lambda) and the geometric
  // stiffness -sum lambda_q d2C_q (constraint_hessian, exact).
  const elements::ElementContext context{potential_.pin_target().data()};
  Eigen::Index row = 0;
  for_each_row_element(model, [&]<class E>(const auto& batch, Index j) {
    constexpr int n = E::arity;
    const auto p = E::particles(batch, j);
    const auto nodes = elements::gather(x, p);
    const int m = E::multipliers(batch);
    assert(m <= 3);
    Real c[3], unit[3], minus_lambda[3];
    E::constraint_value(batch, j, nodes, context, c);
    for (int q = 0; q < m; ++q) {
      for (int k = 0; k < m; ++k) unit[k] = k == q;
      Vec3 g[n];
      E::constraint_force(batch, j, nodes, context, 0, unit, g);
      const Real l = lambda[row + q];
      minus_lambda[q] = -l;
      Real g2 = 0;
      for (int a = 0; a < n; ++a) {
        add_r(p[a], -l * g[a]);
        if (kkt) add_jacobian(row + q, p[a], g[a]);
        g2 += g[a].squaredNorm();
      }
      r[d + row + q] = c[q] + alpha_[row + q] * l;
      if (kkt) add_diagonal(row + q, g2);
    }
    if (kkt) {
      Mat3 K[n * n];
      E::constraint_hessian(batch, j, nodes, minus_lambda, K);
      for (int a = 0; a < n; ++a)
        for (int b = 0; b < n; ++b) add_block(p[a], p[b], K[n * a + b]);
    }
    row += m;
  });
  if (kkt) {
    if (kkt->rows() != d + rows_) kkt->resize(d + rows_, d + rows_);
    assembly_.assemble(triplets_, *kkt);
  }
  return merit(r);
}

Real StableConstrainedSolver::hard_violation(const std::vector<Vec3>& x) const {
  Real c2 = 0;
  const elements::ElementContext context{potential_.pin_target().data()};
  for_each_row_element(*model_, [&]<class E>(const auto& batch, Index j) {
    const Real c = E::violation(batch, j, elements::gather(x, E::particles(batch, j)), context);
    c2 += c * c;
  });
  return std::sqrt(c2);
}

void StableConstrainedSolver::solve(const Model& model, const StepData& data, State& state, StepReport& report) {
  const Eigen::Index d = potential_.dofs();
  constexpr Real regularisation = 1e-10;
  auto& x = state.position;
  model_ = &model;
  potential_.set_step(model, data);
  potential_.make_feasible(x);  // a start on or inside a surface (a moving collider's sweep)
  h_ = data.h;
  {
    // Multipliers consistent with x_n where compliant (lambda = -C/alpha: then r_x = grad G and
    // the first iteration is Newton's on G), 0 where hard.
    lambda_.setZero();
    residual(x, lambda_, r_);
    for (Eigen::Index j = 0; j < rows_; ++j)
      if (alpha_[j] > 0) lambda_[j] = -r_[d + j] / alpha_[j];
    Real phi = residual(x, lambda_, r_, &kkt_, regularisation);
    const Real phi0 = std::max(phi, Real(1e-300));
    if (observer_) observer_(0, x);
    int it = 0;
    for (; it < data.iterations && phi > tolerance_ * tolerance_ * phi0; ++it) {
      if (!pattern_analyzed_ || analyzed_revision_ != potential_.pattern_revision()) {
        lu_.analyzePattern(kkt_);
        pattern_analyzed_ = true;
        analyzed_revision_ = potential_.pattern_revision();
      }
      lu_.factorize(kkt_);
      if (lu_.info() != Eigen::Success)
        throw SimulationError("stable-constrained: the KKT system is singular at frame " + std::to_string(state.frame + 1));
      rhs_ = -r_;
      sol_ = lu_.solve(rhs_);
      if (!sol_.allFinite()) throw SimulationError("stable-constrained: non-finite KKT solution");
      // Backtracking on the merit (Armijo; an exact Newton direction has slope -2 phi), from
      // the largest step that crosses no contact (1 without contacts).
      dx_ = sol_.head(d);
      Real t = potential_.max_step(x, dx_);
      bool decreased = false;
      for (int ls = 0; ls < 30; ++ls, t *= Real(0.5)) {
        for (std::size_t i = 0; i < x.size(); ++i) {
          const Index k = potential_.dof(Index(i));
          trial_[i] = k < 0 ? x[i] : Vec3(x[i] + t * sol_.segment<3>(k));
        }
        lambda_trial_ = lambda_ - t * sol_.tail(rows_);
        if (residual(trial_, lambda_trial_, r_trial_) <= (1 - Real(2e-4) * t) * phi) {
          decreased = true;
          break;
        }
      }
      if (!decreased) break;  // round-off floor
      x.swap(trial_);
      lambda_.swap(lambda_trial_);
      // A step cut short by a surface particle's zone: the pairs between bodies anew around the
      // path to x (IncrementalPotential::redetect_surface), as newton does.
      if (potential_.surface_zone_reached()) potential_.redetect_surface(x);
      phi = residual(x, lambda_, r_, &kkt_, regularisation);
      if (observer_) observer_(it + 1, x);
    }
    last_iterations_ = it;
    last_primal_ = r_.head(d).norm();
    last_constraint_ = r_.tail(rows_).norm();
    report.iterations = it;
    report.primal_residual = last_primal_;
    report.constraint_residual = last_constraint_;
  }
}

void StableConstrainedSolver::residuals(const Model& model, const State& state, const StepData& data,
                                        StepReport& report) {
  (void)model;
  (void)data;
  (void)state;
  report.primal_residual = last_primal_;
  report.constraint_residual = last_constraint_;
}

}  // namespace taut
