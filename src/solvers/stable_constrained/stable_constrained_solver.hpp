#pragma once
// Stable constrained dynamics (Tournier, Nesme, Gilles, Faure 2015): the implicit-Euler step
// with compliant constraints C (compliance alpha, 0 = hard) kept as multipliers lambda,
//   r_x = M/h^2 (x - y) + grad E_rest(x) - J^T lambda = 0,    r_l = C(x) + alpha lambda = 0,
// solved by Newton in (x, lambda) keeping the geometric stiffness -sum_j lambda_j d2C_j (exact,
// the paper's point: without it stiff constraints go unstable at large steps). Each iteration
// solves the symmetric indefinite KKT system (sparse LU)
//   [ M/h^2 + K_E - sum_j lambda_j d2C_j   J^T    ] [ dx ]   [ -r_x ]
//   [ J                                   -alpha ] [ -dl ] = [ -r_l ]
// and backtracks on the merit |r_x|^2 + s^2 |r_l|^2 (s = mean mass / h^2, so both are forces).
// Constraints with multipliers: springs (distance) and volume (det F - 1), compliant or hard,
// and compliant pins. Tetrahedra (exact Hessian) and compliant bending (Gauss-Newton Hessian)
// enter E_rest as energies, through IncrementalPotential::element_terms. Contacts (colliders
// and bodies) enter E_rest as the potential's IPC barrier with lagged friction (contact_terms),
// and every line search starts at the largest step that crosses no contact (max_step), as in
// newton's SQP. For all-compliant scenes, eliminating lambda = -C/alpha gives Newton on G: the
// same minimiser. Hard bending is refused (InputError naming solver.name). Stops when the
// merit's root is <= tolerance times its value at the start, or after `iterations`.
#include <taut/model.hpp>
#include <taut/potential.hpp>
#include <taut/solver.hpp>
#include <taut/state.hpp>

#include "solvers/triplet_assembly.hpp"

#include <Eigen/Sparse>
#include <Eigen/SparseLU>

#include <functional>

namespace taut {

class StableConstrainedSolver final : public Solver {
 public:
  StableConstrainedSolver(const SolverDesc& desc, const Model& model);
  std::string name() const override { return "stable-constrained"; }
  std::string residual_name() const override { return "kkt_residual"; }
  void prepare(const Model& model) override;
  void solve(const Model& model, const StepData& data, State& state, StepReport& report) override;
  void residuals(const Model& model, const State& state, const StepData& data, StepReport& report) override;
  using Solver::residuals;
  Real contact_reach(const Model& model) const override { return IncrementalPotential::contact_reach(model); }
  bool takes_body_contact() const override { return true; }

  /// Multiplier rows: one per spring, one per volume constraint, three per compliant pin.
  Eigen::Index rows() const { return rows_; }
  Eigen::Index dofs() const { return potential_.dofs(); }
  /// For step h from `start` (sets y): the residual r = (r_x, r_l) at (x, lambda) and, when
  /// `kkt` is given, the KKT matrix above (the Jacobian of r in (x, -lambda), except that the
  /// contact pairs' blocks are their PSD projections; hard rows get no regularisation here).
  /// Returns |r_x|^2 + s^2 |r_l|^2.
  void set_step(const State& start, Real h);
  Real residual(const std::vector<Vec3>& x, const Eigen::VectorXd& lambda, Eigen::VectorXd& r,
                Eigen::SparseMatrix<Real>* kkt = nullptr, Real hard_regularisation = 0);
  /// |C| over the hard rows (compliance 0) at x: the constraint violation.
  Real hard_violation(const std::vector<Vec3>& x) const;
  /// Test and measurement hook: called with (iteration, x) after every iteration (0: the start).
  void set_observer(std::function<void(int, const std::vector<Vec3>&)> observer) { observer_ = std::move(observer); }
  int last_iterations() const { return last_iterations_; }

 private:
  Real merit(const Eigen::VectorXd& r) const;

  const Model* model_ = nullptr;  // the model of the last prepare/solve (for residual())
  Real tolerance_;
  IncrementalPotential potential_;
  std::vector<ElementRef> energies_;  // tetrahedra and bending
  Eigen::Index rows_ = 0;  // the KKT system's constraint rows (kkt_row elements' multipliers)
  Eigen::VectorXd alpha_;  // compliance per row
  Real h_ = 0, scale_ = 1;
  std::function<void(int, const std::vector<Vec3>&)> observer_;
  // Scratch, sized once.
  std::vector<Vec3> trial_;
  Eigen::VectorXd lambda_, lambda_trial_, r_, r_trial_, rhs_, sol_, dx_;
  std::vector<Eigen::Triplet<Real>> triplets_;
  Eigen::SparseMatrix<Real> kkt_;
  TripletAssembly assembly_;  // kkt_ refilled in one pass while its triplets repeat
  Eigen::SparseLU<Eigen::SparseMatrix<Real>> lu_;
  bool pattern_analyzed_ = false;
  std::uint64_t analyzed_revision_ = 0;  // the potential's pattern_revision at the analysis
  int last_iterations_ = 0;
  Real last_primal_ = 0, last_constraint_ = 0;
};

}  // namespace taut
