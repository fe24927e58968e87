#include "solvers/newton/newton_solver.hpp"

#include <taut/error.hpp>

#include <cmath>

namespace taut {

NewtonSolver::NewtonSolver(const SolverDesc& desc, const Model& model)
    : tolerance_(desc.tolerance), max_iterations_(desc.iterations), potential_(model) {
  // Newton minimises an energy: every constraint must be compliant (hard ones need the KKT
  // system) and contacts are not energies.
  std::string reason;
  if (!potential_.is_energy(reason)) throw InputError("solver.name", "newton needs a scene that is all energy; this one has " + reason);
  x_start_.resize(model.particle_count());
  trial_.resize(model.particle_count());
  g_.resize(potential_.dofs());
  d_.resize(potential_.dofs());
  H_.resize(potential_.dofs(), potential_.dofs());
}

StepReport NewtonSolver::step(const Model& model, State& state, const StepOptions& options) {
  const int substeps = std::max(1, options.substeps);
  const Real h = options.dt / substeps;
  auto& x = state.position;
  auto& v = state.velocity;
  StepReport report;
  for (int s = 0; s < substeps; ++s) {
    // Start from x_n, not y: for large steps y is far outside the elastic basin, and
    // |grad G(x_n)| (the net force at the start) sets the tolerance's scale.
    potential_.set_step(state, h);
    for (std::size_t i = 0; i < x.size(); ++i) x_start_[i] = x[i];
    Real G = potential_.hessian(x, g_, triplets_);
    const Real g0 = std::max(g_.norm(), Real(1e-300));
    int it = 0;
    for (; it < max_iterations_ && g_.norm() > tolerance_ * g0; ++it) {
      H_.setFromTriplets(triplets_.begin(), triplets_.end());
      if (!pattern_analyzed_) {
        ldlt_.analyzePattern(H_);
        pattern_analyzed_ = true;
      }
      ldlt_.factorize(H_);
      if (ldlt_.info() == Eigen::Success) d_ = ldlt_.solve(-g_);
      if (ldlt_.info() != Eigen::Success || !d_.allFinite()) d_ = -g_;  // PSD + M/h^2 makes this rare
      // Backtracking line search on G (Armijo, c = 1e-4).
      const Real slope = g_.dot(d_);
      Real step = 1;
      bool decreased = false;
      for (int ls = 0; ls < 40; ++ls, step *= Real(0.5)) {
        for (std::size_t i = 0; i < x.size(); ++i) {
          const Index k = potential_.dof(Index(i));
          trial_[i] = k < 0 ? x[i] : Vec3(x[i] + step * d_.segment<3>(k));
        }
        if (potential_.value(trial_) <= G + Real(1e-4) * step * slope) {
          decreased = true;
          break;
        }
      }
      // No decrease even at tiny steps: G is at its round-off floor; further iterations would
      // only repeat the factorisation and the line search.
      if (!decreased) break;
      x.swap(trial_);
      G = potential_.hessian(x, g_, triplets_);
    }
    last_iterations_ = it;
    last_gradient_ = g_.norm();
    for (std::size_t i = 0; i < x.size(); ++i) {
      v[i] = potential_.dof(Index(i)) < 0 ? Vec3::Zero() : Vec3((x[i] - x_start_[i]) / h);
    }
    state.time += h;
    report.iterations = it;
    report.primal_residual = g_.norm();
    report.constraint_residual = g_.norm() / g0;
  }
  (void)model;
  return report;
}

void NewtonSolver::residuals(const Model& model, const State& state, StepReport& report) {
  (void)model;
  (void)state;
  report.primal_residual = last_gradient_;
}

}  // namespace taut
