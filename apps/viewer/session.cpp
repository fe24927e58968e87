#include "session.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>

namespace taut_view {

using taut::Index;
using taut::Real;
using taut::Vec3;

Session::Session(taut::SceneDesc scene, int threads) : scene_(std::move(scene)) {
  model_ = taut::build_model(scene_, &taut::tetrahedralize);
  solver_ = taut::make_solver(scene_.solver, model_);
  options_ = taut::step_options(scene_, threads);
  state_ = taut::initial_state(model_);
  distance_compliance_ = model_.distance.compliance;
  distance_k_ = model_.distance.pbd_stiffness;
  bending_compliance_ = model_.bending.compliance;
  bending_k_ = model_.bending.pbd_stiffness;
  isometric_compliance_ = model_.isometric_bending.compliance;
  isometric_k_ = model_.isometric_bending.pbd_stiffness;
  volume_compliance_ = model_.volume.compliance;
  membrane_mu_ = model_.membranes.mu;
  membrane_lambda_ = model_.membranes.lambda;
  membrane_k_ = model_.membranes.pbd_stiffness;
  for (const auto& b : model_.tets) {
    tet_mu_.push_back(b.mu);
    tet_lambda_.push_back(b.lambda);
  }
  diagnostics_ = taut::compute_diagnostics(model_, state_, report_);
}

void Session::step() {
  using clock = std::chrono::steady_clock;
  const auto t0 = clock::now();
  report_ = taut::step(*solver_, model_, state_, options_, data_);
  step_ms_ = std::chrono::duration<double, std::milli>(clock::now() - t0).count();
  ++state_.frame;
  state_.time = state_.frame * scene_.dt;  // exact frame times, as the run loop keeps them
  if (report_.status != taut::StepStatus::ok) {
    const auto& o = model_.object_of(report_.bad_particle);
    throw taut::SimulationError("frame " + std::to_string(state_.frame) + ": object '" + o.name + "' particle " +
                                std::to_string(report_.bad_particle - o.first_particle) +
                                " is not finite (reset, or lower the stiffness / raise substeps)");
  }
  solver_->residuals(model_, state_, data_, report_);
  diagnostics_ = taut::compute_diagnostics(model_, state_, report_);
  residual_history_.push_back(float(std::log10(std::max(report_.primal_residual, Real(1e-300)))));
  if (residual_history_.size() > 600) residual_history_.pop_front();
  if (recorder_) record_frame();
}

void Session::reset() {
  release();
  state_ = taut::initial_state(model_);
  residual_history_.clear();
  report_ = {};
  diagnostics_ = taut::compute_diagnostics(model_, state_, report_);
  if (recorder_) {  // a new take: the recording restarts at frame 0
    const std::string dir = record_dir_;
    stop_recording();
    start_recording(dir);
  }
}

std::string Session::set_solver(const std::string& name, const std::string& scheme) {
  taut::SolverDesc desc = scene_.solver;
  desc.name = name;
  desc.scheme = scheme;
  try {
    solver_ = taut::make_solver(desc, model_);
  } catch (const taut::InputError& e) {
    return e.where() + ": " + e.message();
  }
  scene_.solver = desc;
  return {};
}

void Session::set_stiffness_scale(double stretch, double bending) {
  stretch_scale_ = stretch;
  bending_scale_ = bending;
  apply_stiffness();
}

void Session::apply_stiffness() {
  const Real s = stretch_scale_, b = bending_scale_;
  auto pbd_k = [](Real k, Real scale) { return Real(1) - std::pow(Real(1) - std::clamp(k, Real(0), Real(1)), scale); };
  for (std::size_t i = 0; i < distance_compliance_.size(); ++i) {
    model_.distance.compliance[i] = distance_compliance_[i] / s;
    model_.distance.pbd_stiffness[i] = pbd_k(distance_k_[i], s);
  }
  for (std::size_t i = 0; i < bending_compliance_.size(); ++i) {
    model_.bending.compliance[i] = bending_compliance_[i] / b;
    model_.bending.pbd_stiffness[i] = pbd_k(bending_k_[i], b);
  }
  for (std::size_t i = 0; i < isometric_compliance_.size(); ++i) {
    model_.isometric_bending.compliance[i] = isometric_compliance_[i] / b;
    model_.isometric_bending.pbd_stiffness[i] = pbd_k(isometric_k_[i], b);
  }
  for (std::size_t i = 0; i < volume_compliance_.size(); ++i) model_.volume.compliance[i] = volume_compliance_[i] / s;
  for (std::size_t i = 0; i < membrane_mu_.size(); ++i) {
    model_.membranes.mu[i] = membrane_mu_[i] * s;
    model_.membranes.lambda[i] = membrane_lambda_[i] * s;
    model_.membranes.pbd_stiffness[i] = pbd_k(membrane_k_[i], s);
  }
  for (std::size_t t = 0; t < model_.tets.size(); ++t)
    for (std::size_t i = 0; i < tet_mu_[t].size(); ++i) {
      model_.tets[t].mu[i] = tet_mu_[t][i] * s;
      model_.tets[t].lambda[i] = tet_lambda_[t][i] * s;
    }
  taut::mark_changed(model_);
}

void Session::set_damping(double damping) {
  model_.damping = damping;
  taut::mark_changed(model_);
}

void Session::grab(Index particle) {
  release();
  if (particle < 0 || std::size_t(particle) >= model_.particle_count())
    throw taut::InputError("--drag", "particle " + std::to_string(particle) + " is out of range (the scene has " +
                                         std::to_string(model_.particle_count()) + " particles)");
  auto& kin = model_.kinematic;
  const auto at = std::lower_bound(kin.begin(), kin.end(), particle);
  const std::size_t k = std::size_t(at - kin.begin());
  if (at != kin.end() && *at == particle) {
    if (model_.kinematic_motion[k] >= 0) return;  // on a scene motion path: not ours to move
    grab_made_kinematic_ = false;
  } else {
    // Kinematic for the drag: the pipeline moves it on a straight line to its target in every
    // substep, and every solver treats it as a hard pin (docs/architecture.md, "State").
    model_.inverse_mass[std::size_t(particle)] = 0;
    kin.insert(at, particle);
    model_.kinematic_motion.insert(model_.kinematic_motion.begin() + std::ptrdiff_t(k), -1);
    auto& targets = state_.controls.kinematic_target;
    targets.insert(targets.begin() + std::ptrdiff_t(k), state_.position[std::size_t(particle)]);
    taut::mark_changed(model_);
    grab_made_kinematic_ = true;
  }
  grabbed_ = particle;
}

void Session::move_grab(const Vec3& target) {
  if (!grabbed_) return;
  const auto& kin = model_.kinematic;
  const std::size_t k = std::size_t(std::lower_bound(kin.begin(), kin.end(), *grabbed_) - kin.begin());
  state_.controls.kinematic_target[k] = target;
}

void Session::release() {
  if (!grabbed_) return;
  const Index p = *grabbed_;
  grabbed_.reset();
  if (!grab_made_kinematic_) return;
  auto& kin = model_.kinematic;
  const auto at = std::lower_bound(kin.begin(), kin.end(), p);
  const std::ptrdiff_t k = at - kin.begin();
  kin.erase(at);
  model_.kinematic_motion.erase(model_.kinematic_motion.begin() + k);
  state_.controls.kinematic_target.erase(state_.controls.kinematic_target.begin() + k);
  model_.inverse_mass[std::size_t(p)] = 1 / model_.mass[std::size_t(p)];
  taut::mark_changed(model_);
  grab_made_kinematic_ = false;
}

void Session::start_recording(const std::string& dir) {
  stop_recording();
  if (std::filesystem::exists(dir) && !std::filesystem::is_directory(dir))
    throw taut::InputError("--record " + dir, "exists and is not a directory");
  std::filesystem::create_directories(dir);
  // What the frames do not hold (colliders, up, dt), as taut run writes it for taut render.
  taut::io_detail::write_file_atomically(dir + "/render.json", taut::render_setup_json(taut::render_setup(scene_)));
  recorder_ = taut::make_obj_writer();
  recorder_->begin(model_, dir, scene_.dt);
  record_dir_ = dir;
  recorded_ = 0;
  record_frame();
}

void Session::stop_recording() {
  if (!recorder_) return;
  recorder_->finish(model_);
  recorder_.reset();
}

void Session::record_frame() {
  // Numbered from 0 (taut render needs frame_0000.obj), whatever frame the take starts at.
  const int frame = state_.frame;
  state_.frame = recorded_++;
  recorder_->write(model_, state_);
  state_.frame = frame;
}

}  // namespace taut_view
