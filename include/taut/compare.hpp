#pragma once
// `taut compare`: every solver against a reference (Newton: the exact minimiser of the
// incremental potential G, METHODS.md sections 1 and 6), step by step from the same states.
//
//   1. The reference runs frames 1..N from frame 0 and keeps each frame's state S_f.
//   2. Each compared solver, at each iteration budget k, takes ONE frame step from S_(f-1) for
//      f = 1..N (everyone starts every frame from the reference's state, so errors never
//      accumulate) and is measured against x* = S_f:
//        rel_error = |x - x*| / |x* - y|   (Euclidean norms over every particle coordinate;
//                                            y the step's inertial target from S_(f-1))
//        grad_norm = |grad G(x)|, G = G(x)  (the step's G; only where the scene is all energy)
//        max_violation                      (compute_diagnostics: hard constraints, contacts)
//        wall_ms                            (Solver::step alone)
// Every frame is one implicit-Euler step of h = dt: compare forces solver.substeps = 1, so
// that x*, y and G belong to one step (with substeps, x* would be the composition of several
// minimisations and no single G would describe it). Make steps smaller with `dt`.
#include <taut/scene.hpp>
#include <taut/state.hpp>

#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace taut {

struct CompareOptions {
  std::string scene;                   // .json file or built-in scene name
  std::vector<std::string> overrides;  // PATH=VALUE (`--set`): the scene, and so the reference's
                                       // settings (solver.iterations, solver.tolerance, ...)
  /// Instead of `scene` and `overrides`: a scene already parsed (the Python API's edited scene).
  /// Its substeps are forced to 1 with a note, as a file's are.
  std::optional<SceneDesc> scene_desc;
  std::vector<std::string> solvers;    // names from solver_list(); empty or "all": every
                                       // registered solver that accepts the scene; "-NAME"
                                       // leaves NAME out of all ("-newton" alone: all but it)
  std::string reference = "newton";
  int frames = 10;                     // >= 1
  std::vector<int> iterations = {1, 2, 5, 10, 20, 50, 100};  // each > 0; sorted, deduplicated
  int threads = 0;                     // 0: all cores (as `taut run`)
  /// Progress messages (one line each), e.g. "xpbd k=20"; may be empty.
  std::function<void(const std::string&)> progress;
};

/// One compared step. Empty optionals are fields the CSV leaves empty: the state came out
/// non-finite (or the step threw), or G is not the whole problem (`CompareResult::energy`).
struct CompareRow {
  std::string solver;
  int iterations = 0;
  int frame = 0;
  double wall_ms = 0;
  std::optional<double> rel_error, grad_norm, G, max_violation;
};

/// The reference's own step of one frame.
struct CompareReferenceFrame {
  int frame = 0;
  double wall_ms = 0;
  int iterations = 0;        // as the reference reported them
  double step_norm = 0;      // |x* - y|: the denominator of rel_error
  std::optional<double> grad_norm, G;
  std::optional<double> relative_gradient;  // |grad G(x*)| / |grad G(S_(f-1))|
  double max_violation = 0;
};

/// Median over the frames of one solver at one budget.
struct CompareSummary {
  std::string solver;
  int iterations = 0;
  int failed_frames = 0;  // frames without a finite rel_error
  std::optional<double> median_wall_ms, median_rel_error, median_grad_norm;
};

struct CompareResult {
  SceneDesc scene;                   // as simulated (substeps 1, frames N)
  std::string reference;
  std::vector<std::string> solvers;  // compared, in order
  std::vector<int> iterations;       // sorted, unique
  bool energy = true;                // G is the whole problem: grad_norm and G are reported
  std::string energy_reason;         // otherwise why not
  std::vector<State> reference_states;  // S_0 .. S_N
  std::vector<CompareReferenceFrame> reference_frames;  // frames 1..N
  std::vector<CompareRow> rows;      // solver-major, then iterations, then frame
  std::vector<std::string> notes;    // things done for the user (substeps forced, solvers skipped)
  std::vector<std::string> warnings; // things the user should look at (reference unconverged, ...)
};

/// Validates everything (InputError: unknown solver names listing the available ones, budgets
/// that are not positive, frames < 1, a reference that cannot take the scene, with a hint),
/// then measures. Writes nothing. Throws SimulationError if the reference itself fails.
CompareResult run_compare(const CompareOptions& options);

std::vector<CompareSummary> compare_summary(const CompareResult& result);

/// Smallest budget whose median relative error is <= `threshold` (none when no budget reaches
/// it), with its median wall time.
struct CompareThreshold {
  std::string solver;
  double threshold = 0;
  std::optional<int> iterations;
  std::optional<double> wall_ms;
};
std::vector<CompareThreshold> compare_thresholds(const std::vector<CompareSummary>& summary,
                                                 const std::vector<double>& thresholds);

/// compare.csv: solver,iterations,frame,wall_ms,rel_error,grad_norm,G,max_violation
std::string compare_csv(const CompareResult& result);
/// summary.csv: solver,iterations,median_wall_ms,median_rel_error,median_grad_norm,failed_frames
std::string compare_summary_csv(const std::vector<CompareSummary>& summary);
/// reference.csv: frame,wall_ms,iterations,step_norm,grad_norm,G,relative_gradient,max_violation
std::string compare_reference_csv(const CompareResult& result);
/// plots.gp: reads summary.csv, writes error_vs_iterations.png and error_vs_time.png.
std::string compare_gnuplot_script(const CompareResult& result);

/// Writes compare.csv, summary.csv, reference.csv, plots.gp and reference/frame_NNNN.obj under
/// `dir`, then runs `gnuplot plots.gp` there. Returns an empty string when both PNGs were drawn,
/// otherwise a warning that says why not (gnuplot missing or failing): the data and the script
/// are written either way.
std::string write_compare(const CompareResult& result, const std::string& dir);

}  // namespace taut
