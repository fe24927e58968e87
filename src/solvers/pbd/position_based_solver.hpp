#pragma once
// PBD (Mueller et al. 2007) and XPBD (Macklin et al. 2016) over the model's constraint
// batches. The scheme (how constraints are visited: order, colours, threads) lives here; what one
// projection does lives in the kernels of src/elements/.
#include <taut/model.hpp>
#include <taut/solver.hpp>
#include <taut/potential.hpp>
#include <taut/state.hpp>

#include "solvers/schedule/anderson.hpp"

#include <array>

#include <new>

namespace taut {

/// Allocator of 64-byte aligned storage (a cache line; the lane kernels' aligned row loads).
template <class T>
struct CacheAligned {
  using value_type = T;
  CacheAligned() = default;
  template <class U> CacheAligned(const CacheAligned<U>&) {}
  T* allocate(std::size_t n) { return static_cast<T*>(::operator new(n * sizeof(T), std::align_val_t(64))); }
  void deallocate(T* p, std::size_t) { ::operator delete(p, std::align_val_t(64)); }
  template <class U> bool operator==(const CacheAligned<U>&) const { return true; }
};

enum class PositionBasedKind { pbd, xpbd };
enum class IterationScheme {
  gauss_seidel,                    // serial sweep in storage (colour) order
  colored_gauss_seidel,            // the same sweep, each colour's blocks on all threads
  symmetric_gauss_seidel,          // forward then backward sweep, serial
  colored_symmetric_gauss_seidel,  // forward then backward sweep, colours in parallel
  jacobi,                          // all constraints from the same x, corrections summed
};

IterationScheme parse_scheme(const std::string& name);

class PositionBasedSolver final : public Solver {
 public:
  PositionBasedSolver(PositionBasedKind kind, const SolverDesc& desc, const Model& model);
  std::string name() const override;
  std::string residual_name() const override;
  void prepare(const Model& model) override;
  void solve(const Model& model, const StepData& data, State& state, StepReport& report) override;
  void residuals(const Model& model, const State& state, const StepData& data, StepReport& report) override;
  using Solver::residuals;
  bool takes_body_contact() const override { return true; }

  /// One iteration of the configured scheme over every constraint of the substep `data` (after
  /// a step set it up: benchmarks time iterations alone).
  void iterate(const Model& model, const StepData& data, std::vector<Vec3>& x, int threads);

  /// The same in parts: the sweeps work on the solver's copy of the positions (x, y, z and the
  /// inverse mass per particle), filled from x by load_rows and written back by store_rows.
  /// step() loads once per substep; benchmarks time iterate_rows alone.
  void load_rows(const Model& model, const std::vector<Vec3>& x);
  void iterate_rows(const Model& model, const StepData& data, int threads);
  void store_rows(std::vector<Vec3>& x) const;

  /// Multipliers of the last substep (XPBD), for tests: lambda = -alpha~^-1 C at convergence.
  const std::vector<Real>& distance_lambda() const { return lambda_[std::size_t(ElementKind::spring)][0]; }

 private:
  void start(const Model& model, const StepData& data, std::vector<Vec3>& x);
  template <bool Parallel>
  void sweep(const Model& model, const StepData& data, bool backward, bool collider_contacts = true);
  template <bool Parallel>
  void project_collider_contacts(const Model& model, const StepData& data);
  void project_surface_contacts(const Model& model, const StepData& data);
  void chebyshev(const Model& model, std::vector<Vec3>& x, int k);
  void estimate_spectral_radius(const Model& model, const StepData& data, std::vector<Vec3>& x, int threads);
  void restore_primal(const Model& model, const StepData& data, std::vector<Vec3>& x);
  void prepare_anderson(const Model& model);
  void gather_iterate(std::vector<Real>& z) const;
  void scatter_iterate(const std::vector<Real>& z);
  Real constraint_forces(const Model& model, const std::vector<Vec3>& x, const StepData& data, Real inv_h2,
                         std::vector<Vec3>& f) const;
  void zero_multipliers();
  void update_scales(const Model& model, int iterations);

  PositionBasedKind kind_;
  IterationScheme scheme_;
  Real relaxation_;
  bool primal_correction_;
  SolverDesc desc_;
  // Scratch, sized once.
  std::vector<Vec3> contact_dx_;  // displacement of the inequality projections (contacts, tethers)
  std::vector<Real> moved_sq_;    // (particles) |x - y|^2 of the surface particles, in the pair projection
  double pair_projection_ms_ = 0;  // this substep's project_surface_contacts wall time (StepReport)
  std::vector<Vec3> accumulated_dx_;
  std::vector<Vec3> restore_force_, restore_start_;  // primal restore: grad C(x1)^T lambda, x before it
  // Primal correction's Anderson acceleration (anderson.hpp): history, and the iterate before
  // and after one restore-and-sweep, flat (gather_iterate).
  AndersonAcceleration anderson_;
  std::vector<Real> anderson_z_, anderson_image_;
  std::size_t work_ = 0;  // constraint work per iteration, for the thread count
  std::vector<Real, CacheAligned<Real>> rows_, accumulated_rows_;  // 4 reals per particle
  // Per element type (ElementKind, the order of src/elements/element_types.hpp) and batch: the
  // multipliers (E::multipliers per element) and a factor per element on dlambda, PBD's
  // iteration-corrected stiffness times, for Jacobi, the relaxation omega over the element's
  // largest particle valence.
  using PerBatch = std::vector<std::vector<Real>>;
  std::array<PerBatch, element_kind_count> lambda_, scale_;
  int scales_for_iterations_ = -1;
  // Chebyshev: the two previous iterates q_k, q_(k-1) of positions and multipliers.
  std::vector<Vec3> cheb_x_[2];
  std::array<PerBatch, element_kind_count> cheb_lambda_[2];
  Real cheb_omega_ = 1, cheb_rho_ = 0;

 public:
  /// The spectral radius Chebyshev uses (given, or the latest estimate); 0 when off.
  Real chebyshev_rho() const { return cheb_rho_; }
};

}  // namespace taut
