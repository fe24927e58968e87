#pragma once
// The projective-dynamics system matrix (Bouaziz et al. 2014, eq. 13; Liu et al. 2013, eq. 11)
//   S = M/h^2 + sum_i w_i A_i^T A_i
// over the free particles (inverse mass > 0). The x, y and z coordinates decouple and share one
// scalar n_free x n_free matrix; pinned particles are eliminated (their couplings belong on the
// right-hand side, see couple_pinned()). Element terms (A_i the element's linear operator; each
// element type's projective_system in src/elements/element_types.hpp):
//   spring (a, b), k = 1/alpha:   A x = x_a - x_b           -> k [[1, -1], [-1, 1]]
//   compliant pin, k = 1/alpha:   A x = x_i                 -> k
//   isometric bending, 1/alpha:   A x = sum_i K_i x_i, p = 0 -> k (K_i K_j)_(i,j)  (exact: quadratic)
//   tetrahedron, weight w:        A x = F = sum_k x_k b_k^T -> w (b_k . b_l)_(k,l)
//   membrane, weight w:           as a tetrahedron over the triangle (only as a preconditioner)
//   volume constraint, 1/alpha:   as a tetrahedron (only as a preconditioner, `volume`)
// Projective dynamics uses it as its global step, quasi-Newton as its initial Hessian.
// The matrix is ordered once (AMD) and factored with a sparse Cholesky whenever h changes; the
// permutation is applied by hand so that solve() allocates nothing.
#include <taut/model.hpp>
#include <taut/potential.hpp>

#include "elements/projective_weights.hpp"

#include <Eigen/Sparse>

namespace taut {

/// Where a substep's iterations start: x_n, y, or whichever of the two has the lower G.
enum class InitialGuess { previous_position, inertial_target, lower_potential };

class ProjectiveSystem {
 public:
  ProjectiveSystem(const Model& model, ProjectiveWeights weights);

  /// Factors S = M/h^2 + L for step size h (a no-op when h is unchanged). Throws
  /// SimulationError if the factorisation fails (S is SPD whenever every free mass is > 0).
  void factor(Real h);
  /// X = S^-1 B for an (n_free x 3) right-hand side; X and B may not alias. No allocation.
  void solve(const Eigen::MatrixX3d& B, Eigen::MatrixX3d& X);

  /// Free index of a particle (its row in S), -1 if pinned.
  Index free_index(Index particle) const { return free_[particle]; }
  Index free_count() const { return free_count_; }
  /// B -= (sum_i w_i A_i^T A_i)_(free, pinned) x_pinned: the pinned particles' share of the
  /// global step, constant within a step since pinned particles do not move.
  void couple_pinned(const Model& model, const std::vector<Vec3>& x, Eigen::MatrixX3d& B) const;

 private:
  const Model* model_;  // the model it was built for (the solver rebuilds it in prepare)
  ProjectiveWeights weights_;
  std::vector<Index> free_;
  Index free_count_ = 0;
  std::vector<Eigen::Triplet<Real>> laplacian_;  // L in permuted free indices
  std::vector<Index> perm_;                      // row of free index i in the permuted S
  Eigen::SparseMatrix<Real> S_;
  Eigen::SimplicialLLT<Eigen::SparseMatrix<Real>, Eigen::Lower, Eigen::NaturalOrdering<int>> llt_;
  Eigen::MatrixX3d permuted_;  // scratch (n_free x 3)
  Real h_ = 0;
};

}  // namespace taut
