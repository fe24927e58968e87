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
#include <array>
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

// The path length of pose(t) over [t0, t1] on motion m (translation: T; rotation: the angle of
// R(t) R(t0)^T, summed), exact: the samples are t0, the keys inside and t1, and each piece
// between keys is linear in T and a slerp in R.
void motion_sweep(const PinMotion& m, Real t0, Real t1, Real& path, Real& angle) {
  path = angle = 0;
  std::array<Real, 4> q0, q1;
  Vec3 T0, T1;
  m.pose(t0, q0, T0);
  auto to = [&](Real t) {
    m.pose(t, q1, T1);
    path += (T1 - T0).norm();
    const Real dot = std::abs(q0[0] * q1[0] + q0[1] * q1[1] + q0[2] * q1[2] + q0[3] * q1[3]);
    angle += 2 * std::acos(std::min(dot, Real(1)));
    q0 = q1;
    T0 = T1;
  };
  for (Real k : m.time)
    if (k > t0 && k < t1) to(k);
  to(t1);
}

// A ball holding collider c in its defined pose (centre, radius); false for a plane and a
// deforming mesh, which have none here (taken as reachable from anywhere).
bool collider_ball(const Collider& c, Vec3& centre, Real& radius) {
  switch (c.type) {
    case ColliderType::sphere:
      centre = c.center;
      radius = c.radius;
      return true;
    case ColliderType::capsule:
      centre = (c.a + c.b) / 2;
      radius = (c.b - c.a).norm() / 2 + c.radius;
      return true;
    case ColliderType::box:
      centre = c.center;
      radius = c.half_size.norm();
      return true;
    case ColliderType::mesh: {
      if (c.mesh_frames || !c.mesh || c.mesh->vertices.empty()) return false;
      Vec3 lo = c.mesh->vertices.front(), hi = lo;
      for (const Vec3& p : c.mesh->vertices) {
        lo = lo.cwiseMin(p);
        hi = hi.cwiseMax(p);
      }
      centre = (lo + hi) / 2;
      radius = (hi - lo).norm() / 2;
      return true;
    }
    default:
      return false;
  }
}

}  // namespace

Real step_motion(const Model& model, const State& state, const StepOptions& options) {
  const Real dt = options.dt, t0 = state.time, t1 = t0 + dt;
  const auto& x = state.position;
  const auto& v = state.velocity;
  auto acceleration = [&](std::size_t i) {
    Vec3 a = model.gravity;
    if (!state.controls.external_force.empty()) a += model.inverse_mass[i] * state.controls.external_force[i];
    return a;
  };
  // Each particle's own motion over the step (free: its speed now and what its acceleration
  // adds; kinematic: its target's path, in path[]).
  auto own = [&](std::size_t i) {
    if (model.inverse_mass[i] == 0) return Real(0);
    return (v[i].norm() + acceleration(i).norm() * dt) * dt;
  };
  auto kinematic_path = [&](std::size_t k) {
    const std::size_t i = std::size_t(model.kinematic[k]);
    const Index m = model.kinematic_motion[k];
    if (m < 0) return (state.controls.kinematic_target[k] - x[i]).norm();
    Real path, angle;
    const PinMotion& motion = model.motions[std::size_t(m)];
    motion_sweep(motion, t0, t1, path, angle);
    return path + angle * (model.rest_position[i] - motion.centroid).norm();
  };
  // The largest motion; a non-finite one is kept as it is (the step reports the state).
  Real most = 0, non_finite = 0;
  auto keep = [&](Real m) {
    if (!std::isfinite(m)) non_finite = m;
    else most = std::max(most, m);
  };
  // Where the particles may be over the step: their box now, grown by the farthest any moves.
  Real farthest = 0;
  Vec3 lo = Vec3::Constant(std::numeric_limits<Real>::infinity()), hi = -lo;
  for (std::size_t i = 0; i < x.size(); ++i) {
    const Real m = own(i);
    if (!std::isfinite(m) || !x[i].allFinite()) return m + x[i].sum();  // not finite: the step reports it
    farthest = std::max(farthest, m);
    lo = lo.cwiseMin(x[i]);
    hi = hi.cwiseMax(x[i]);
  }
  for (std::size_t k = 0; k < model.kinematic.size(); ++k) farthest = std::max(farthest, kinematic_path(k));
  lo.array() -= farthest;
  hi.array() += farthest;
  // Against each other (contact between bodies): two surface particles close in by at most the
  // sum of their motions relative to any common velocity, here the free ones' mean (and the
  // mean acceleration): a body falling as a whole moves little against itself.
  if (model.contact.enabled() && !model.contact.vertices.empty()) {
    Vec3 mean_v = Vec3::Zero(), mean_a = Vec3::Zero();
    std::size_t free = 0;
    for (Index i : model.contact.vertices)
      if (model.inverse_mass[std::size_t(i)] != 0) {
        mean_v += v[std::size_t(i)];
        mean_a += acceleration(std::size_t(i));
        ++free;
      }
    if (free > 0) {
      mean_v /= Real(free);
      mean_a /= Real(free);
    }
    Real relative = 0;
    for (Index i : model.contact.vertices) {
      const std::size_t u = std::size_t(i);
      if (model.inverse_mass[u] != 0)
        relative = std::max(relative, ((v[u] - mean_v).norm() + (acceleration(u) - mean_a).norm() * dt) * dt);
    }
    for (std::size_t k = 0; k < model.kinematic.size(); ++k)
      relative = std::max(relative, kinematic_path(k) + (mean_v.norm() + mean_a.norm() * dt) * dt);
    keep(2 * relative);
  }
  // Against each collider a particle may reach within the step: its own motion in the world
  // frame plus the collider's sweep where it is.
  for (const Collider& c : model.colliders) {
    Real path = 0, angle = 0;
    Mat3 R = Mat3::Identity();
    Vec3 T = Vec3::Zero();
    if (c.motion >= 0) {
      motion_sweep(model.motions[std::size_t(c.motion)], t0, t1, path, angle);
      collision::pose_at(model, c, t0, R, T);
    }
    const Vec3 centre = c.reference + T;
    if (c.mesh_frames) {
      // Linear between animation frames (mesh_vertices_at): the path through the frames inside.
      const auto& frames = *c.mesh_frames;
      auto at = [&](std::size_t i, Real t) {
        const Real f = std::max(t, Real(0)) * c.fps;
        const std::size_t k = std::size_t(std::floor(f));
        if (k + 1 >= frames.size()) return frames.back()[i];
        const Real s = f - Real(k);
        return Vec3((1 - s) * frames[k][i] + s * frames[k + 1][i]);
      };
      Real longest = 0;
      for (std::size_t i = 0; i < frames.front().size(); ++i) {
        Real length = 0;
        Vec3 p = at(i, t0);
        for (Real f = std::floor(std::max(t0, Real(0)) * c.fps) + 1; f / c.fps < t1; ++f) {
          const Vec3 q = at(i, f / c.fps);
          length += (q - p).norm();
          p = q;
        }
        longest = std::max(longest, length + (at(i, t1) - p).norm());
      }
      path += longest;
    }
    // Reachable: the ball that holds the collider (collider_ball), carried over the step by its
    // motion (its centre moves at most path + angle |ball centre - reference|), within margin
    // of the particles' box; a plane: a corner of the box within margin of its side (a moving
    // plane, a deforming mesh: taken as reachable).
    Vec3 ball;
    Real radius;
    bool reachable = true;
    if (c.type == ColliderType::plane) {
      if (c.motion < 0) {
        Real nearest = std::numeric_limits<Real>::infinity();
        for (int k = 0; k < 8; ++k) {
          const Vec3 corner((k & 1) ? hi[0] : lo[0], (k & 2) ? hi[1] : lo[1], (k & 4) ? hi[2] : lo[2]);
          nearest = std::min(nearest, c.normal.dot(corner - c.point));
        }
        reachable = nearest <= c.margin;
      }
    } else if (collider_ball(c, ball, radius)) {
      const Vec3 world = centre + R * (ball - c.reference);
      const Real gap = (world - world.cwiseMax(lo).cwiseMin(hi)).norm();  // from the box
      reachable = gap <= radius + c.margin + path + angle * (ball - c.reference).norm();
    }
    if (!reachable) continue;
    for (std::size_t i = 0; i < x.size(); ++i) {
      const Real mine = own(i);
      keep(mine + path + angle * ((x[i] - centre).norm() + mine));
    }
    for (std::size_t k = 0; k < model.kinematic.size(); ++k) {
      const std::size_t i = std::size_t(model.kinematic[k]);
      const Real mine = kinematic_path(k);
      keep(mine + path + angle * ((x[i] - centre).norm() + mine));
    }
  }
  return non_finite != 0 ? non_finite : most;
}

int step_substeps(const Model& model, const State& state, const StepOptions& options, bool* limited) {
  const int fixed = std::max(1, options.substeps);
  if (limited) *limited = false;
  if (options.max_substeps <= fixed || !(options.substep_motion > 0)) return fixed;
  const Real needed = step_motion(model, state, options) / options.substep_motion;
  if (!std::isfinite(needed)) return fixed;  // a non-finite state: the step reports it
  if (needed > Real(options.max_substeps)) {
    if (limited) *limited = true;
    return options.max_substeps;
  }
  return std::clamp(int(std::ceil(needed)), fixed, options.max_substeps);
}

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
  if (warnings & warning_substep_limit) names.push_back("substep_limit");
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
  bool limited = false;
  const int substeps = step_substeps(model, state, options, &limited);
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
  report.substeps = substeps;
  if (limited) report.warnings |= warning_substep_limit;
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
