#pragma once
// Newton's method on the incremental potential (METHODS.md sections 1 and 6): the ground truth
// every other solver is measured against.
//   G(x) = 1/(2 h^2) |x - y|_M^2 + E(x),  x_(n+1) = argmin G  [s.t. C(x) = 0]
// Each iteration: assemble grad G and the sparse Hessian M/h^2 + sum of element Hessians (each
// projected to PSD: tetrahedra by eigenvalue clamping, springs analytically; bending by its
// Gauss-Newton term), solve with a sparse LDL^T, backtrack on G (Armijo). Stops when
// |grad G| <= tolerance * |grad G(x_n)| (the start: x_n, not y) or after max_iterations.
//
// With hard constraints (compliance 0) the step is the equality-constrained problem
// min G s.t. C(x) = 0, solved by SQP (Nocedal & Wright 2006, ch. 18): each iteration solves the
// KKT system of the Lagrangian L = G + lambda^T C,
//   [H   J^T] [dx]       [grad G + J^T lambda]
//   [J  -D  ] [dl]  = -  [C                  ],   lambda += dl,
// H = PSD-projected Hessian of G + the constraint curvature sum lambda_j grad^2 C_j, each row's
// term projected to PSD (HardConstraints::add_curvature), D a small diagonal regularisation
// that makes the matrix quasi-definite (Vanderbei 1995), so that SimplicialLDLT factors it in
// any ordering; iterative refinement against D = 0 removes its effect on the step, and the
// fixed point (dl = 0) is C = 0 regardless. Line search on the l1 merit G + mu |C|_1 with a
// second-order correction against the Maratos effect (N&W sec. 15.4-15.6, 18.3). Stops when
// |grad_x L| <= tolerance |grad G(x_n)| and max |C_j| / scale_j <= tolerance (scale: rest
// length for distance rows, 1 otherwise). Colliders enter G as the IPC barrier with lagged
// friction (src/collision/barrier.hpp); every line search starts at the largest step that
// crosses no contact (IncrementalPotential::max_step), so every iterate keeps d > 0.
//
// Static (solver.static): each substep minimises Pi(x) = E(x) - f.(x - x_n), f = M a (no inertia
// term, IncrementalPotential::set_static), to |grad Pi| <= tolerance * |load|, |load| the
// largest of |f|, the unbalanced force at x_n and the one the pins' move makes. Load stepping:
// the homotopy Pi_l(x) = E(x; pins at x_kin(l)) - (f + (1 - l) r0).(x - x_n), r0 = grad Pi(x_n)
// with the pins where they were, which x_n solves at l = 0 and is the substep's problem at
// l = 1 (for an x_n in equilibrium it is the linear interpolation of the loads and the pins'
// positions); an increment of l that does not converge within `iterations` (or whose line
// search stalls) is halved, from the last converged state, down to 2^-max_load_halvings of the
// load; one that converged in half the iterations or less is followed by one twice as long.
#include <taut/model.hpp>
#include <taut/potential.hpp>
#include <taut/solver.hpp>
#include <taut/state.hpp>

#include "solvers/hard_constraints.hpp"
#include "solvers/triplet_assembly.hpp"

#include <Eigen/Sparse>

namespace taut {

class NewtonSolver final : public Solver {
 public:
  NewtonSolver(const SolverDesc& desc, const Model& model);
  /// Halvings of a static load increment before a step gives up: the smallest increment is 1/4096.
  static constexpr int max_load_halvings = 12;
  std::string name() const override { return "newton"; }
  bool solves_statics() const override { return static_; }
  std::string residual_name() const override { return constraints_.empty() ? "grad_G" : "grad_L"; }
  void prepare(const Model& model) override;
  void solve(const Model& model, const StepData& data, State& state, StepReport& report) override;
  void residuals(const Model& model, const State& state, const StepData& data, StepReport& report) override;
  Real contact_reach(const Model& model) const override { return IncrementalPotential::contact_reach(model); }
  /// Contact between bodies enters G as its barrier (IncrementalPotential::surface_contacts).
  bool takes_body_contact() const override { return true; }
  using Solver::residuals;
  int last_newton_iterations() const { return last_iterations_; }
  /// Multipliers of the hard constraints after the last substep (N for distance rows).
  const Eigen::VectorXd& multipliers() const { return lambda_; }
  const HardConstraints& constraints() const { return constraints_; }

 private:
  // How a Newton solve ended: |grad| at the target, at its round-off floor (the Newton step no
  // longer changes x, or G no longer resolves the decrease and the full step does not shrink the
  // gradient), a line search that found no decrease, or the iteration limit.
  enum class Stop { converged, floor, stalled, iterations };
  struct Outcome {
    int iterations = 0;
    Stop stop = Stop::iterations;
  };
  // Unconstrained Newton to |grad| <= tolerance * scale (scale < 0: |grad| at the start).
  Outcome minimise(std::vector<Vec3>& x, Real scale, int max_iterations);
  void solve_static(const Model& model, const StepData& data, std::vector<Vec3>& x, StepReport& report);
  int minimise_constrained(std::vector<Vec3>& x);  // SQP
  void solve_kkt(const Eigen::VectorXd& rhs, Eigen::VectorXd& sol);
  void trial_point(const std::vector<Vec3>& x, Real step, std::vector<Vec3>& out) const;

  Real tolerance_;
  int max_iterations_;
  bool static_;
  IncrementalPotential potential_;
  HardConstraints constraints_;
  std::vector<Vec3> trial_, soc_;
  std::vector<Eigen::Triplet<Real>> triplets_;
  Eigen::SparseMatrix<Real> H_;
  TripletAssembly assembly_;  // H_ refilled in one pass while its triplets repeat
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<Real>> ldlt_;
  bool pattern_analyzed_ = false;
  std::uint64_t analyzed_revision_ = 0;  // the potential's pattern_revision when it was analysed
  void analyze_pattern();
  Eigen::VectorXd g_, d_, g_trial_;
  // Static: the unbalanced force at x_n (pins at the start), the load offset b = -(1 - l) r0, the last
  // converged state and the kinematic particles' end targets.
  Eigen::VectorXd r0_, offset_;
  std::vector<Vec3> converged_, kinematic_end_;
  // SQP scratch: n DOFs + m constraint rows.
  Eigen::VectorXd lambda_, c_, c_trial_, grad_l_, rhs_, sol_, residual_, correction_, regularisation_;
  int last_iterations_ = 0;
  Real last_gradient_ = 0, last_violation_ = 0, start_gradient_ = 1;
};

}  // namespace taut
