#pragma once
// Per-frame diagnostics computed from model + state + the solver's report (stats JSON).
#include <taut/solver.hpp>
#include <taut/types.hpp>

#include <cstdint>

namespace taut {

struct Model;
struct State;

struct FrameDiagnostics {
  int frame = 0;
  double time = 0.0;
  double wall_ms = 0.0;
  Real kinetic_energy = 0.0;    // 1/2 sum m |v|^2, J
  Real potential_energy = 0.0;  // gravity + elastic (1/2 C^2 / alpha over compliant constraints), J
  Real elastic_energy = 0.0;    // the elastic part alone, J
  Real max_violation = 0.0;     // max |C| over hard constraints and contact penetration, m or rad
  Real residual = 0.0;          // the solver's primal residual (see residual_name)
  Real constraint_residual = 0.0;
  Vec3 center_of_mass = Vec3::Zero();
  Vec3 bbox_min = Vec3::Zero(), bbox_max = Vec3::Zero();
  Real mean_edge_strain = 0.0;  // mean |l/l0 - 1| over distance constraints and membrane edges
  std::size_t contacts = 0;     // particle-collider contact candidates of the last substep
  Real max_penetration = 0.0;   // largest margin - signed distance over particles and colliders, m
  // Contact between bodies (scene `contact`): candidate pairs of the last substep by kind.
  std::size_t vertex_triangle_contacts = 0, edge_edge_contacts = 0;
  double collide_ms = 0.0;      // wall time of the collide stage over the frame's substeps
  std::int64_t crossing_triangles = -1;  // run --check-intersections: crossing triangle pairs; -1: not checked
  // Static solves (solver.static; StepReport): load increments solved and halvings over the
  // frame, the fraction of the last substep's load reached. load_steps -1: not a static solve.
  std::int32_t load_steps = -1, load_halvings = 0;
  double load_fraction = 1.0;
  std::uint32_t warnings = 0;   // StepWarning bits over the frame's substeps (stats: "warnings")
  std::int32_t substeps = 0;    // the substeps the frame's step took (StepReport::substeps)
};

FrameDiagnostics compute_diagnostics(const Model& model, const State& state,
                                     const StepReport& report);

/// Elastic energy alone: sum over compliant constraints of 1/2 C^2 / compliance.
Real elastic_energy(const Model& model, const std::vector<Vec3>& position, const std::vector<Vec3>& pin_target);

}  // namespace taut
