#include "solvers/quasi_newton/quasi_newton_solver.hpp"

#include <taut/error.hpp>

#include <cassert>
#include <cmath>

namespace taut {

QuasiNewtonSolver::QuasiNewtonSolver(const SolverDesc& desc, const Model& model, int history, ProjectiveWeights weights)
    : tolerance_(desc.tolerance), history_(std::max(1, history)), weights_(weights), potential_(model) {
  prepare(model);
}

void QuasiNewtonSolver::prepare(const Model& model) {
  potential_ = IncrementalPotential(model);
  // Refuse before building the system: a hard constraint's compliance 0 would put 1/0 in it.
  std::string reason;
  if (!potential_.is_energy(reason)) throw InputError("solver.name", "quasi-newton needs a scene that is all energy; this one has " + reason);
  system_.emplace(model, weights_);
  assert(potential_.dofs() == 3 * Eigen::Index(system_->free_count()));
  const Eigen::Index n = potential_.dofs();
  trial_.resize(model.particle_count());
  g_.resize(n);
  g_trial_.resize(n);
  d_.resize(n);
  q_.resize(n);
  s_.resize(n, history_);
  y_.resize(n, history_);
  rho_.resize(history_);
  alpha_.resize(history_);
  rhs_.resize(system_->free_count(), 3);
  solution_.resize(system_->free_count(), 3);
  prepared(model);
}

// r = S^-1 q: the DOFs are 3 per free particle in order, i.e. q is (n_free x 3) row-major.
void QuasiNewtonSolver::apply_initial_inverse(const Eigen::VectorXd& q, Eigen::VectorXd& r) {
  using RowMajorX3 = Eigen::Matrix<Real, Eigen::Dynamic, 3, Eigen::RowMajor>;
  rhs_ = Eigen::Map<const RowMajorX3>(q.data(), system_->free_count(), 3);
  system_->solve(rhs_, solution_);
  Eigen::Map<RowMajorX3>(r.data(), system_->free_count(), 3) = solution_;
}

void QuasiNewtonSolver::solve(const Model& model, const StepData& data, State& state, StepReport& report) {
  system_->factor(data.h);  // a no-op while h is unchanged
  auto& x = state.position;
  {
    potential_.set_step(model, data);
    potential_.make_feasible(x);  // a start on or inside a surface (a moving collider's sweep)
    Real G = potential_.gradient(x, g_);
    int evaluations = 1;
    // The tolerance's scale: the net force at x_n (as Newton), whatever the start.
    const Real g0 = std::max(g_.norm(), Real(1e-300));
    if (guess_ != InitialGuess::previous_position) {
      const Real G_y = potential_.gradient(potential_.inertial_target(), g_trial_);
      ++evaluations;
      // y may lie inside a collider: the barrier needs a start outside every contact; with
      // contact between bodies, one that x_n reaches without crossing a pair.
      const bool start_ok = model.contact.enabled() ? potential_.reachable(x, potential_.inertial_target(), d_)
                                                    : potential_.feasible(potential_.inertial_target());
      if ((guess_ == InitialGuess::inertial_target || G_y < G) && start_ok) {
        x = potential_.inertial_target();
        G = G_y;
        g_.swap(g_trial_);
      }
    }
    if (observer_) observer_(0, x);
    int stored = 0, newest = -1, it = 0;
    Real gnorm = g_.norm();
    for (; it < data.iterations && gnorm > tolerance_ * g0; ++it) {
      // Two-loop recursion: d = -H g with H0 = S^-1 (Liu et al. 2017, algorithm 1).
      q_ = g_;
      for (int k = 0; k < stored; ++k) {
        const int i = (newest - k + history_) % history_;
        alpha_[i] = rho_[i] * s_.col(i).dot(q_);
        q_ -= alpha_[i] * y_.col(i);
      }
      apply_initial_inverse(q_, d_);
      for (int k = stored - 1; k >= 0; --k) {
        const int i = (newest - k + history_) % history_;
        const Real beta = rho_[i] * y_.col(i).dot(d_);
        d_ += (alpha_[i] - beta) * s_.col(i);
      }
      d_ = -d_;
      Real slope = g_.dot(d_);
      if (!(slope < 0)) {  // not a descent direction (round-off): restart from H0
        stored = 0;
        apply_initial_inverse(g_, d_);
        d_ = -d_;
        slope = g_.dot(d_);
      }
      // Backtracking line search on G (Armijo, c = 1e-4). Near convergence the decrease of G is
      // below the round-off of its sum of element energies (neo-Hookean's psi cancels a
      // constant); there the approximate Wolfe condition of Hager & Zhang 2005 (eq. 23)
      // phi'(t) <= (2 delta - 1) phi'(0), delta = 0.1, with G within 1e-8 |G|, stands in: for a
      // quadratic it implies G(t) <= G + delta t phi'(0).
      Real t = potential_.max_step(x, d_), G_trial = G;  // no step crosses a contact (1 without)
      bool accepted = false;
      const Real slack = 1e-8 * std::abs(G);
      for (int ls = 0; ls < 40 && !accepted; ++ls) {
        for (std::size_t i = 0; i < x.size(); ++i) {
          const Index k = potential_.dof(Index(i));
          trial_[i] = k < 0 ? x[i] : Vec3(x[i] + t * d_.segment<3>(k));
        }
        G_trial = potential_.gradient(trial_, g_trial_);
        ++evaluations;
        accepted = G_trial <= G + Real(1e-4) * t * slope ||
                   (G_trial <= G + slack && g_trial_.dot(d_) <= -Real(0.8) * slope);
        if (!accepted) t *= Real(0.5);
      }
      if (!accepted) break;  // no decrease along a descent direction: converged to round-off
      // Curvature pair; skipped unless s.y > 0, which keeps H positive definite.
      q_ = g_trial_ - g_;
      const Real sy = t * d_.dot(q_);
      if (sy > 0 && sy > 1e-12 * t * d_.norm() * q_.norm()) {
        const int slot = (newest + 1) % history_;  // the oldest pair once the buffer is full
        s_.col(slot) = t * d_;
        y_.col(slot) = q_;
        rho_[slot] = 1 / sy;
        newest = slot;
        stored = std::min(stored + 1, history_);
      }
      x.swap(trial_);
      g_.swap(g_trial_);
      G = G_trial;
      // A step cut short by a surface particle's zone: the pairs between bodies anew around the
      // path to x (as newton does), so that the next steps have room. G is unchanged where both
      // lists are complete (IncrementalPotential::redetect_surface); G and its gradient are
      // evaluated again all the same, so that the line search compares values of one list.
      if (potential_.surface_zone_reached()) {
        potential_.redetect_surface(x);
        G = potential_.gradient(x, g_);
        ++evaluations;
      }
      gnorm = g_.norm();
      if (observer_) observer_(it + 1, x);
    }
    last_iterations_ = it;
    last_evaluations_ = evaluations;
    last_gradient_ = gnorm;
    last_relative_ = gnorm / g0;
    if (it >= data.iterations && last_relative_ > tolerance_) report.warnings |= warning_not_converged;
    report.iterations = it;
    report.primal_residual = gnorm;
    report.constraint_residual = last_relative_;
  }
}

void QuasiNewtonSolver::residuals(const Model& model, const State& state, const StepData& data, StepReport& report) {
  (void)model;
  (void)data;
  (void)state;
  report.primal_residual = last_gradient_;
  report.constraint_residual = last_relative_;
}

}  // namespace taut
