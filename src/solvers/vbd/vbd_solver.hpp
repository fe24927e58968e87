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
// Hard constraints are refused (InputError naming solver.name). Colliders: each vertex's
// barrier and lagged friction pairs (IncrementalPotential::contact_vertex_terms) join its block,
// and its step is cut to the bound that crosses none (max_vertex_step). Contact between bodies
// (scene `contact`): each vertex's pairs (vertex-triangle, edge-edge) join its block as their
// gradient rows and their 3 x 3 diagonal blocks, projected to PSD
// (IncrementalPotential::surface_vertex_terms), its step is cut by max_surface_vertex_step, and a
// sweep in which a vertex's zone cut its step is followed by a re-detection, as Newton's. A pair
// couples vertices that the colouring (by elements) may have given one colour: those vertices
// run serially after the coloured sweep (sweep()), so threads still cannot change a bit.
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
  bool takes_body_contact() const override { return true; }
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
  void update_vertex(const Model& model, Index i, std::vector<Vec3>& x);
  Real local_potential(const Model& model, Index i, const std::vector<Vec3>& x) const;

  // The vertices in a pair between bodies (surface_pair_count > 0), free, in colour order; and a
  // mark per vertex. Rebuilt after each detection.
  void couple_surface_vertices();

  bool has_contacts_ = false;       // the model has colliders: the barrier terms are on
  bool has_body_contact_ = false;   // the scene has `contact`: the pairs between bodies are on
  std::vector<Index> coupled_;
  std::vector<char> coupled_mark_, zone_hit_;  // per vertex; zone_hit_: its zone cut its step
  Eigen::VectorXd d_;                          // Chebyshev's extrapolation with contact between bodies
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
