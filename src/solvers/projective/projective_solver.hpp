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
// dihedral bending, StVK and neo-Hookean tetrahedra, volume constraints, hard constraints.
//
// Colliders: the IPC barrier and lagged friction (src/collision/barrier.hpp) enter the global
// step as forces at the current iterate, x_new = S^-1 (rhs(x) - grad B(x)), so that
// d = x_new - x = -S^-1 grad G(x) with G the whole potential, a descent direction (S is SPD); the
// step along d starts at the largest that crosses no contact (IncrementalPotential::max_step)
// and backtracks on G (Armijo). The prefactored S is kept: Bouaziz et al. 2014's collision
// constraints would change S whenever the active set changes (a refactorisation) and, being
// projections, would not keep the iterates from crossing between projections.
// Contact between bodies (scene `contact`) enters the same way: each particle's pairs'
// (vertex-triangle, edge-edge) barrier and friction forces at x join the right-hand side
// (IncrementalPotential::surface_vertex_terms), max_step bounds the step by their time of impact
// and the zones, and a step cut short by a zone re-detects the pairs (as Newton's).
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
  Real contact_reach(const Model& model) const override { return IncrementalPotential::contact_reach(model); }
  bool takes_body_contact() const override { return true; }
  using Solver::residuals;

  /// Test and measurement hook: called with (iteration, x) after every iteration (0: the start).
  void set_observer(std::function<void(int, const std::vector<Vec3>&)> observer) { observer_ = std::move(observer); }
  void set_initial_guess(InitialGuess guess) { guess_ = guess; }
  /// The model's potential G, set to the last substep.
  const IncrementalPotential& potential() const { return potential_; }

 private:
  void iterate(const Model& model, std::vector<Vec3>& x, int threads);
  // The contact iteration's step from x to the global step's solution, bounded and backtracked.
  void contact_step(std::vector<Vec3>& x);

  IncrementalPotential potential_;
  std::optional<ProjectiveSystem> system_;  // built in prepare
  InitialGuess guess_ = InitialGuess::lower_potential;
  std::function<void(int, const std::vector<Vec3>&)> observer_;
  // Scratch, sized once.
  std::vector<Vec3> x_start_;
  std::vector<Vec3> local_;  // the local step's w A^T p per element particle (prepare sizes it)
  Eigen::MatrixX3d rhs0_, rhs_, solution_;          // (n_free x 3)
  Eigen::VectorXd g_, d_;
  std::vector<Vec3> trial_;
};

}  // namespace taut
