// The run loop: scene -> model -> state -> (step, diagnostics, write) per frame.
#include "collision/body_contact.hpp"
#include "elements/element_types.hpp"
#include "io/frame_writer.hpp"

#include <taut/checkpoint.hpp>
#include <taut/error.hpp>
#include <taut/io.hpp>
#include <taut/render.hpp>
#include <taut/simulation.hpp>

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>

namespace taut {

// Every batch of the element table under its count_name, zero counts included (a solid has one
// batch per material, so only the materials present are listed).
std::map<std::string, std::size_t> constraint_counts(const Model& model) {
  std::map<std::string, std::size_t> c;
  elements::for_each_element_type([&]<class E>() {
    for (const auto& batch : E::batches(model)) c[E::count_name(batch)] += batch.size();
  });
  return c;
}

std::map<std::string, std::size_t> color_counts(const Model& model) {
  std::map<std::string, std::size_t> c;
  elements::for_each_element_type([&]<class E>() {
    for (const auto& batch : E::batches(model)) c[E::count_name(batch)] = batch.color_count();
  });
  return c;
}

StepReport step_frame(Solver& solver, const Model& model, State& state, const StepOptions& options) {
  const bool on_grid = state.time == state.frame * options.dt;
  StepReport report = solver.step(model, state, options);
  ++state.frame;
  if (on_grid) state.time = state.frame * options.dt;  // exact frame times, free of substep round-off
  return report;
}

StepOptions step_options(const SceneDesc& scene, int threads) {
  StepOptions step;
  step.dt = scene.dt;
  step.substeps = scene.solver.substeps;
  step.iterations = scene.solver.iterations;
  step.threads = threads;
  step.max_substeps = scene.solver.max_substeps;
  step.substep_motion = scene.solver.substep_motion > 0 ? scene.solver.substep_motion
                                                        : (scene.contact ? scene.contact->thickness : Real(0));
  return step;
}

namespace {

// One writer per requested format, each name once. Unknown names fail here, before anything
// is written.
std::vector<std::unique_ptr<FrameWriter>> make_writers(const std::vector<std::string>& formats) {
  std::vector<std::unique_ptr<FrameWriter>> writers;
  std::vector<std::string> seen;
  for (const auto& f : formats) {
    if (std::find(seen.begin(), seen.end(), f) != seen.end()) continue;
    seen.push_back(f);
    std::unique_ptr<FrameWriter> w = make_frame_writer(f);
    if (!w) {
      std::string available;
      for (const auto& name : frame_formats()) available += (available.empty() ? "" : ", ") + name;
      throw InputError("--format", "unknown frame format '" + f + "' (available: " + available + ")");
    }
    writers.push_back(std::move(w));
  }
  return writers;
}

}  // namespace

void run_simulation(const SceneDesc& scene, const RunOptions& options, RunInfo& info) {
  using clock = std::chrono::steady_clock;
  const auto run_start = clock::now();
  if (options.checkpoint_every < 0) throw InputError("--checkpoint-every", "must be >= 1 (frames between checkpoints)");
  if ((options.resume || options.checkpoint_every > 0) && options.out_dir.empty())
    throw InputError(options.resume ? "--resume" : "--checkpoint-every", "needs an output directory");
  // Without an output directory nothing is written, but the names are still checked.
  std::vector<std::unique_ptr<FrameWriter>> writers = make_writers(options.formats);
  if (options.out_dir.empty()) writers.clear();
  const Model model = build_model(scene, &tetrahedralize);
  std::unique_ptr<Solver> solver;
  try {
    solver = make_solver(scene.solver, model);
  } catch (const InputError& e) {  // a solver that cannot take this scene: name the scene file
    throw InputError(scene.source + ":" + e.where(), e.message());
  }

  const StepOptions step = step_options(scene, options.threads > 0 ? options.threads : omp_get_max_threads());

  info.scene = scene.name;
  info.solver = scene.solver;
  info.residual_name = solver->residual_name();
  info.options = step;
  info.constraint_counts = constraint_counts(model);
  info.color_counts = color_counts(model);
  info.colliders = model.colliders.size();
  info.pinned_particles = std::size_t(std::count(model.inverse_mass.begin(), model.inverse_mass.end(), Real(0)));
  info.particles = model.particle_count();
  info.frames.clear();
  info.stopped = false;

  // A checkpoint holds the State (controls and solver memory included) and the stats so far, so
  // stepping on from it gives the bits of a run never stopped (tests/solvers/test_pipeline.cpp,
  // Restart; tests/cli/test_checkpoint.sh). It is read and checked before anything is written.
  const bool checkpointing = options.resume || options.checkpoint_every > 0;
  const std::uint64_t hash = checkpointing ? scene_hash(scene, model) : 0;
  const std::string checkpoint_file = checkpointing ? checkpoint_path(options.out_dir) : std::string();
  State state;
  double simulated_s = 0, earlier_total_s = 0;
  if (options.resume) {
    Checkpoint c = read_checkpoint(checkpoint_file);
    check_checkpoint(c, hash, model, checkpoint_file);
    if (c.frames.size() != std::size_t(c.state.frame))
      throw InputError(checkpoint_file, "holds the statistics of " + std::to_string(c.frames.size()) +
                                            " frames but is at frame " + std::to_string(c.state.frame) +
                                            " (not written by taut run)");
    if (c.state.frame > scene.frames)
      throw InputError(scene.source + ":frames", "is " + std::to_string(scene.frames) + ", but the checkpoint " +
                                                     checkpoint_file + " is at frame " + std::to_string(c.state.frame) +
                                                     " already (give --frames " + std::to_string(c.state.frame) +
                                                     " or more)");
    state = std::move(c.state);
    info.frames = std::move(c.frames);
    simulated_s = c.simulate_wall_s;
    earlier_total_s = c.total_wall_s;
  } else {
    state = initial_state(model);
  }

  if (!options.out_dir.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(options.out_dir, ec);
    if (ec || !std::filesystem::is_directory(options.out_dir))
      throw InputError(options.out_dir, "cannot create the output directory");
  }
  // Before render.json: a series file that cannot be resumed is refused with nothing changed.
  for (auto& w : writers) {
    if (options.resume) w->resume(model, options.out_dir, scene.dt, state.frame);
    else w->begin(model, options.out_dir, scene.dt);
  }
  // What `taut render DIR` needs besides the frames: colliders, camera, up, dt (docs/rendering.md).
  if (!options.out_dir.empty())
    io_detail::write_file_atomically(options.out_dir + "/render.json", render_setup_json(render_setup(scene)));
  auto write_frame = [&](const State& s) {
    for (auto& w : writers) w->write(model, s);
  };
  auto elapsed_s = [&] { return earlier_total_s + std::chrono::duration<double>(clock::now() - run_start).count(); };
  int checkpoint_frame = options.resume ? state.frame : -1;  // the frame checkpoint_file holds
  auto save_checkpoint = [&] {
    Checkpoint c;
    c.scene_hash = hash;
    c.state = state;
    c.frames = std::move(info.frames);  // lent, not copied: a long run's stats grow with every frame
    c.simulate_wall_s = simulated_s;
    c.total_wall_s = elapsed_s();
    try {
      write_checkpoint(checkpoint_file, c);
    } catch (...) {
      info.frames = std::move(c.frames);
      throw;
    }
    info.frames = std::move(c.frames);
    checkpoint_frame = state.frame;
  };
  collision::BodyContactScratch intersection_scratch;  // --check-intersections
  auto stop_requested = [&] { return options.stop != nullptr && *options.stop != 0; };

  if (options.on_start) options.on_start(model);
  if (!options.resume) {
    write_frame(state);
    if (options.on_frame) options.on_frame(state, compute_diagnostics(model, state, StepReport{}));
  }

  auto finish = [&] {
    info.simulate_wall_s = simulated_s;
    for (auto& w : writers) w->finish(model);  // also before a SimulationError: files stay valid
    info.total_wall_s = elapsed_s();
  };
  // The stop flag is read between frames: a frame once begun is finished and written whole.
  for (int f = state.frame + 1; f <= scene.frames && !stop_requested(); ++f) {
    const auto t0 = clock::now();
    StepReport report = step_frame(*solver, model, state, step);  // frame f, time f * dt
    const auto t1 = clock::now();
    solver->residuals(model, state, report);
    const double wall_ms = std::chrono::duration<double, std::milli>(t1 - t0).count();
    simulated_s += wall_ms / 1000;
    if (report.status == StepStatus::non_finite) {
      finish();
      const Index bad = report.bad_particle;
      const ObjectRange& o = model.object_of(bad);
      throw SimulationError("frame " + std::to_string(f) + ": object '" + o.name + "': particle " +
                            std::to_string(bad - o.first_particle) +
                            " has a non-finite position or velocity (try more substeps or a "
                            "smaller dt); frames 0-" + std::to_string(f - 1) + " were written");
    }
    FrameDiagnostics d = compute_diagnostics(model, state, report);
    d.wall_ms = wall_ms;
    if (options.check_intersections)
      d.crossing_triangles = std::int64_t(collision::count_crossing_triangles(model, state.position, intersection_scratch));
    info.frames.push_back(d);
    write_frame(state);
    if (options.on_frame) options.on_frame(state, d);
    // After the frame's files, so a checkpoint never runs ahead of the frames on disk.
    if (options.checkpoint_every > 0 && (f % options.checkpoint_every == 0 || f == scene.frames)) save_checkpoint();
  }
  info.stopped = state.frame < scene.frames;  // only a stop request ends the loop early
  // A stopped run (and one of zero frames) ends with a checkpoint of where it is.
  if (options.checkpoint_every > 0 && checkpoint_frame != state.frame) save_checkpoint();
  finish();
}

}  // namespace taut
