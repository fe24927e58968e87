#pragma once
// PBD (Mueller et al. 2007) and XPBD (Macklin et al. 2016) over the model's constraint
// batches. The scheme (how constraints are visited) is separate from the kernels in
// src/elements/ (what one projection does).
#include <taut/model.hpp>
#include <taut/solver.hpp>
#include <taut/state.hpp>

namespace taut {

enum class PositionBasedKind { pbd, xpbd };
enum class IterationScheme { gauss_seidel, jacobi };

IterationScheme parse_scheme(const std::string& name);

class PositionBasedSolver final : public Solver {
 public:
  PositionBasedSolver(PositionBasedKind kind, const SolverDesc& desc, const Model& model);
  std::string name() const override;
  std::string residual_name() const override;
  StepReport step(const Model& model, State& state, const StepOptions& options) override;

  /// One iteration of the configured scheme over every constraint, after a step has set up the
  /// substep (used by benchmarks to time iterations alone).
  void iterate(const Model& model, std::vector<Vec3>& x, Real h);

  /// Multipliers of the last substep (XPBD), for tests: lambda = -alpha~^-1 C at convergence.
  const std::vector<Real>& distance_lambda() const { return lambda_distance_; }

 private:
  void predict(const Model& model, State& state, Real h);
  void iterate_gauss_seidel(const Model& model, std::vector<Vec3>& x, Real h);
  void iterate_jacobi(const Model& model, std::vector<Vec3>& x, Real h);
  void project_contacts(const Model& model, std::vector<Vec3>& x);
  void restore_primal(const Model& model, std::vector<Vec3>& x);
  void residuals(const Model& model, const std::vector<Vec3>& x, Real h, StepReport& report);
  void update_pbd_stiffness(const Model& model, int iterations);

  PositionBasedKind kind_;
  IterationScheme scheme_;
  Real relaxation_;
  bool primal_correction_;
  // Scratch, sized once.
  std::vector<Vec3> x_start_, y_, contact_dx_, jacobi_dx_;
  std::vector<Real> lambda_distance_, lambda_bending_;
  std::vector<Vec3> lambda_pin_;
  std::vector<Real> jacobi_scale_distance_, jacobi_scale_bending_, jacobi_scale_pin_;
  std::vector<Real> pbd_k_distance_, pbd_k_bending_;  // iteration-corrected factors
  int pbd_k_iterations_ = -1;
};

}  // namespace taut
