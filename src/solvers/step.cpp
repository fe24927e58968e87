// The step pipeline (include/taut/solver.hpp): check -> predict -> collide -> solve -> update
// velocities, per substep, then check finite. Every caller (the run loop, compare, bench, the
// tests) steps through here; solvers implement solve() only.
#include <taut/error.hpp>
#include <taut/model.hpp>
#include <taut/potential.hpp>
#include <taut/solver.hpp>
#include <taut/state.hpp>

#include "collision/body_contact.hpp"
#include "collision/contacts.hpp"

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <string>

namespace taut {

namespace {

void check_sizes(const Model& model, const State& state) {
  const std::size_t n = model.particle_count();
  auto fail = [](const std::string& what, std::size_t got, std::size_t want) {
    throw InputError("state", what + " has " + std::to_string(got) + " entries, the model needs " + std::to_string(want));
  };
  if (state.position.size() != n) fail("position", state.position.size(), n);
  if (state.velocity.size() != n) fail("velocity", state.velocity.size(), n);
  if (state.controls.kinematic_target.size() != model.kinematic.size())
    fail("controls.kinematic_target", state.controls.kinematic_target.size(), model.kinematic.size());
  if (state.controls.pin_target.size() != model.pins.size())
    fail("controls.pin_target", state.controls.pin_target.size(), model.pins.size());
  if (!state.controls.external_force.empty() && state.controls.external_force.size() != n)
    fail("controls.external_force", state.controls.external_force.size(), n);
}

void size_step_data(const Model& model, StepData& data) {
  const std::size_t n = model.particle_count();
  data.start_position.resize(n);
  data.inertial_target.resize(n);
  data.acceleration.resize(n);
  data.pin_target.resize(model.pins.size());
  data.contacts.reserve(n * model.colliders.size());
  data.previous_contacts.reserve(n * model.colliders.size());  // the two swap every substep
  data.collider_pose.resize(model.colliders.size());
  if (model.contact.enabled() && !data.body_contact) {
    data.body_contact = std::make_shared<collision::BodyContactScratch>();
    // A start for the candidate list, which grows (once) past it where a body folds more.
    data.surface_contacts.reserve(2 * (model.contact.vertices.size() + model.contact.edges.size()));
  }
}

// x_n, y and this substep's targets. `fraction` of the step is done at the substep's end;
// `t_end` is its time. Kinematic particles move to their target here (solvers keep them).
void predict(const Model& model, State& state, const std::vector<Vec3>& kinematic_start, Real h, Real fraction,
             Real t_end, StepData& data) {
  auto& x = state.position;
  const Real decay = std::exp(-model.damping * h);
  for (std::size_t i = 0; i < x.size(); ++i) {
    data.start_position[i] = x[i];
    if (model.inverse_mass[i] != 0) {
      data.inertial_target[i] = predicted_position(model, state, i, h, decay);
      data.acceleration[i] = model.gravity;
      if (!state.controls.external_force.empty()) data.acceleration[i] += model.inverse_mass[i] * state.controls.external_force[i];
    } else {
      data.acceleration[i].setZero();
    }
  }
  for (std::size_t k = 0; k < model.kinematic.size(); ++k) {
    const std::size_t i = std::size_t(model.kinematic[k]);
    const Index m = model.kinematic_motion[k];
    const Vec3 target = m >= 0 ? model.motions[std::size_t(m)].apply(t_end, model.rest_position[i])
                               : Vec3(kinematic_start[k] + fraction * (state.controls.kinematic_target[k] - kinematic_start[k]));
    x[i] = target;
    data.inertial_target[i] = target;
  }
  for (std::size_t j = 0; j < model.pins.size(); ++j) {
    const Index m = model.pins.motion[j];
    data.pin_target[j] = m >= 0 ? model.motions[std::size_t(m)].apply(t_end, model.pins.target[j]) : state.controls.pin_target[j];
  }
}

}  // namespace

bool Solver::is_prepared_for(const Model& model) const {
  return prepared_model_ == &model && prepared_revision_ == model.revision;
}

void Solver::prepared(const Model& model) {
  prepared_model_ = &model;
  prepared_revision_ = model.revision;
}

StepReport Solver::step(const Model& model, State& state, const StepOptions& options) {
  return taut::step(*this, model, state, options, data_);
}

std::vector<std::string> step_warning_names(std::uint32_t warnings) {
  std::vector<std::string> names;
  if (warnings & warning_not_converged) names.push_back("not_converged");
  return names;
}


StepReport step(Solver& solver, const Model& model, State& state, const StepOptions& options, StepData& data) {
  check_sizes(model, state);
  if (!solver.is_prepared_for(model)) {
    if (model.contact.enabled() && !solver.takes_body_contact())
      throw InputError("solver.name", solver.name() + " does not take contact between bodies yet (the scene's "
                                      "`contact` block); use " + body_contact_solvers() + ", or remove `contact`");
    solver.prepare(model);
  }
  size_step_data(model, data);
  const int substeps = std::max(1, options.substeps);
  const Real h = options.dt / substeps;
  data.h = h;
  data.iterations = std::max(1, options.iterations);
  data.threads = options.threads > 0 ? options.threads : omp_get_max_threads();
  data.warnings = 0;
  // Kinematic particles move on straight lines from where they are to their targets (unless a
  // motion gives their path).
  std::vector<Vec3>& kinematic_start = data.kinematic_start;
  kinematic_start.resize(model.kinematic.size());
  for (std::size_t k = 0; k < model.kinematic.size(); ++k) kinematic_start[k] = state.position[std::size_t(model.kinematic[k])];
  StepReport report;
  auto& x = state.position;
  const double t0 = state.time;
  const bool statics = solver.solves_statics();
  report.static_solve = statics;
  for (int s = 0; s < substeps; ++s) {
    const Real t_end = t0 + (s + 1) * h;  // no accumulated round-off over the substeps
    // A static substep starts at rest (y = x_n + h^2 a, what the collide stage searches around).
    if (statics) std::fill(state.velocity.begin(), state.velocity.end(), Vec3::Zero());
    predict(model, state, kinematic_start, h, Real(s + 1) / substeps, t_end, data);
    const auto collide_start = std::chrono::steady_clock::now();
    if (data.clearance_revision != model.revision) {  // another model's bounds and triangles: none
      data.collider_clearance.clear();
      data.contacts.clear();
      data.collider_nearby.clear();
      data.clearance_revision = model.revision;
    }
    // The last substep's contacts become the previous ones (their nearby triangles kept where they
    // still cover y); the buffers swap, so neither allocates once grown.
    std::swap(data.contacts, data.previous_contacts);
    std::swap(data.collider_nearby, data.previous_nearby);
    collision::collide(model, data.start_position, data.inertial_target, t_end, h, data.collider_pose, data.contacts,
                       solver.contact_reach(model), data.threads, &data.contact_parts, &data.collider_triangle,
                       &data.collider_clearance, &data.collider_nearby, &data.nearby_parts, &data.previous_contacts,
                       &data.previous_nearby);
    // The nearby buffers that swap as large as each other: the next substep allocates nothing more.
    if (data.previous_nearby.capacity() < data.collider_nearby.capacity())
      data.previous_nearby.reserve(data.collider_nearby.capacity());
    if (data.body_contact) {
      collision::BodyContactScratch& b = *data.body_contact;
      const std::size_t detections = b.detections, repairs = b.repairs, extensions = b.extensions;
      const double broad = b.broad_phase_ms;
      collision::collide_bodies(model, data.start_position, data.inertial_target, b, data.surface_contacts,
                                substeps - s, h, false, data.threads);
      report.body_detections += b.detections - detections;
      report.body_repairs += b.repairs - repairs;
      report.body_extensions += b.extensions - extensions;
      report.broad_phase_ms += b.broad_phase_ms - broad;
    } else
      data.surface_contacts.clear();
    report.collide_ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - collide_start).count();
    solver.solve(model, data, state, report);
    if (statics)
      std::fill(state.velocity.begin(), state.velocity.end(), Vec3::Zero());  // equilibrium: at rest
    else
      for (std::size_t i = 0; i < x.size(); ++i) state.velocity[i] = (x[i] - data.start_position[i]) / h;
    state.time = t_end;
  }
  // Targets reached: the next step starts from them, and a moving compliant pin's target is
  // where its path is now (the diagnostics' pin energy reads it).
  for (std::size_t k = 0; k < model.kinematic.size(); ++k) state.controls.kinematic_target[k] = x[std::size_t(model.kinematic[k])];
  for (std::size_t j = 0; j < model.pins.size(); ++j)
    if (model.pins.motion[j] >= 0) state.controls.pin_target[j] = data.pin_target[j];
  data.warnings = report.warnings;
  report.contacts = data.contacts.size();
  for (const SurfaceContact& c : data.surface_contacts)
    ++(c.kind == SurfaceContactKind::vertex_triangle ? report.vertex_triangle_contacts : report.edge_edge_contacts);
  for (std::size_t i = 0; i < x.size(); ++i)
    if (!x[i].allFinite() || !state.velocity[i].allFinite()) {
      report.status = StepStatus::non_finite;
      report.bad_particle = Index(i);
      break;
    }
  return report;
}

}  // namespace taut
