#pragma once
// Quasi-Newton on the incremental potential (Liu, Bouaziz, Kavan 2017): L-BFGS on the true
//   G(x) = 1/(2 h^2) |x - y|_M^2 + E(x)
// (any energy of IncrementalPotential: springs, dihedral bending, compliant pins, StVK,
// neo-Hookean and corotated tetrahedra, volume constraints), with the projective-dynamics matrix
//   S = M/h^2 + sum_i w_i A_i^T A_i
// (prefactored once, projective_system.hpp) as the initial inverse Hessian H0 = S^-1 of the
// two-loop recursion (Nocedal & Wright, algorithm 7.4), and a backtracking Armijo line search on
// G. Weights: springs and pins k = 1/alpha, tetrahedra (2 mu + lambda) V, volume constraints
// 1/alpha; bending is left out of S (L-BFGS learns it from gradients). With an empty history
// the step is PD's x <- x - S^-1 grad G. Each substep starts from whichever of x_n and y has
// the lower G, and stops when |grad G| <= tolerance |grad G(x_n)| or after `iterations`
// updates. Hard constraints are refused (InputError naming solver.name). Colliders and contact
// between bodies (scene `contact`) are in G as IPC's barrier and lagged friction
// (IncrementalPotential): the line search starts at max_step, which crosses no contact, and a
// step cut short by a surface particle's zone re-detects the pairs between bodies, as Newton's.
#include <taut/model.hpp>
#include <taut/potential.hpp>
#include <taut/solver.hpp>
#include <taut/state.hpp>

#include "solvers/projective/projective_system.hpp"

#include <functional>
#include <optional>

namespace taut {

class QuasiNewtonSolver final : public Solver {
 public:
  /// `history`: L-BFGS pairs kept (m).
  QuasiNewtonSolver(const SolverDesc& desc, const Model& model, int history = 7,
                    ProjectiveWeights weights = ProjectiveWeights{2, 1, true});
  std::string name() const override { return "quasi-newton"; }
  std::string residual_name() const override { return "grad_G"; }
  void prepare(const Model& model) override;
  void solve(const Model& model, const StepData& data, State& state, StepReport& report) override;
  void residuals(const Model& model, const State& state, const StepData& data, StepReport& report) override;
  Real contact_reach(const Model& model) const override { return IncrementalPotential::contact_reach(model); }
  bool takes_body_contact() const override { return true; }
  using Solver::residuals;

  /// Test and measurement hook: called with (iteration, x) after every iteration (0: the start).
  void set_observer(std::function<void(int, const std::vector<Vec3>&)> observer) { observer_ = std::move(observer); }
  void set_initial_guess(InitialGuess guess) { guess_ = guess; }
  /// Iterations and gradient evaluations of the last substep.
  int last_iterations() const { return last_iterations_; }
  int last_evaluations() const { return last_evaluations_; }

 private:
  void apply_initial_inverse(const Eigen::VectorXd& q, Eigen::VectorXd& r);

  Real tolerance_;
  int history_;
  ProjectiveWeights weights_;
  IncrementalPotential potential_;
  std::optional<ProjectiveSystem> system_;  // built in prepare
  InitialGuess guess_ = InitialGuess::lower_potential;
  std::function<void(int, const std::vector<Vec3>&)> observer_;
  // Scratch, sized once.
  std::vector<Vec3> trial_;
  Eigen::VectorXd g_, g_trial_, d_, q_;
  Eigen::MatrixXd s_, y_;  // (dofs x history): the ring buffer of pairs s = dx, y = dg
  Eigen::VectorXd rho_, alpha_;
  Eigen::MatrixX3d rhs_, solution_;  // (n_free x 3)
  int last_iterations_ = 0, last_evaluations_ = 0;
  Real last_gradient_ = 0, last_relative_ = 0;
};

}  // namespace taut
