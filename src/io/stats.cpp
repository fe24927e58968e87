// The statistics JSON (INTERFACE.md "Statistics JSON").
#include <taut/io.hpp>
#include <taut/simulation.hpp>

#include <nlohmann/json.hpp>

#include <csignal>

namespace taut {

namespace {
nlohmann::json vec(const Vec3& v) { return {v[0], v[1], v[2]}; }
}  // namespace

std::string stats_json(const RunInfo& run) {
  using nlohmann::json;
  json j;
  j["scene"] = run.scene;
  j["solver"] = {{"name", run.solver.name},
                 {"scheme", run.solver.scheme},
                 {"iterations", run.options.iterations},
                 {"substeps", run.options.substeps},
                 {"dt", run.options.dt},
                 {"relaxation", run.solver.relaxation},
                 {"primal_correction", run.solver.primal_correction},
                 {"anderson", run.solver.anderson},
                 {"threads", run.options.threads},
                 {"chebyshev", run.solver.chebyshev ? (run.solver.chebyshev_auto ? json("auto") : json(run.solver.chebyshev_rho)) : json(false)},
                 {"chebyshev_delay", run.solver.chebyshev_delay},
                 {"initial_guess", run.solver.initial_guess},
                 {"line_search", run.solver.line_search},
                 {"static", run.solver.static_solve},
                 {"residual", run.residual_name}};
  json constraints = json::object();
  for (const auto& [k, v] : run.constraint_counts) constraints[k] = v;
  json colors = json::object();
  for (const auto& [k, v] : run.color_counts) colors[k] = v;
  j["counts"] = {{"particles", run.particles},
                 {"pinned_particles", run.pinned_particles},
                 {"colliders", run.colliders},
                 {"constraints", constraints},
                 {"colors", colors}};
  // Adaptive substeps: their range in the solver block, and each frame's count.
  const bool adaptive = run.options.max_substeps > run.options.substeps;
  if (adaptive) {
    j["solver"]["max_substeps"] = run.options.max_substeps;
    j["solver"]["substep_motion"] = run.options.substep_motion;
  }
  json frames = json::array();
  for (const auto& f : run.frames) {
    json frame = {{"frame", f.frame},
                      {"time", f.time},
                      {"wall_ms", f.wall_ms},
                      {"kinetic_energy", f.kinetic_energy},
                      {"potential_energy", f.potential_energy},
                      {"elastic_energy", f.elastic_energy},
                      {"max_violation", f.max_violation},
                      {"residual", f.residual},
                      {"constraint_residual", f.constraint_residual},
                      {"mean_edge_strain", f.mean_edge_strain},
                      {"contacts", f.contacts},
                      {"max_penetration", f.max_penetration},
                      {"center_of_mass", vec(f.center_of_mass)},
                      {"bbox_min", vec(f.bbox_min)},
                      {"bbox_max", vec(f.bbox_max)},
                      {"contacts_by_kind", {{"collider", f.contacts},
                                            {"vertex_triangle", f.vertex_triangle_contacts},
                                            {"edge_edge", f.edge_edge_contacts}}},
                      {"collide_ms", f.collide_ms}};
    if (f.crossing_triangles >= 0) frame["crossing_triangles"] = f.crossing_triangles;
    if (f.warnings) frame["warnings"] = step_warning_names(f.warnings);
    if (adaptive) frame["substeps"] = f.substeps;
    if (f.load_steps >= 0)
      frame["load_stepping"] = {{"steps", f.load_steps}, {"halvings", f.load_halvings}, {"fraction", f.load_fraction}};
    frames.push_back(std::move(frame));
  }
  j["frames"] = std::move(frames);
  j["total_wall_s"] = run.total_wall_s;
  j["simulate_wall_s"] = run.simulate_wall_s;
  // Only in the stats of a run a signal stopped early (taut run exits 130 / 143).
  if (run.signal != 0)
    j["stopped_by"] = run.signal == SIGINT ? "SIGINT" : run.signal == SIGTERM ? "SIGTERM" : "signal " + std::to_string(run.signal);
  return j.dump(2) + "\n";
}

}  // namespace taut
