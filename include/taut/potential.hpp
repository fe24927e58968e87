#pragma once
// The implicit-Euler incremental potential of one step (METHODS.md section 1):
//   y = x_n + h v_n' + h^2 g  (v_n' = exp(-c h) v_n, the damped velocity),
//   G(x) = 1/(2 h^2) |x - y|_M^2 + E(x)
// over the free particles, with E the sum of every compliant element's energy (springs,
// bending, compliant pins, tetrahedra, volume). Hard constraints (compliance 0) are not in E:
// they are the constraints C(x) = 0 of newton's SQP (src/solvers/hard_constraints.hpp). The Newton solver minimises it; `taut compare`
// and the tests measure every solver's step against it.
#include <taut/model.hpp>
#include <taut/state.hpp>

#include <Eigen/Sparse>

namespace taut {

class IncrementalPotential {
 public:
  explicit IncrementalPotential(const Model& model);

  /// Sets x_n, v_n and h of the step: computes y.
  void set_step(const State& start, Real h);
  const std::vector<Vec3>& inertial_target() const { return y_; }
  Real step_size() const { return h_; }

  /// G(x).
  Real value(const std::vector<Vec3>& x) const;
  /// G(x) and grad G over the free DOFs (3 per particle with inverse mass > 0, in order).
  Real gradient(const std::vector<Vec3>& x, Eigen::VectorXd& g) const;
  /// G, grad G and the Hessian with every element's block projected to PSD (tetrahedra by
  /// eigenvalue clamping, springs analytically, bending and volume by their Gauss-Newton terms).
  Real hessian(const std::vector<Vec3>& x, Eigen::VectorXd& g, std::vector<Eigen::Triplet<Real>>& triplets) const;
  /// |grad G(x)|.
  Real gradient_norm(const std::vector<Vec3>& x) const;

  Eigen::Index dofs() const { return dofs_; }
  /// First DOF of a particle, -1 if pinned.
  Index dof(Index particle) const { return dof_[particle]; }
  /// Whether every element is an energy (no hard constraint, no collider): G is then the whole
  /// problem. Otherwise `reason` says what is not.
  bool is_energy(std::string& reason) const;

 private:
  Real assemble(const std::vector<Vec3>& x, Eigen::VectorXd* g, std::vector<Eigen::Triplet<Real>>* triplets) const;

  const Model& model_;
  std::vector<Index> dof_;
  Eigen::Index dofs_ = 0;
  std::vector<Vec3> y_;
  Real h_ = 0;
};

}  // namespace taut
