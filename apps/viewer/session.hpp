#pragma once
// The simulation side of `taut view`, with no window: a Model, its State and a Solver driven
// through the public step pipeline (taut::step), plus what the panel edits live. Nothing here
// touches the hot loop: edits change the Model and call mark_changed, so the solver re-prepares
// at its next step (docs/architecture.md, "Solver").
#include <taut/taut.hpp>

#include "io/frame_writer.hpp"

#include <deque>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace taut_view {

class Session {
 public:
  Session(taut::SceneDesc scene, int threads);

  /// One frame through taut::step, then the residuals and the diagnostics (outside the timing,
  /// as the run loop does). Throws taut::SimulationError when the state is no longer finite.
  void step();
  /// Back to frame 0 (initial_state); a held particle is released first. Edits stay.
  void reset();

  /// Solver, scheme, iterations, substeps: a new solver from the registry for the same model;
  /// the State (positions, velocities, controls, memory) is kept. Returns the registry's error
  /// (and keeps the old solver) when it refuses.
  std::string set_solver(const std::string& name, const std::string& scheme);
  void set_iterations(int k) { scene_.solver.iterations = k; options_.iterations = k; }
  void set_substeps(int s) { scene_.solver.substeps = s; options_.substeps = s; }
  /// Scales every elastic stiffness (stretch: distance, membranes, solids, volume; bending
  /// alone) from the built model's values: compliance / s, Lame parameters * s; a PBD factor k
  /// becomes 1 - (1 - k)^s (k applied s times). Then mark_changed.
  void set_stiffness_scale(double stretch, double bending);
  void set_damping(double damping);

  /// The mouse drag (a control target): the particle becomes kinematic (inverse mass 0, an entry
  /// of Model::kinematic, mark_changed) and follows State::controls.kinematic_target, which
  /// move_grab sets; release() gives it its mass back, and it leaves with the drag's velocity.
  /// A hard-pinned particle is moved instead, and stays where it is let go.
  void grab(taut::Index particle);
  void move_grab(const taut::Vec3& target);
  void release();
  std::optional<taut::Index> grabbed() const { return grabbed_; }

  const taut::Model& model() const { return model_; }
  const taut::State& state() const { return state_; }
  const taut::SceneDesc& scene() const { return scene_; }
  const taut::StepOptions& step_options() const { return options_; }
  const taut::Solver& solver() const { return *solver_; }
  const taut::StepReport& report() const { return report_; }
  const taut::FrameDiagnostics& diagnostics() const { return diagnostics_; }
  double step_ms() const { return step_ms_; }
  /// log10 of the primal residual of the last frames (the panel's plot), at most 600.
  const std::deque<float>& residual_history() const { return residual_history_; }

  /// Records every frame that plays from now to DIR as frame_NNNN.obj from 0, plus render.json,
  /// so `taut render DIR` makes pictures and a video of it (src/io's OBJ writer).
  void start_recording(const std::string& dir);
  void stop_recording();
  bool recording() const { return recorder_ != nullptr; }
  int recorded_frames() const { return recorded_; }
  const std::string& record_dir() const { return record_dir_; }

 private:
  void record_frame();
  void apply_stiffness();

  taut::SceneDesc scene_;
  taut::Model model_;
  taut::State state_;
  std::unique_ptr<taut::Solver> solver_;
  taut::StepData data_;
  taut::StepOptions options_;
  taut::StepReport report_;
  taut::FrameDiagnostics diagnostics_;
  double step_ms_ = 0;
  std::deque<float> residual_history_;
  // The built model's stiffness, for scaling without drift.
  std::vector<taut::Real> distance_compliance_, distance_k_, bending_compliance_, bending_k_, volume_compliance_;
  std::vector<taut::Real> isometric_compliance_, isometric_k_;
  std::vector<taut::Real> membrane_mu_, membrane_lambda_, membrane_k_;
  std::vector<std::vector<taut::Real>> tet_mu_, tet_lambda_;
  double stretch_scale_ = 1, bending_scale_ = 1;
  std::optional<taut::Index> grabbed_;
  bool grab_made_kinematic_ = false;
  std::unique_ptr<taut::FrameWriter> recorder_;
  std::string record_dir_;
  int recorded_ = 0;
};

}  // namespace taut_view
