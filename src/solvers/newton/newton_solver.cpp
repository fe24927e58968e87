#include "solvers/newton/newton_solver.hpp"

#include <taut/error.hpp>

#include <algorithm>
#include <cmath>
#include <limits>

namespace taut {

NewtonSolver::NewtonSolver(const SolverDesc& desc, const Model& model)
    : tolerance_(desc.tolerance),
      max_iterations_(desc.iterations),
      static_(desc.static_solve),
      potential_(model),
      constraints_(model, potential_) {
  prepare(model);
}

void NewtonSolver::prepare(const Model& model) {
  potential_ = IncrementalPotential(model);
  potential_.set_static(static_);
  constraints_ = HardConstraints(model, potential_);
  pattern_analyzed_ = false;
  // Hard constraints are equality constraints of the SQP below; contacts are the potential's
  // barrier (IPC); tethers would be inequalities.
  if (model.tethers.size() > 0)
    throw InputError("solver.name", "newton does not take tethers (long-range attachments are inequality constraints): "
                                    "set \"tethers\": false or use pbd/xpbd");
  if (static_) {
    // The zone that keeps the pairs between bodies complete follows each particle's path
    // x_n -> y, which a static solve leaves (IncrementalPotential::set_surface_contacts).
    if (model.contact.enabled())
      throw InputError("solver.static", "a static solve does not take contact between bodies (the scene's `contact` "
                                        "block); solve in time, or remove `contact`");
    if (!constraints_.empty())
      throw InputError("solver.static", "a static solve takes elastic energies only; this model has hard constraints "
                                        "(compliance 0): give them a compliance, or solve in time");
    // Without a pin or a collider a body's rigid motions cost no energy: the static problem is
    // singular (and a free body under gravity has no equilibrium at all).
    if (model.colliders.empty())
      for (const ObjectRange& o : model.objects) {
        bool held = false;
        for (Index i = o.first_particle; i < o.first_particle + o.particle_count && !held; ++i)
          held = model.inverse_mass[std::size_t(i)] == 0;
        for (std::size_t j = 0; j < model.pins.size() && !held; ++j)
          held = model.pins.particle[j] >= o.first_particle && model.pins.particle[j] < o.first_particle + o.particle_count;
        if (!held)
          throw InputError("solver.static", "object '" + o.name + "' has no pin and the scene no collider: its static "
                                            "equilibrium is singular (rigid motions cost no energy); pin it, or solve in time");
      }
  }
  const Eigen::Index n = potential_.dofs(), m = constraints_.size();
  trial_.resize(model.particle_count());
  converged_.resize(model.particle_count());
  kinematic_end_.resize(model.kinematic.size());
  r0_.resize(n);
  offset_.resize(n);
  soc_.resize(model.particle_count());
  g_.resize(n);
  d_.resize(n);
  H_.resize(n + m, n + m);
  lambda_.setZero(m);
  c_.resize(m);
  c_trial_.resize(m);
  grad_l_.resize(n);
  rhs_.resize(n + m);
  sol_.resize(n + m);
  residual_.resize(n + m);
  correction_.resize(n + m);
  regularisation_.resize(m);
  prepared(model);
}

// The symbolic factorisation, again whenever the pattern changed (the pairs between bodies).
void NewtonSolver::analyze_pattern() {
  if (pattern_analyzed_ && analyzed_revision_ == potential_.pattern_revision()) return;
  ldlt_.analyzePattern(H_);
  pattern_analyzed_ = true;
  analyzed_revision_ = potential_.pattern_revision();
}

void NewtonSolver::trial_point(const std::vector<Vec3>& x, Real step, std::vector<Vec3>& out) const {
  for (std::size_t i = 0; i < x.size(); ++i) {
    const Index k = potential_.dof(Index(i));
    out[i] = k < 0 ? x[i] : Vec3(x[i] + step * d_.segment<3>(k));
  }
}

NewtonSolver::Outcome NewtonSolver::minimise(std::vector<Vec3>& x, Real scale, int max_iterations) {
  Real G = potential_.hessian(x, g_, triplets_);
  const Real g0 = std::max(scale < 0 ? g_.norm() : scale, Real(1e-300));
  start_gradient_ = g0;
  Outcome out;
  int& it = out.iterations;
  for (;; ++it) {
    if (g_.norm() <= tolerance_ * g0) {
      out.stop = Stop::converged;
      break;
    }
    if (it >= max_iterations) {
      out.stop = Stop::iterations;
      break;
    }
    assembly_.assemble(triplets_, H_);
    analyze_pattern();
    ldlt_.factorize(H_);
    bool newton_step = ldlt_.info() == Eigen::Success;
    if (newton_step) d_ = ldlt_.solve(-g_);
    if (!newton_step || !d_.allFinite()) {
      d_ = -g_;  // PSD + M/h^2 makes this rare; static: a mechanism the pins leave free
      newton_step = false;
    }
    if (potential_.is_static() && newton_step) {
      // The Newton step no longer changes x in floating point: the gradient is at its round-off
      // (the static gradient has no M/h^2 |dx| term to keep resolving it).
      Real extent = 0;
      for (const Vec3& p : x) extent = std::max(extent, p.cwiseAbs().maxCoeff());
      if (d_.lpNorm<Eigen::Infinity>() <= 16 * std::numeric_limits<Real>::epsilon() * extent) {
        out.stop = Stop::floor;
        break;
      }
    }
    const Real slope = g_.dot(d_);
    bool accepted = false;
    // The largest step that crosses no contact (CCD, IncrementalPotential::max_step; 1 without).
    const Real step_bound = potential_.max_step(x, d_);
    if (-slope <= Real(64) * std::numeric_limits<Real>::epsilon() * std::abs(G)) {
      // G's value can no longer resolve the decrease (|g|^2/|H| is below its round-off), though
      // the gradient may still be far from its own. Near the minimiser the full Newton step
      // still shrinks the gradient: take it while it does, so the ground truth converges to the
      // gradient's round-off, not G's.
      trial_point(x, step_bound, trial_);
      potential_.gradient(trial_, g_trial_);
      accepted = g_trial_.norm() < g_.norm();
      if (!accepted) out.stop = Stop::floor;
    } else {
      // Backtracking line search on G (Armijo, c = 1e-4), from the contact bound. G is evaluated
      // without its large constant (IncrementalPotential), so its round-off is that of E and the
      // work of the loads, not of h^2 |a|_M^2 / 2.
      Real step = step_bound;
      for (int ls = 0; ls < 40 && !accepted; ++ls, step *= Real(0.5)) {
        trial_point(x, step, trial_);
        accepted = potential_.value(trial_) <= G + Real(1e-4) * step * slope;
      }
      if (!accepted) out.stop = Stop::stalled;
    }
    // No decrease even at tiny steps, or a full step that no longer shrinks the gradient: the
    // round-off floor; further iterations would only repeat the factorisation.
    if (!accepted) break;
    x.swap(trial_);
    // A step cut short by a surface particle's zone: the pairs between bodies anew around the
    // path to x, so that the next steps have room (IncrementalPotential::redetect_surface).
    if (potential_.surface_zone_reached()) potential_.redetect_surface(x);
    G = potential_.hessian(x, g_, triplets_);
  }
  last_gradient_ = g_.norm();
  last_violation_ = 0;
  return out;
}

// The static equilibrium of the substep's loads, by load stepping on the homotopy of the header.
void NewtonSolver::solve_static(const Model& model, const StepData& data, std::vector<Vec3>& x, StepReport& report) {
  const std::size_t kinematic = model.kinematic.size();
  for (std::size_t k = 0; k < kinematic; ++k) kinematic_end_[k] = x[std::size_t(model.kinematic[k])];
  auto place_pins = [&](std::vector<Vec3>& p, Real lambda) {
    for (std::size_t k = 0; k < kinematic; ++k) {
      const std::size_t i = std::size_t(model.kinematic[k]);
      p[i] = lambda == 1 ? kinematic_end_[k] : Vec3(data.start_position[i] + lambda * (kinematic_end_[k] - data.start_position[i]));
    }
  };
  // The load's scale: the external force, the unbalanced force at x_n with the pins moved, and
  // r0, the one with the pins where they were.
  potential_.set_load_offset(nullptr);
  potential_.gradient(x, g_);
  const Real pinned_force = g_.norm();
  place_pins(x, 0);
  potential_.gradient(x, r0_);
  const Real scale = std::max({potential_.load_norm(), r0_.norm(), pinned_force});
  std::copy(x.begin(), x.end(), converged_.begin());
  Real reached = 0, increment = 1;
  int halvings = 0, steps = 0, iterations = 0;
  while (reached < 1 && scale > 0 && std::isfinite(scale)) {
    const Real lambda = std::min(Real(1), reached + increment);
    offset_ = -(1 - lambda) * r0_;  // the load f - b = f + (1 - l) r0
    potential_.set_load_offset(&offset_);
    std::copy(converged_.begin(), converged_.end(), x.begin());
    place_pins(x, lambda);
    const Outcome out = minimise(x, scale, max_iterations_);
    iterations += out.iterations;
    if (out.stop == Stop::converged || out.stop == Stop::floor) {
      std::swap(converged_, x);
      reached = lambda;
      ++steps;
      // An increment that converged in half the iterations or less: try a longer one.
      if (2 * out.iterations <= max_iterations_) increment = std::min(2 * increment, Real(1));
    } else {
      // The smallest increment is 2^-max_load_halvings of the load.
      if (increment <= std::ldexp(Real(1), -max_load_halvings)) break;
      increment *= Real(0.5);
      ++halvings;
    }
  }
  std::copy(converged_.begin(), converged_.end(), x.begin());
  place_pins(x, 1);  // solvers keep the pipeline's targets, even where the load was not all reached
  potential_.set_load_offset(nullptr);
  if (reached < 1 && scale > 0) {
    potential_.gradient(x, g_);  // the substep's own problem (l = 1) at the state reached
    last_gradient_ = g_.norm();
    report.warnings |= warning_not_converged;
  } else if (scale == 0) {
    last_gradient_ = 0;
    reached = 1;
  }
  start_gradient_ = std::max(scale, Real(1e-300));
  last_violation_ = 0;
  last_iterations_ = iterations;
  report.iterations = iterations;
  report.load_steps += steps;
  report.load_halvings += halvings;
  report.load_fraction = reached;
}

// K sol = rhs with K the regularised (quasi-definite) KKT matrix in H_, then two steps of
// iterative refinement against the unregularised one (K + diag(0, D)).
void NewtonSolver::solve_kkt(const Eigen::VectorXd& rhs, Eigen::VectorXd& sol) {
  const Eigen::Index m = constraints_.size();
  sol = ldlt_.solve(rhs);
  for (int pass = 0; pass < 2; ++pass) {
    residual_.noalias() = H_ * sol;
    residual_.tail(m) += regularisation_.cwiseProduct(sol.tail(m));
    residual_ = rhs - residual_;
    correction_ = ldlt_.solve(residual_);
    sol += correction_;
  }
}

int NewtonSolver::minimise_constrained(std::vector<Vec3>& x) {
  const Eigen::Index n = potential_.dofs(), m = constraints_.size();
  const Real h = potential_.step_size();
  lambda_.setZero();
  Real G = potential_.hessian(x, g_, triplets_);
  constraints_.evaluate(x, c_, true);
  const Real g0 = std::max(g_.norm(), Real(1e-300));
  start_gradient_ = g0;
  auto lagrangian_gradient = [&] {
    grad_l_ = g_;
    constraints_.add_jacobian_transpose(lambda_, grad_l_);
  };
  lagrangian_gradient();
  Real mu = 0;  // l1 merit penalty, non-decreasing within the step
  int it = 0;
  for (; it < max_iterations_; ++it) {
    if (grad_l_.norm() <= tolerance_ * g0 && constraints_.max_scaled(c_) <= tolerance_) break;
    // KKT matrix [H + curvature, J^T; J, -D], D_j = 1e-8 h^2 (J M^-1 J^T)_jj: 1e-8 of the Schur
    // complement's diagonal for H ~ M/h^2, so each refinement pass gains about 8 digits.
    constraints_.add_curvature(x, lambda_, triplets_);
    constraints_.add_jacobian_triplets(n, triplets_);
    for (Eigen::Index j = 0; j < m; ++j) {
      const Real s = h * h * constraints_.schur_diagonal(j);
      regularisation_[j] = s > 0 ? Real(1e-8) * s : Real(1);
      triplets_.emplace_back(n + j, n + j, -regularisation_[j]);
    }
    assembly_.assemble(triplets_, H_);
    analyze_pattern();
    ldlt_.factorize(H_);
    if (ldlt_.info() != Eigen::Success) break;
    rhs_.head(n) = -grad_l_;
    rhs_.tail(m) = -c_;
    solve_kkt(rhs_, sol_);
    if (!sol_.allFinite()) break;
    d_ = sol_.head(n);
    // Penalty above the new multipliers: then the step is a descent direction of the merit,
    // D = grad G.dx - mu |C|_1 <= -dx^T H dx - (mu - |lambda+|_inf) |C|_1 (N&W eq. 18.36).
    mu = std::max(mu, 2 * (lambda_ + sol_.tail(m)).lpNorm<Eigen::Infinity>());
    const Real c1 = c_.lpNorm<1>();
    const Real phi0 = G + mu * c1;
    const Real slope = g_.dot(d_) - mu * c1;
    auto merit = [&](const std::vector<Vec3>& p, Real& Gp) {
      Gp = potential_.value(p);
      constraints_.evaluate(p, c_trial_, false);
      return Gp + mu * c_trial_.lpNorm<1>();
    };
    // The largest step that crosses no contact; a bounded step skips the second-order correction.
    const Real step_bound = potential_.max_step(x, d_);
    Real step = step_bound, G_new = 0;
    bool accepted = false;
    trial_point(x, step, trial_);
    if (merit(trial_, G_new) <= phi0 + Real(1e-4) * step * slope) {
      accepted = true;
    } else if (step < 1) {
      for (int ls = 1; ls < 40 && !accepted; ++ls) {
        step *= Real(0.5);
        trial_point(x, step, trial_);
        accepted = merit(trial_, G_new) <= phi0 + Real(1e-4) * step * slope;
      }
    } else {
      // Second-order correction: the least-H-norm d with J d = -C(x + dx), same factorisation.
      rhs_.head(n).setZero();
      rhs_.tail(m) = -c_trial_;
      solve_kkt(rhs_, correction_);
      for (std::size_t i = 0; i < x.size(); ++i) {
        const Index k = potential_.dof(Index(i));
        soc_[i] = k < 0 ? trial_[i] : Vec3(trial_[i] + correction_.segment<3>(k));
      }
      if (correction_.allFinite() && potential_.feasible(soc_) && merit(soc_, G_new) <= phi0 + Real(1e-4) * slope) {
        accepted = true;
        trial_.swap(soc_);
      } else {
        for (int ls = 1; ls < 40 && !accepted; ++ls) {
          step *= Real(0.5);
          trial_point(x, step, trial_);
          accepted = merit(trial_, G_new) <= phi0 + Real(1e-4) * step * slope;
        }
      }
    }
    if (!accepted) break;  // the merit is at its round-off floor
    x.swap(trial_);
    lambda_ += step * sol_.tail(m);
    G = potential_.hessian(x, g_, triplets_);
    constraints_.evaluate(x, c_, true);
    lagrangian_gradient();
  }
  last_gradient_ = grad_l_.norm();
  last_violation_ = m > 0 ? c_.lpNorm<Eigen::Infinity>() : 0;
  return it;
}

void NewtonSolver::solve(const Model& model, const StepData& data, State& state, StepReport& report) {
  // Start from x_n, not y: for large steps y is far outside the elastic basin, and
  // |grad G(x_n)| (the net force at the start) sets the tolerance's scale.
  potential_.set_step(model, data);
  auto& x = state.position;
  potential_.make_feasible(x);  // a start on or inside a surface (a moving collider's sweep)
  if (static_) {
    solve_static(model, data, x, report);
    report.primal_residual = last_gradient_;
    report.constraint_residual = last_gradient_ / start_gradient_;  // relative to the load
    return;
  }
  const int it = constraints_.empty() ? minimise(x, -1, max_iterations_).iterations : minimise_constrained(x);
  last_iterations_ = it;
  if (it >= max_iterations_ && last_gradient_ > tolerance_ * start_gradient_) report.warnings |= warning_not_converged;
  report.iterations = it;
  report.primal_residual = last_gradient_;
  // Unconstrained: |grad G| relative to the start; constrained: max |C| (constraint units).
  report.constraint_residual = constraints_.empty() ? last_gradient_ / start_gradient_ : last_violation_;
}

void NewtonSolver::residuals(const Model& model, const State& state, const StepData& data, StepReport& report) {
  (void)model;
  (void)state;
  (void)data;
  report.primal_residual = last_gradient_;
  report.constraint_residual = constraints_.empty() ? report.constraint_residual : last_violation_;
}

}  // namespace taut
