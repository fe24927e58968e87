#pragma once
// The run loop shared by `taut run`, tests and benchmarks: scene -> model -> state -> steps,
// with diagnostics per frame and frame output.
#include <taut/diagnostics.hpp>
#include <taut/model.hpp>
#include <taut/scene.hpp>
#include <taut/solver.hpp>
#include <taut/state.hpp>

#include <csignal>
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
  double total_wall_s = 0.0;     // the whole run, output included (a resumed run: summed over its parts)
  double simulate_wall_s = 0.0;  // sum of the frames' wall_ms, in seconds
  bool stopped = false;          // RunOptions::stop ended the run before its last frame
  int signal = 0;                // set by the caller (taut run): the signal that stopped it, for the stats
};

struct RunOptions {
  std::string out_dir;          // empty: write no frames
  std::vector<std::string> formats = {"obj"};
  int threads = 0;
  /// Called once with the model, before frame 0 (e.g. to keep frames for rendering).
  std::function<void(const Model&)> on_start;
  /// Called after each frame (frame 0 included) with the state, e.g. for progress output.
  std::function<void(const State&, const FrameDiagnostics&)> on_frame;
  /// > 0: write out_dir/checkpoint.taut (include/taut/checkpoint.hpp) after every K-th frame, after
  /// the last frame, and when `stop` ends the run.
  int checkpoint_every = 0;
  /// Continue from out_dir/checkpoint.taut instead of frame 0: the frames after the checkpoint's
  /// and the stats are then bit for bit those of a run never stopped. The checkpoint must have been
  /// written for this scene (scene_hash; only `frames` may differ) and not past its last frame.
  bool resume = false;
  /// When non-null and non-zero (a signal handler sets it), the run stops after the frame in
  /// progress: that frame is written, a checkpoint too with checkpoint_every, the writers are
  /// finished, and run_simulation returns with RunInfo::stopped.
  const volatile std::sig_atomic_t* stop = nullptr;
  /// Counts each frame's crossing pairs of surface triangles (FrameDiagnostics::
  /// crossing_triangles; src/collision/body_contact.hpp), outside the timed step.
  bool check_intersections = false;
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
/// state becomes non-finite; `info` then holds the frames done so far. With `resume`, a
/// checkpoint that is missing, corrupt, of another version or scene, or past `scene.frames` is an
/// InputError (the checkpoint's file, or the scene's `frames`), thrown before anything is written.
void run_simulation(const SceneDesc& scene, const RunOptions& options, RunInfo& info);

}  // namespace taut
