#pragma once
// Vertex block descent (Chen, Macklin et al., SIGGRAPH 2024): block coordinate descent on the
// implicit-Euler incremental potential
//   G(x) = 1/(2 h^2) |x - y|_M^2 + E(x)
// one vertex at a time. For vertex i, with every other vertex fixed (paper eqs. 5-8):
//   f_i = -(m_i/h^2)(x_i - y_i) - sum_(e contains i) dE_e/dx_i,
//   H_i =  (m_i/h^2) I          + sum_(e contains i) d2E_e/dx_i^2   (each term PSD),
//   x_i <- x_i + H_i^-1 f_i
// (IncrementalPotential::vertex_terms gives each element's pieces: the same energies as
// Newton). Vertices are coloured once (no two vertices of one element share a colour), so a
// colour's vertices are independent: they run in parallel with results bit-identical for any
// thread count. With `line_search` (default) each vertex step backtracks on G restricted to
// x_i (Armijo), which makes every sweep decrease G; without it, the paper's plain step. Optional
// Chebyshev acceleration with a given spectral radius (paper sec. 3.8; Wang 2015). Start
// (`initial_guess`): x_n, y, the lower-G of the two, or the paper's adaptive guess
// x_n + h v_n + h^2 a~ (sec. 3.7). A fixed number of sweeps per substep (no tolerance test).
// Hard constraints and colliders are refused (InputError naming solver.name), as for Newton.
#include <taut/model.hpp>
#include <taut/potential.hpp>
#include <taut/solver.hpp>
#include <taut/state.hpp>

#include <cstdint>
#include <functional>

namespace taut {

class VertexBlockDescentSolver final : public Solver {
 public:
  enum class Start { previous, inertia, lower_potential, adaptive };

  VertexBlockDescentSolver(const SolverDesc& desc, const Model& model);
  std::string name() const override { return "vbd"; }
  std::string residual_name() const override { return "grad_G"; }
  void prepare(const Model& model) override;
  void solve(const Model& model, const StepData& data, State& state, StepReport& report) override;
  void residuals(const Model& model, const State& state, const StepData& data, StepReport& report) override;
  Real contact_reach(const Model& model) const override { return IncrementalPotential::contact_reach(model); }
  using Solver::residuals;

  /// Test and measurement hook: called with (iteration, x) after every sweep (0: the start).
  void set_observer(std::function<void(int, const std::vector<Vec3>&)> observer) { observer_ = std::move(observer); }
  /// Threads the last step used.
  int last_threads() const { return last_threads_; }
  std::size_t color_count() const { return color_begin_.size() - 1; }
  /// Vertices of colour c, and the (element, local index) pairs of vertex i (CSR).
  const Index* color_vertices(std::size_t c, Index& count) const {
    count = color_begin_[c + 1] - color_begin_[c];
    return color_vertex_.data() + color_begin_[c];
  }

 private:
  void sweep(const Model& model, std::vector<Vec3>& x, int threads);
  void update_vertex(const Model& model, Index i, std::vector<Vec3>& x) const;
  Real local_potential(const Model& model, Index i, const std::vector<Vec3>& x) const;

  bool has_contacts_ = false;       // the model has colliders: the barrier terms are on
  std::vector<Vec3> x_feasible_;     // the substep's start made feasible (contacts)
  IncrementalPotential potential_;
  std::vector<ElementRef> elements_;
  // Vertex -> elements adjacency (CSR): entries adjacency_begin_[i] .. adjacency_begin_[i + 1].
  std::vector<Index> adjacency_begin_, adjacency_element_;
  std::vector<std::uint8_t> adjacency_local_;
  // Free vertices colour by colour.
  std::vector<Index> color_begin_, color_vertex_;
  Start start_;
  bool line_search_;
  bool chebyshev_;
  Real rho_;
  int chebyshev_delay_;
  Real inv_h2_ = 0;
  std::function<void(int, const std::vector<Vec3>&)> observer_;
  // Scratch, sized once.
  std::vector<Vec3> x_prev_, x_cur_;
  Eigen::VectorXd g_;  // residuals(): grad G
  int last_threads_ = 1;
};

}  // namespace taut
