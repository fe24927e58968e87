#pragma once
// Newton's method on the incremental potential (METHODS.md sections 1 and 6): the ground truth
// every other solver is measured against.
//   G(x) = 1/(2 h^2) |x - y|_M^2 + E(x),  x_(n+1) = argmin G
// Each iteration: assemble grad G and the sparse Hessian M/h^2 + sum of element Hessians (each
// projected to PSD: tetrahedra by eigenvalue clamping, springs analytically; bending by its
// Gauss-Newton term), solve with a sparse LDL^T, backtrack on G (Armijo). Stops when
// |grad G| <= tolerance * |grad G(x_n)| (the start: x_n, not y) or after max_iterations.
#include <taut/model.hpp>
#include <taut/potential.hpp>
#include <taut/solver.hpp>
#include <taut/state.hpp>

#include <Eigen/Sparse>

namespace taut {

class NewtonSolver final : public Solver {
 public:
  NewtonSolver(const SolverDesc& desc, const Model& model);
  std::string name() const override { return "newton"; }
  std::string residual_name() const override { return "grad_G"; }
  StepReport step(const Model& model, State& state, const StepOptions& options) override;
  void residuals(const Model& model, const State& state, StepReport& report) override;
  int last_newton_iterations() const { return last_iterations_; }

 private:
  Real tolerance_;
  int max_iterations_;
  IncrementalPotential potential_;
  std::vector<Vec3> x_start_, trial_;
  std::vector<Eigen::Triplet<Real>> triplets_;
  Eigen::SparseMatrix<Real> H_;
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<Real>> ldlt_;
  bool pattern_analyzed_ = false;
  Eigen::VectorXd g_, d_;
  int last_iterations_ = 0;
  Real last_gradient_ = 0;
};

}  // namespace taut
