#pragma once
// The solver interface and its registry. A solver reads the model, advances the state one
// frame (its substeps inside), and owns only scratch space it sizes once at construction.
#include <taut/scene.hpp>
#include <taut/types.hpp>

#include <memory>
#include <string>
#include <vector>

namespace taut {

struct Model;
struct State;

struct StepOptions {
  Real dt = 1.0 / 60.0;  // frame time step; each substep is dt / substeps
  int substeps = 1;
  int iterations = 10;
  int threads = 0;  // 0 = all cores
};

/// What a solver reports about the last substep of a frame (METHODS.md section 4).
struct StepReport {
  Real primal_residual = 0.0;      // ||M (x - y) - grad C^T lambda||, kg m
  Real constraint_residual = 0.0;  // ||C + alpha~ lambda|| (XPBD) or ||C|| (PBD)
  int iterations = 0;              // iterations done in the last substep
};

class Solver {
 public:
  virtual ~Solver() = default;
  virtual std::string name() const = 0;
  /// Name of the quantity reported as `residual` in the stats.
  virtual std::string residual_name() const = 0;
  /// Advances `state` by one frame of `options.dt`.
  virtual StepReport step(const Model& model, State& state, const StepOptions& options) = 0;
  /// Residuals of the last substep of the last step at `state` (diagnostics: kept out of step(),
  /// so a step's wall time is the simulation's alone).
  virtual void residuals(const Model& model, const State& state, StepReport& report) = 0;
};

struct SolverInfo {
  std::string name, description;
};

/// Every registered solver name with a one-line description.
std::vector<SolverInfo> solver_list();
/// Iteration schemes a position-based solver accepts.
std::vector<std::string> scheme_list();

/// Creates a solver by name for `model` (scratch sized here). Throws InputError naming
/// `solver.name` or `solver.scheme` when unknown.
std::unique_ptr<Solver> make_solver(const SolverDesc& desc, const Model& model);

}  // namespace taut
