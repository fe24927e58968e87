#pragma once
// The hard (compliance 0) constraints of a model as one vector equation C(x) = 0 over the free
// DOFs (METHODS.md section 2), for the solvers that treat them exactly: newton's SQP
// (src/solvers/newton) and fast projection (src/solvers/fast_projection). Rows:
//   distance  C = |x_a - x_b| - l0                      scale l0 (m)
//   bending   C = wrap(theta - theta0)                  scale 1 (rad)
//   volume    C = det F - 1                             scale 1
// A row none of whose particles is free (all pinned) is left out: it cannot move.
#include <taut/model.hpp>
#include <taut/potential.hpp>

#include <Eigen/Sparse>

#include <array>
#include <vector>

namespace taut {

class HardConstraints {
 public:
  struct Row {
    ElementKind kind;               // a hard equality of the element table
    std::uint32_t batch;            // its batch
    Index element;                  // index into its batch
    int arity;                      // 2 or 4 particles
    std::array<Index, 4> particle;  // global indices
    Real scale;                     // C / scale is a strain (distance) or C itself
  };

  /// DOFs as the potential numbers them (IncrementalPotential::dof: -1 for pinned particles).
  HardConstraints(const Model& model, const IncrementalPotential& potential);

  Eigen::Index size() const { return Eigen::Index(rows_.size()); }
  bool empty() const { return rows_.empty(); }
  const Row& row(Eigen::Index j) const { return rows_[std::size_t(j)]; }
  /// Gradient of row j at particle slot k from the last evaluate(..., true).
  const Vec3& gradient(Eigen::Index j, int k) const { return grad_[std::size_t(j)][k]; }

  /// C(x) into c (size()); with `gradients`, also every row's gradient (kept for the calls below).
  void evaluate(const std::vector<Vec3>& x, Eigen::VectorXd& c, bool gradients);
  /// max_j |c_j| / scale_j (strain for distance rows).
  Real max_scaled(const Eigen::VectorXd& c) const;
  /// out += J^T v (v: size(), out: DOFs), with J from the last evaluate.
  void add_jacobian_transpose(const Eigen::VectorXd& v, Eigen::VectorXd& out) const;
  /// out = J v (v: DOFs, out: size()).
  void jacobian_times(const Eigen::VectorXd& v, Eigen::VectorXd& out) const;
  /// Appends J at (row_offset + j, dof) and J^T at (dof, row_offset + j), every entry (zeros
  /// included) so that the pattern stays fixed.
  void add_jacobian_triplets(Eigen::Index row_offset, std::vector<Eigen::Triplet<Real>>& t) const;
  /// Appends the constraint curvature sum_j lambda_j grad^2 C_j over the DOFs, each row's block
  /// projected to PSD: distance lambda (I - n n^T)/|d| (x) [[1,-1],[-1,1]] kept only for
  /// lambda >= 0 (tension); volume -lambda [F (b_a x b_b)]_x projected by eigenvalue clamping;
  /// bending dropped (Gauss-Newton: no closed-form Hessian of the dihedral angle here).
  /// Every entry is appended (zeros included): the pattern does not depend on lambda.
  void add_curvature(const std::vector<Vec3>& x, const Eigen::VectorXd& lambda,
                     std::vector<Eigen::Triplet<Real>>& t) const;
  /// Row j's diagonal of J M^-1 J^T (pinned particles have inverse mass 0).
  Real schur_diagonal(Eigen::Index j) const;

  /// Whether the model has any hard constraint at all (including rows between pinned particles).
  static bool any(const Model& model);

 private:
  template <class F>
  void with_row(std::size_t j, const std::vector<Vec3>& x, F&& f) const;

  const Model* model_;  // the model it was built for (the solver rebuilds it in prepare)
  std::vector<Index> dof_;  // (particles) first DOF, -1 pinned
  std::vector<Row> rows_;
  std::vector<std::array<Vec3, 4>> grad_;  // (rows) per-particle gradients; pinned slots too
};

}  // namespace taut
