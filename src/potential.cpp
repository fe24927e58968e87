// The incremental potential G of a step and its derivatives (include/taut/potential.hpp).
#include <taut/potential.hpp>

#include "collision/barrier.hpp"
#include "collision/body_contact.hpp"
#include "collision/contacts.hpp"
#include "elements/element_types.hpp"

#include <cmath>

namespace taut {

using collision::Mat12;
using collision::Vec12;

IncrementalPotential::IncrementalPotential(const Model& model) : model_(&model) {
  dof_.assign(model.particle_count(), -1);
  for (std::size_t i = 0; i < model.particle_count(); ++i)
    if (model.inverse_mass[i] > 0) {
      dof_[i] = Index(dofs_);
      dofs_ += 3;
    }
  y_.resize(model.particle_count());
  momentum_target_.resize(model.particle_count());
  acceleration_.assign(model.particle_count(), Vec3::Zero());
  start_.resize(model.particle_count());
  pin_target_ = model.pins.target;
  on_surface_.assign(model.particle_count(), 0);
  surface_vertex_begin_.assign(model.particle_count() + 1, 0);
  if (model.contact.enabled())
    for (Index i : model.contact.vertices) on_surface_[std::size_t(i)] = 1;
}

void IncrementalPotential::set_step(const State& start, Real h) {
  h_ = h;
  const Real decay = std::exp(-model_->damping * h);
  for (std::size_t i = 0; i < y_.size(); ++i) {
    start_[i] = start.position[i];
    if (dof_[i] < 0) {
      y_[i] = momentum_target_[i] = start.position[i];
      acceleration_[i].setZero();
      continue;
    }
    y_[i] = predicted_position(*model_, start, i, h, decay);
    acceleration_[i] = model_->gravity;
    if (!start.controls.external_force.empty()) acceleration_[i] += model_->inverse_mass[i] * start.controls.external_force[i];
    momentum_target_[i] = start.position[i] + h * decay * start.velocity[i];
  }
  pin_target_ = start.controls.pin_target.size() == model_->pins.size() ? start.controls.pin_target : model_->pins.target;
  if (model_->contact.enabled()) {
    // The collide stage's pairs between bodies for this step alone (a fresh detection).
    if (!body_scratch_) body_scratch_ = std::make_shared<collision::BodyContactScratch>();
    collision::collide_bodies(*model_, start.position, y_, *body_scratch_, surface_candidates_, 1, h, true);
    set_surface_contacts(*model_, start.position, surface_candidates_);
  }
  if (model_->colliders.empty()) return;
  // The collide stage's candidates for this step, with the energy-based solvers' reach.
  collision::collide(*model_, start.position, y_, start.time + h, h, poses_, candidates_, contact_reach(*model_));
  set_contacts(*model_, start.position, candidates_, poses_);
}

void IncrementalPotential::set_step(const Model& model, const StepData& data) {
  model_ = &model;
  h_ = data.h;
  std::copy(data.inertial_target.begin(), data.inertial_target.end(), y_.begin());
  std::copy(data.pin_target.begin(), data.pin_target.end(), pin_target_.begin());
  std::copy(data.start_position.begin(), data.start_position.end(), start_.begin());
  // x^ = y - h^2 a: its round-off (eps |y|) is one fixed shift of the step's potential, a force
  // error of eps m |y| / h^2 <= eps m (|x_n| / h^2 + |v| / h + |a|), far below the load m |a|.
  for (std::size_t i = 0; i < y_.size(); ++i) {
    acceleration_[i] = dof_[i] < 0 ? Vec3::Zero() : data.acceleration[i];
    momentum_target_[i] = y_[i] - (h_ * h_) * acceleration_[i];
  }
  if (!model.colliders.empty()) set_contacts(model, data.start_position, data.contacts, data.collider_pose);
  if (model.contact.enabled()) set_surface_contacts(model, data.start_position, data.surface_contacts);
}

// The barrier pairs between bodies, lagged at x_n (IPC sec. 5.1). The collide stage lists every
// pair whose straight path x_n -> y comes within thickness + radii + thickness of each other
// (src/collision/body_contact.hpp: comes_within leaves out no pair whose path comes that close);
// so while every surface particle stays within thickness / 2
// of its path (its zone, kept by max_step), a pair left out stays beyond thickness + radii, where
// its barrier is zero. A pair already touching at x_n (d <= 0: a start that overlaps) has no
// finite barrier and is left out. kappa: solver.barrier_stiffness, else the pair's mean free
// particle mass over h^2 (the inertia term's own stiffness, as for colliders: a resting pair
// then sits where -b'(d) = g h^2 whatever its mass, and the Newton system keeps its scale).
void IncrementalPotential::redetect_surface(const std::vector<Vec3>& x) {
  if (!model_->contact.enabled()) return;
  if (!body_scratch_) body_scratch_ = std::make_shared<collision::BodyContactScratch>();
  collision::collide_bodies(*model_, start_, x, *body_scratch_, surface_candidates_, 1, h_, true);
  std::vector<SurfaceContact> candidates;
  candidates.swap(surface_candidates_);
  set_surface_contacts(*model_, start_, candidates);
  candidates.swap(surface_candidates_);
  std::copy(x.begin(), x.end(), zone_end_.begin());
}

void IncrementalPotential::set_surface_contacts(const Model& model, const std::vector<Vec3>& start,
                                                const std::vector<SurfaceContact>& candidates) {
  const ContactSurface& surface = model.contact;
  surface_pairs_.clear();
  zone_end_ = y_;
  for (const SurfaceContact& c : candidates) {
    Real mass = 0;
    int free = 0;
    std::array<Vec3, 4> x0;
    for (std::size_t k = 0; k < 4; ++k) {
      const std::size_t i = std::size_t(c.particles[k]);
      x0[k] = start[i];
      if (dof_[i] >= 0) {
        mass += model.mass[i];
        ++free;
      }
    }
    if (free == 0) continue;
    const Real kappa = model.barrier.stiffness > 0 ? model.barrier.stiffness : mass / free / (h_ * h_);
    Real d0;
    const SurfaceBarrierPair pair = collision::lag_surface_pair(c, surface.thickness, kappa, surface.friction, x0, d0);
    if (d0 > 0) surface_pairs_.push_back(pair);
  }
  // Particle -> pairs (CSR), the arrays keeping their capacity from step to step: counts summed
  // to each particle's end, then filled backwards (each entry at --end), which leaves begin[i]
  // at the particle's start and its pairs in the collide stage's order.
  const std::size_t n = model.particle_count();
  surface_vertex_begin_.assign(n + 1, 0);
  for (const SurfaceBarrierPair& p : surface_pairs_)
    for (Index i : p.particles) ++surface_vertex_begin_[std::size_t(i)];
  for (std::size_t i = 1; i <= n; ++i) surface_vertex_begin_[i] += surface_vertex_begin_[i - 1];
  surface_vertex_pair_.resize(std::size_t(surface_vertex_begin_[n]));
  surface_vertex_slot_.resize(std::size_t(surface_vertex_begin_[n]));
  for (std::size_t k = surface_pairs_.size(); k-- > 0;)
    for (std::size_t a = 4; a-- > 0;) {
      const std::size_t e = std::size_t(--surface_vertex_begin_[std::size_t(surface_pairs_[k].particles[a])]);
      surface_vertex_pair_[e] = Index(k);
      surface_vertex_slot_[e] = std::uint8_t(a);
    }
  // The Hessian's pattern holds every pair's 16 blocks: a new revision when the pairs' particles change.
  bool same = pattern_pairs_.size() == surface_pairs_.size();
  for (std::size_t k = 0; same && k < surface_pairs_.size(); ++k) same = pattern_pairs_[k] == surface_pairs_[k].particles;
  if (!same) {
    pattern_pairs_.resize(surface_pairs_.size());
    for (std::size_t k = 0; k < surface_pairs_.size(); ++k) pattern_pairs_[k] = surface_pairs_[k].particles;
    ++pattern_revision_;
  }
}

namespace {
// Distance from p to the segment a-b.
Real distance_to_path(const Vec3& p, const Vec3& a, const Vec3& b) {
  const Vec3 e = b - a;
  const Real ee = e.squaredNorm();
  const Real t = ee > 0 ? std::clamp((p - a).dot(e) / ee, Real(0), Real(1)) : Real(0);
  return (p - (a + t * e)).norm();
}
}  // namespace

bool IncrementalPotential::surface_feasible(const std::vector<Vec3>& x) const {
  if (!model_->contact.enabled()) return true;
  const Real zone = model_->contact.thickness / 2;
  for (std::size_t i = 0; i < x.size(); ++i)
    if (on_surface_[i] && dof_[i] >= 0 && distance_to_path(x[i], start_[i], zone_end_[i]) > zone) return false;
  for (const SurfaceBarrierPair& p : surface_pairs_) {
    const auto& q = p.particles;
    if (!(collision::surface_pair_distance(p, {x[std::size_t(q[0])], x[std::size_t(q[1])], x[std::size_t(q[2])],
                                               x[std::size_t(q[3])]}) > 0))
      return false;
  }
  return true;
}

// The largest s in [0, t] with x_i + s dx inside particle i's zone (x_i inside): t where
// x_i + t dx is inside; else by bisection, the distance to the path being convex along the step.
Real IncrementalPotential::zone_step(std::size_t i, const Vec3& xi, const Vec3& dx, Real t) const {
  const Real zone = model_->contact.thickness / 2;
  if (distance_to_path(xi + t * dx, start_[i], zone_end_[i]) <= zone) return t;
  Real lo = 0, hi = t;  // inside at lo, outside at hi
  for (int k = 0; k < 50 && hi - lo > 1e-12 * t; ++k) {
    const Real mid = (lo + hi) / 2;
    (distance_to_path(xi + mid * dx, start_[i], zone_end_[i]) <= zone ? lo : hi) = mid;
  }
  return lo;
}

Real IncrementalPotential::max_surface_vertex_step(Index i, const std::vector<Vec3>& x, const Vec3& dx,
                                                   bool& zone_reached) const {
  const std::size_t v = std::size_t(i);
  if (!on_surface_[v] || dof_[v] < 0 || dx.squaredNorm() == 0) return 1;
  Real t = zone_step(v, x[v], dx, 1);
  if (t < 1) zone_reached = true;
  const Real len = dx.norm();
  for (Index e = surface_vertex_begin_[v]; e < surface_vertex_begin_[v + 1]; ++e) {
    const SurfaceBarrierPair& p = surface_pairs_[std::size_t(surface_vertex_pair_[std::size_t(e)])];
    std::array<Vec3, 4> xp, dp;
    for (std::size_t k = 0; k < 4; ++k) {
      xp[k] = x[std::size_t(p.particles[k])];
      dp[k] = Vec3::Zero();
    }
    dp[surface_vertex_slot_[std::size_t(e)]] = dx;
    const Real d0 = collision::surface_pair_distance(p, xp);
    if (!(d0 > 0) || Real(0.9) * d0 >= len * t) continue;  // cannot come within d0 / 10
    t = std::min(t, collision::surface_time_of_impact(p, xp, dp, Real(0.1) * d0));
  }
  return t;
}

Real IncrementalPotential::surface_vertex_terms(Index i, const std::vector<Vec3>& x, Vec3* grad, Mat3* hess) const {
  if (grad) grad->setZero();
  if (hess) hess->setZero();
  const std::size_t v = std::size_t(i);
  if (surface_vertex_begin_[v] == surface_vertex_begin_[v + 1]) return 0;
  const Real dhat = model_->contact.thickness, slip = model_->barrier.friction_velocity * h_;
  Real energy = 0;
  Vec3 g;
  Mat3 H;
  Mat3 block = Mat3::Zero();
  for (Index e = surface_vertex_begin_[v]; e < surface_vertex_begin_[v + 1]; ++e) {
    const SurfaceBarrierPair& p = surface_pairs_[std::size_t(surface_vertex_pair_[std::size_t(e)])];
    const int a = surface_vertex_slot_[std::size_t(e)];
    std::array<Vec3, 4> xp, x0;
    for (std::size_t k = 0; k < 4; ++k) {
      xp[k] = x[std::size_t(p.particles[k])];
      x0[k] = start_[std::size_t(p.particles[k])];
    }
    // The unprojected (a, a) block of the pair's Hessian, the sum projected below.
    energy += collision::surface_pair_vertex_terms(p, dhat, slip, xp, x0, a, grad ? &g : nullptr, hess ? &H : nullptr);
    if (!std::isfinite(energy)) return energy;  // touching: no finite derivatives
    if (grad) *grad += g;
    if (hess) block += H;
  }
  if (hess) *hess = elements::project_psd(block);
  return energy;
}

// The step's bound for contact between bodies: each surface particle kept in its zone (the
// distance to its path is convex along the step, so the largest t inside is found by
// bisection), then each pair's distance kept above a tenth of its value at x (as for colliders).
Real IncrementalPotential::max_surface_step(const std::vector<Vec3>& x, const Eigen::VectorXd& d, Real t) const {
  auto step_of = [&](std::size_t i) -> Vec3 { return dof_[i] < 0 ? Vec3::Zero() : Vec3(d.segment<3>(dof_[i])); };
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (!on_surface_[i] || dof_[i] < 0) continue;
    const Real ti = zone_step(i, x[i], step_of(i), t);
    if (ti < t) {
      t = ti;
      zone_reached_ = true;
    }
  }
  for (const SurfaceBarrierPair& p : surface_pairs_) {
    std::array<Vec3, 4> xp, dp;
    Real most = 0;
    for (std::size_t k = 0; k < 4; ++k) {
      const std::size_t i = std::size_t(p.particles[k]);
      xp[k] = x[i];
      dp[k] = step_of(i);
      most = std::max(most, dp[k].norm());
    }
    const Real d0 = collision::surface_pair_distance(p, xp);
    if (!(d0 > 0) || Real(0.9) * d0 >= 2 * most * t) continue;  // cannot come within d0 / 10
    t = std::min(t, collision::surface_time_of_impact(p, xp, dp, Real(0.1) * d0));
  }
  return t;
}

// The barrier pairs of the step with their lagged friction (IPC sec. 5.1: normal force and
// tangent basis from x_n), and each particle's zone: a pair the collide stage left out has
// d(y) > |y - x_n| + longest edge + 2 dhat (contact_reach), and d is 1-Lipschitz, so it stays
// beyond dhat while |x - y| <= |y - x_n| + longest edge + dhat.
void IncrementalPotential::set_contacts(const Model& model, const std::vector<Vec3>& start,
                                        const std::vector<Contact>& candidates, const std::vector<ColliderPose>& poses) {
  const std::size_t n = model.particle_count();
  const Real dhat = model.barrier.distance;
  if (&poses != &poses_) poses_ = poses;
  if (&start != &start_) std::copy(start.begin(), start.end(), start_.begin());
  pairs_.clear();
  contact_begin_.assign(n + 1, 0);
  zone_.resize(n);
  for (std::size_t i = 0; i < n; ++i)
    zone_[i] = (y_[i] - start[i]).norm() + model.longest_rest_edge + dhat;
  for (const Contact& c : candidates) {
    const Real kappa = model.barrier.stiffness > 0 ? model.barrier.stiffness : model.mass[std::size_t(c.particle)] / (h_ * h_);
    Real d0;
    pairs_.push_back(collision::lag_pair(c.particle, c.collider, model.colliders[c.collider], poses_[c.collider], kappa,
                                         dhat, start[std::size_t(c.particle)], d0));
    ++contact_begin_[std::size_t(c.particle) + 1];
  }
  for (std::size_t i = 0; i < n; ++i) contact_begin_[i + 1] += contact_begin_[i];
}

Real IncrementalPotential::contact_vertex_terms(Index i, const Vec3& xi, Vec3* grad, Mat3* hess, bool psd) const {
  Real energy = 0;
  if (grad) grad->setZero();
  if (hess) hess->setZero();
  if (pairs_.empty()) return 0;
  const Real dhat = model_->barrier.distance, slip = model_->barrier.friction_velocity * h_;
  for (Index k = contact_begin_[std::size_t(i)]; k < contact_begin_[std::size_t(i) + 1]; ++k) {
    const BarrierPair& p = pairs_[std::size_t(k)];
    Vec3 g;
    Mat3 H;
    energy += collision::pair_terms(p, model_->colliders[p.collider], poses_[p.collider], dhat, slip, xi, grad ? &g : nullptr,
                                    hess ? &H : nullptr, psd);
    if (grad) *grad += g;
    if (hess) *hess += H;
  }
  return energy;
}

bool IncrementalPotential::vertex_feasible(Index i, const Vec3& xi) const {
  if (pairs_.empty() && zone_.empty()) return true;
  if (dof_[std::size_t(i)] >= 0 && !zone_.empty() && (xi - y_[std::size_t(i)]).norm() > zone_[std::size_t(i)]) return false;
  if (pairs_.empty()) return true;
  for (Index k = contact_begin_[std::size_t(i)]; k < contact_begin_[std::size_t(i) + 1]; ++k) {
    const BarrierPair& p = pairs_[std::size_t(k)];
    Vec3 n;
    if (!(collision::pair_distance(p, model_->colliders[p.collider], poses_[p.collider], xi, n) > 0)) return false;
  }
  return true;
}

bool IncrementalPotential::feasible(const std::vector<Vec3>& x) const {
  if (!surface_feasible(x)) return false;
  if (model_->colliders.empty()) return true;
  for (std::size_t i = 0; i < x.size(); ++i)
    if (dof_[i] >= 0 && !vertex_feasible(Index(i), x[i])) return false;
  return true;
}

bool IncrementalPotential::reachable(const std::vector<Vec3>& x, const std::vector<Vec3>& to, Eigen::VectorXd& d) const {
  d.resize(dofs_);
  for (std::size_t i = 0; i < x.size(); ++i)
    if (dof_[i] >= 0) d.segment<3>(dof_[i]) = to[i] - x[i];
  return feasible(to) && max_step(x, d) >= 1;
}

int IncrementalPotential::make_feasible(std::vector<Vec3>& x) {
  int moved = 0;
  const Real dhat = model_->barrier.distance;
  for (const BarrierPair& p : pairs_) {
    Vec3& xi = x[std::size_t(p.particle)];
    Vec3 n;
    const Real d = collision::pair_distance(p, model_->colliders[p.collider], poses_[p.collider], xi, n);
    if (d > 0) continue;
    xi += (dhat / 2 - (std::isfinite(d) ? d : Real(0))) * n;
    // The zone grows to hold the moved start (the collider, not the solver, carried it there).
    Real& z = zone_[std::size_t(p.particle)];
    z = std::max(z, (xi - y_[std::size_t(p.particle)]).norm() + dhat);
    ++moved;
  }
  return moved;
}

Real IncrementalPotential::max_vertex_step(Index i, const Vec3& xi, const Vec3& dx) const {
  if (model_->colliders.empty() || dof_[std::size_t(i)] < 0) return 1;
  const Real dd = dx.squaredNorm();
  if (dd == 0) return 1;
  Real t = 1;
  // The zone: |w + t dx| <= z with w = x - y (|w| <= z): the positive root.
  {
    const Vec3 w = xi - y_[std::size_t(i)];
    const Real z = zone_[std::size_t(i)];
    const Real b = w.dot(dx), k = w.squaredNorm() - z * z;
    if ((xi + dx - y_[std::size_t(i)]).norm() > z) t = k >= 0 ? 0 : -k / (b + std::sqrt(b * b - dd * k));
  }
  const Real len = std::sqrt(dd);
  for (Index k = contact_begin_[std::size_t(i)]; k < contact_begin_[std::size_t(i) + 1]; ++k) {
    const BarrierPair& p = pairs_[std::size_t(k)];
    const Collider& c = model_->colliders[p.collider];
    const ColliderPose& pose = poses_[p.collider];
    Vec3 n;
    const Real d0 = collision::pair_distance(p, c, pose, xi, n);
    if (!(d0 > 0) || Real(0.9) * d0 >= t * len) continue;  // cannot come within d0 / 10
    const Vec3 q = collision::defined_position(c, pose, xi);
    const Vec3 dq = pose.moving ? Vec3(pose.rotation.transpose() * dx) : dx;
    t = std::min(t, collision::time_of_impact(c, q, dq, c.margin + Real(0.1) * d0, &p.anchor, collision::pose_surface(pose)));
  }
  return t;
}

Real IncrementalPotential::max_step(const std::vector<Vec3>& x, const Eigen::VectorXd& d) const {
  Real t = 1;
  if (!model_->colliders.empty())
    for (std::size_t i = 0; i < x.size(); ++i)
      if (dof_[i] >= 0) t = std::min(t, max_vertex_step(Index(i), x[i], d.segment<3>(dof_[i])));
  zone_reached_ = false;
  if (model_->contact.enabled() && t > 0) t = max_surface_step(x, d, t);
  return t;
}

bool IncrementalPotential::is_energy(std::string& reason) const {
  bool energy = true;
  elements::for_each_element_type([&]<class E>() {
    if constexpr (E::constraint_reason != nullptr) {
      if (!energy) return;
      elements::for_each_element_of<E>(*model_, [&](const auto& batch, std::size_t, Index j) {
        if (energy && !E::in_energy(batch, j)) {
          reason = E::constraint_reason;
          energy = false;
        }
      });
    }
  });
  return energy;
}

Real IncrementalPotential::load_norm() const {
  Real s = 0;
  for (std::size_t i = 0; i < acceleration_.size(); ++i)
    if (dof_[i] >= 0) s += (model_->mass[i] * acceleration_[i]).squaredNorm();
  return std::sqrt(s);
}

Real IncrementalPotential::value(const std::vector<Vec3>& x) const { return assemble(x, nullptr, nullptr); }
Real IncrementalPotential::gradient(const std::vector<Vec3>& x, Eigen::VectorXd& g) const { return assemble(x, &g, nullptr); }
Real IncrementalPotential::hessian(const std::vector<Vec3>& x, Eigen::VectorXd& g,
                                   std::vector<Eigen::Triplet<Real>>& triplets) const {
  return assemble(x, &g, &triplets);
}
Real IncrementalPotential::gradient_norm(const std::vector<Vec3>& x) const {
  Eigen::VectorXd g;
  assemble(x, &g, nullptr);
  return g.norm();
}

// Compliance-0 elements are constraints, not energies (newton's SQP, src/solvers/hard_constraints).
template <class F>
void IncrementalPotential::for_each_element(F&& f) const {
  elements::for_each_element_type([&]<class E>() {
    if constexpr (E::has_energy)
      elements::for_each_element_of<E>(*model_, [&](const auto& batch, std::size_t b, Index j) {
        if (E::in_energy(batch, j)) f(ElementRef{E::kind, std::uint32_t(b), j});
      });
  });
}

std::vector<ElementRef> IncrementalPotential::elements() const {
  std::vector<ElementRef> e;
  for_each_element([&](ElementRef r) { e.push_back(r); });
  return e;
}

int IncrementalPotential::element_particles(ElementRef e, Index* p) const {
  int n = 0;
  elements::with_element_type(e.kind, [&]<class E>() {
    const auto q = E::particles(E::batches(*model_)[e.batch], e.index);
    for (std::size_t k = 0; k < q.size(); ++k) p[k] = q[k];
    n = int(q.size());
  });
  return n;
}

Real IncrementalPotential::element_energy(ElementRef e, const std::vector<Vec3>& x) const {
  return element_terms(e, x, nullptr, nullptr);
}

Real IncrementalPotential::element_terms(ElementRef e, const std::vector<Vec3>& x, Vec3* grad, Mat3* hess,
                                         bool psd) const {
  Real energy = 0;
  const elements::ElementContext context{pin_target_.data()};
  elements::with_element_type(e.kind, [&]<class E>() {
    if constexpr (E::has_energy) {
      const auto& batch = E::batches(*model_)[e.batch];
      energy = E::energy_terms(batch, e.index, elements::gather(x, E::particles(batch, e.index)), context, grad, hess, psd);
    }
  });
  return energy;
}

void IncrementalPotential::vertex_terms(ElementRef e, int local, const std::vector<Vec3>& x, Vec3& grad,
                                        Mat3& hess) const {
  const elements::ElementContext context{pin_target_.data()};
  bool done = false;
  elements::with_element_type(e.kind, [&]<class E>() {
    if constexpr (requires { &E::vertex_terms; }) {
      const auto& batch = E::batches(*model_)[e.batch];
      E::vertex_terms(batch, e.index, elements::gather(x, E::particles(batch, e.index)), context, local, grad, hess);
      done = true;
    }
  });
  if (done) return;
  // The other elements are cheap: their full pieces, one row of blocks kept.
  Vec3 g[4];
  Mat3 H[16];
  Index particles[4];
  element_terms(e, x, g, H);
  const int n = element_particles(e, particles);
  grad = g[local];
  hess = H[local * n + local];
}

Real IncrementalPotential::assemble(const std::vector<Vec3>& x, Eigen::VectorXd* gp,
                                   std::vector<Eigen::Triplet<Real>>* triplets) const {
  const Model& model = *model_;
  const bool hessian = triplets != nullptr;
  if (gp) gp->setZero(dofs_);
  if (hessian) triplets->clear();
  Real energy = 0;
  const Real inv_h2 = 1 / (h_ * h_);
  auto add_grad = [&](Index particle, const Vec3& v) {
    if (gp && dof_[particle] >= 0) gp->segment<3>(dof_[particle]) += v;
  };
  auto add_block = [&](Index a, Index b, const Mat3& K) {
    if (dof_[a] < 0 || dof_[b] < 0) return;
    // Every entry, zeros included: the sparsity pattern must not change between iterations,
    // since it is analysed once.
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) triplets->emplace_back(dof_[a] + r, dof_[b] + c, K(r, c));
  };
  // Inertia, without the constant h^2 |a|_M^2 / 2 (the header): 1/(2 h^2) |u|_M^2 - (M a).u,
  // u = x - x^. Static: the load's potential -(M a - b).(x - x_n) alone; the zero block keeps
  // the sparsity pattern (and the contact blocks' place in it).
  for (std::size_t i = 0; i < x.size(); ++i) {
    const Index k = dof_[i];
    if (k < 0) continue;
    const Real m = model.mass[i];
    if (static_) {
      Vec3 f = m * acceleration_[i];
      if (load_offset_) f -= load_offset_->segment<3>(k);
      energy -= f.dot(x[i] - start_[i]);
      add_grad(Index(i), -f);
      if (hessian) add_block(Index(i), Index(i), Mat3::Zero());
      continue;
    }
    const Vec3 u = x[i] - momentum_target_[i], f = m * acceleration_[i];
    energy += Real(0.5) * m * inv_h2 * u.squaredNorm() - f.dot(u);
    add_grad(Index(i), m * inv_h2 * u - f);
    if (hessian) add_block(Index(i), Index(i), m * inv_h2 * Mat3::Identity());
  }
  // Every element through its pieces (element_terms).
  auto add = [&](ElementRef e) {
    Index p[4];
    Vec3 ge[4];
    Mat3 He[16];
    const int n = element_particles(e, p);
    energy += element_terms(e, x, gp ? ge : nullptr, hessian ? He : nullptr);
    if (gp)
      for (int a = 0; a < n; ++a) add_grad(p[a], ge[a]);
    if (hessian)
      for (int a = 0; a < n; ++a)
        for (int b = 0; b < n; ++b) add_block(p[a], p[b], He[a * n + b]);
  };
  for_each_element(add);
  return add_contact_terms(x, gp, triplets, energy);
}

Real IncrementalPotential::contact_terms(const std::vector<Vec3>& x, Eigen::VectorXd* g,
                                        std::vector<Eigen::Triplet<Real>>* triplets) const {
  return add_contact_terms(x, g, triplets, 0);
}

// `energy` plus the contact terms, summed in assemble's order (newton's G keeps its bits).
Real IncrementalPotential::add_contact_terms(const std::vector<Vec3>& x, Eigen::VectorXd* gp,
                                            std::vector<Eigen::Triplet<Real>>* triplets, Real energy) const {
  const Model& model = *model_;
  const bool hessian = triplets != nullptr;
  auto add_grad = [&](Index particle, const Vec3& v) {
    if (gp && dof_[particle] >= 0) gp->segment<3>(dof_[particle]) += v;
  };
  auto add_block = [&](Index a, Index b, const Mat3& K) {
    if (dof_[a] < 0 || dof_[b] < 0) return;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) triplets->emplace_back(dof_[a] + r, dof_[b] + c, K(r, c));
  };
  // Contacts: each pair's barrier and lagged friction on its particle's diagonal block (already
  // in the pattern through the inertia block).
  if (!pairs_.empty()) {
    const Real dhat = model.barrier.distance, slip = model.barrier.friction_velocity * h_;
    for (const BarrierPair& p : pairs_) {
      Vec3 g;
      Mat3 H;
      energy += collision::pair_terms(p, model.colliders[p.collider], poses_[p.collider], dhat, slip, x[std::size_t(p.particle)],
                                      gp ? &g : nullptr, hessian ? &H : nullptr, true);
      if (gp) add_grad(p.particle, g);
      if (hessian) add_block(p.particle, p.particle, H);
    }
  }
  // Contact between bodies: each pair's 16 blocks, zeros included while it is inactive (the
  // pattern of the step, pattern_revision).
  if (model.contact.enabled()) {
    const Real dhat = model.contact.thickness, slip = model.barrier.friction_velocity * h_;
    for (const SurfaceBarrierPair& p : surface_pairs_) {
      std::array<Vec3, 4> xp, x0;
      for (std::size_t k = 0; k < 4; ++k) {
        xp[k] = x[std::size_t(p.particles[k])];
        x0[k] = start_[std::size_t(p.particles[k])];
      }
      Vec12 g;
      Mat12 H;
      energy += collision::surface_pair_terms(p, dhat, slip, xp, x0, gp ? &g : nullptr, hessian ? &H : nullptr, true);
      if (gp)
        for (int a = 0; a < 4; ++a) add_grad(p.particles[std::size_t(a)], g.segment<3>(3 * a));
      if (hessian)
        for (int a = 0; a < 4; ++a)
          for (int b = 0; b < 4; ++b) add_block(p.particles[std::size_t(a)], p.particles[std::size_t(b)], H.block<3, 3>(3 * a, 3 * b));
    }
  }
  return energy;
}

}  // namespace taut
