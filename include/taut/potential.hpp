#pragma once
// The implicit-Euler incremental potential of one step (METHODS.md section 1):
//   y = x_n + h v_n' + h^2 g  (v_n' = exp(-c h) v_n, the damped velocity),
//   G(x) = 1/(2 h^2) |x - y|_M^2 + E(x)
// over the free particles, with E the sum of every compliant element's energy (springs,
// bending, compliant pins, tetrahedra, volume). Hard constraints (compliance 0) are not in E:
// they are the constraints C(x) = 0 of newton's SQP (src/solvers/hard_constraints.hpp). The Newton solver minimises it; `taut compare`
// and the tests measure every solver's step against it.
#include <taut/model.hpp>
#include <taut/solver.hpp>
#include <taut/state.hpp>

#include <Eigen/Sparse>

#include <cstdint>
#include <vector>

namespace taut {

/// One element of E: its type (the index of its traits in src/elements/element_types.hpp's
/// ElementTypes, whose order this enum follows), its batch (the material's batch for
/// tetrahedra, 0 for the others) and its entry. Every
/// solver that works element by element (Newton's assembly, VBD's vertex blocks,
/// stable-constrained's KKT system) reads the elements' pieces through IncrementalPotential.
enum class ElementKind : std::uint8_t { spring, membrane, bending, isometric_bending, tet, volume, pin, tether };
inline constexpr std::size_t element_kind_count = 8;
struct ElementRef {
  ElementKind kind;
  std::uint32_t batch;
  Index index;
};

/// The prediction x_n + h v_n' + h^2 (g + f/m) of a free particle (v_n' = decay v_n, decay =
/// exp(-c h)): the one predictor of the step pipeline and of IncrementalPotential::set_step.
inline Vec3 predicted_position(const Model& model, const State& state, std::size_t i, Real h, Real decay) {
  const Vec3 damped = decay * state.velocity[i];
  Vec3 a = model.gravity;
  if (!state.controls.external_force.empty()) a += model.inverse_mass[i] * state.controls.external_force[i];
  return state.position[i] + h * damped + (h * h) * a;
}

class IncrementalPotential {
 public:
  explicit IncrementalPotential(const Model& model);

  /// Sets x_n, v_n and h of a step taken alone: computes y as the pipeline's predict does
  /// (external forces and the state's compliant pin targets included; kinematic particles stay).
  void set_step(const State& start, Real h);
  /// Sets the substep the pipeline predicted (y, pin targets, h), for `model` (the same
  /// particles and elements as the constructor's; solvers pass the model of the call).
  void set_step(const Model& model, const StepData& data);
  const std::vector<Vec3>& inertial_target() const { return y_; }
  Real step_size() const { return h_; }
  /// Compliant pin targets of the step.
  const std::vector<Vec3>& pin_target() const { return pin_target_; }

  /// G(x).
  Real value(const std::vector<Vec3>& x) const;
  /// G(x) and grad G over the free DOFs (3 per particle with inverse mass > 0, in order).
  Real gradient(const std::vector<Vec3>& x, Eigen::VectorXd& g) const;
  /// G, grad G and the Hessian with every element's block projected to PSD (tetrahedra by
  /// eigenvalue clamping, springs analytically, bending and volume by their Gauss-Newton terms).
  Real hessian(const std::vector<Vec3>& x, Eigen::VectorXd& g, std::vector<Eigen::Triplet<Real>>& triplets) const;
  /// |grad G(x)|.
  Real gradient_norm(const std::vector<Vec3>& x) const;

  /// Every element of E (compliant springs, bending, pins, membranes, tetrahedra, compliant
  /// volume), in assembly order; compliance-0 elements are constraints and are left out.
  std::vector<ElementRef> elements() const;
  /// The particles of an element (its arity, at most 4: src/elements/element_types.hpp) into p.
  int element_particles(ElementRef e, Index* p) const;
  /// E_e(x).
  Real element_energy(ElementRef e, const std::vector<Vec3>& x) const;
  /// E_e(x), its gradient per particle (grad[arity], optional) and its Hessian blocks
  /// (hess[a * arity + b] = d2E_e/dx_a dx_b, optional). `psd`: each block as Newton assembles it
  /// (tetrahedra eigenvalue-clamped, springs' compressive term dropped); otherwise exact for
  /// springs and tetrahedra. Bending and volume: always the Gauss-Newton term (PSD).
  Real element_terms(ElementRef e, const std::vector<Vec3>& x, Vec3* grad, Mat3* hess, bool psd = true) const;
  /// dE_e/dx_a and a PSD approximation of d2E_e/dx_a2 for the element's particle `local` (VBD,
  /// Chen et al. 2024, eq. 8): springs and pins exact (springs clamped as in element_terms),
  /// bending and volume Gauss-Newton, tetrahedra the exact 3 x 3 block eigenvalue-clamped.
  void vertex_terms(ElementRef e, int local, const std::vector<Vec3>& x, Vec3& grad, Mat3& hess) const;

  Eigen::Index dofs() const { return dofs_; }
  /// First DOF of a particle, -1 if pinned.
  Index dof(Index particle) const { return dof_[particle]; }
  /// Whether every element is an energy (no hard constraint, no collider): G is then the whole
  /// problem. Otherwise `reason` says what is not.
  bool is_energy(std::string& reason) const;

 private:
  Real assemble(const std::vector<Vec3>& x, Eigen::VectorXd* g, std::vector<Eigen::Triplet<Real>>* triplets) const;
  template <class F>
  void for_each_element(F&& f) const;

  const Model* model_;
  std::vector<Index> dof_;
  Eigen::Index dofs_ = 0;
  std::vector<Vec3> y_, pin_target_;
  Real h_ = 0;
};

}  // namespace taut
