#pragma once
// The run loop shared by `taut run`, tests and benchmarks: scene -> model -> state -> steps,
// with diagnostics per frame and frame output.
#include <taut/diagnostics.hpp>
#include <taut/model.hpp>
#include <taut/scene.hpp>
#include <taut/solver.hpp>
#include <taut/state.hpp>

#include <functional>
#include <map>
#include <string>
#include <vector>

namespace taut {

/// Everything the stats JSON reports about one run.
struct RunInfo {
  std::string scene;
  SolverDesc solver;
  std::string residual_name;
  StepOptions options;
  std::map<std::string, std::size_t> constraint_counts;
  std::map<std::string, std::size_t> color_counts;  // colours per batch (parallel groups)
  std::size_t colliders = 0, pinned_particles = 0;
  std::size_t particles = 0;
  std::vector<FrameDiagnostics> frames;
  double total_wall_s = 0.0;     // the whole run, output included
  double simulate_wall_s = 0.0;  // sum of the frames' wall_ms, in seconds
};

struct RunOptions {
  std::string out_dir;          // empty: write no frames
  std::vector<std::string> formats = {"obj"};
  int threads = 0;
  /// Called once with the model, before frame 0 (e.g. to keep frames for rendering).
  std::function<void(const Model&)> on_start;
  /// Called after each frame (frame 0 included) with the state, e.g. for progress output.
  std::function<void(const State&, const FrameDiagnostics&)> on_frame;
};

/// A scene's step options: dt, substeps and iterations from its solver block; `threads` as given
/// (0: all cores).
StepOptions step_options(const SceneDesc& scene, int threads = 0);

/// One frame as the run loop takes it: step(), then state.frame + 1 and, when the state was on
/// the frame grid of options.dt (time == frame * dt, as every state of `taut run` is), the exact
/// frame time (frame + 1) * dt instead of the substeps' sum, so that a run's times (which a pin's
/// `motion` reads) carry no round-off. Off the grid (dt changed between frames) the time is the
/// pipeline's t + substeps * (dt / substeps). The Python API steps through this too.
StepReport step_frame(Solver& solver, const Model& model, State& state, const StepOptions& options);

/// Constraint counts by type, for stats and benchmarks.
std::map<std::string, std::size_t> constraint_counts(const Model& model);
/// Colours (parallel groups) per batch.
std::map<std::string, std::size_t> color_counts(const Model& model);

/// Runs a whole scene. Throws SimulationError (after writing every good frame) when the
/// state becomes non-finite; `info` then holds the frames done so far.
void run_simulation(const SceneDesc& scene, const RunOptions& options, RunInfo& info);

}  // namespace taut
