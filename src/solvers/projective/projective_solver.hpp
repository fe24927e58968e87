#pragma once
// Projective dynamics (Liu et al. 2013 for springs; Bouaziz et al. 2014): block-coordinate
// descent on
//   G_PD(x, p) = 1/(2 h^2) |x - y|_M^2 + sum_i w_i/2 |A_i x - p_i|^2,   p_i in C_i,
// alternating a local step (p_i = projection of A_i x onto C_i, per element) and a global step
// (S x = M y/h^2 + sum_i w_i A_i^T p_i, S prefactored: projective_system.hpp). At the
// projections G_PD equals G, so G decreases monotonically and the fixed point is argmin G; one
// iteration is x <- x - S^-1 grad G(x). Element terms, each exactly the model's energy:
//   spring, k = 1/alpha:   k/2 |(x_a - x_b) - p|^2,  p = l0 (x_a - x_b)/|x_a - x_b|
//   compliant pin:         k/2 |x - target|^2 (linear: no projection)
//   corotated tetrahedron: mu V |F - R|^2,  R = rotation_of(F) (ARAP, w = 2 mu V), plus, when
//     lambda > 0, (3 lambda V)/2 |F - P|^2 with P = U diag(s + c) V^T = F + c R, c = (3 - sum s)/3
//     (F = U diag(s) V^T with rotations U, V and signed singular values s, sum s = tr(R^T F)):
//     the nearest matrix whose signed singular values sum to 3, and 3 lambda V/2 |F - P|^2 =
//     lambda V/2 tr(R^T F - I)^2, corotated's volume term.
// Each substep starts from whichever of x_n and y has the lower G (docs/solvers.md, "Start
// point"). Not of projective form, refused at construction (InputError naming solver.name):
// dihedral bending, StVK and neo-Hookean tetrahedra, volume constraints, hard constraints,
// colliders.
#include <taut/model.hpp>
#include <taut/potential.hpp>
#include <taut/solver.hpp>
#include <taut/state.hpp>

#include "solvers/projective/projective_system.hpp"

#include <functional>
#include <optional>

namespace taut {

class ProjectiveSolver final : public Solver {
 public:
  ProjectiveSolver(const SolverDesc& desc, const Model& model);
  std::string name() const override { return "projective"; }
  std::string residual_name() const override { return "grad_G"; }
  void prepare(const Model& model) override;
  void solve(const Model& model, const StepData& data, State& state, StepReport& report) override;
  /// |grad G| at the state (G_PD = G at the projections) and, as constraint residual, relative to
  /// |grad G(x_n)| of the last substep.
  void residuals(const Model& model, const State& state, const StepData& data, StepReport& report) override;
  using Solver::residuals;

  /// Test and measurement hook: called with (iteration, x) after every iteration (0: the start).
  void set_observer(std::function<void(int, const std::vector<Vec3>&)> observer) { observer_ = std::move(observer); }
  void set_initial_guess(InitialGuess guess) { guess_ = guess; }
  /// The model's potential G, set to the last substep.
  const IncrementalPotential& potential() const { return potential_; }

 private:
  void iterate(const Model& model, std::vector<Vec3>& x, int threads);

  IncrementalPotential potential_;
  std::optional<ProjectiveSystem> system_;  // built in prepare
  InitialGuess guess_ = InitialGuess::lower_potential;
  std::function<void(int, const std::vector<Vec3>&)> observer_;
  // Scratch, sized once.
  std::vector<Vec3> x_start_;
  std::vector<std::vector<Mat3>> tet_projection_;  // per batch, w_dev R + w_vol P per element
  Eigen::MatrixX3d rhs0_, rhs_, solution_;          // (n_free x 3)
  Eigen::VectorXd g_;
};

}  // namespace taut
