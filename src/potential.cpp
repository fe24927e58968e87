// The incremental potential G of a step and its derivatives (include/taut/potential.hpp).
#include <taut/potential.hpp>

#include "elements/element_types.hpp"

#include <cmath>

namespace taut {

IncrementalPotential::IncrementalPotential(const Model& model) : model_(&model) {
  dof_.assign(model.particle_count(), -1);
  for (std::size_t i = 0; i < model.particle_count(); ++i)
    if (model.inverse_mass[i] > 0) {
      dof_[i] = Index(dofs_);
      dofs_ += 3;
    }
  y_.resize(model.particle_count());
  pin_target_ = model.pins.target;
}

void IncrementalPotential::set_step(const State& start, Real h) {
  h_ = h;
  const Real decay = std::exp(-model_->damping * h);
  for (std::size_t i = 0; i < y_.size(); ++i)
    y_[i] = dof_[i] < 0 ? start.position[i] : predicted_position(*model_, start, i, h, decay);
  pin_target_ = start.controls.pin_target.size() == model_->pins.size() ? start.controls.pin_target : model_->pins.target;
}

void IncrementalPotential::set_step(const Model& model, const StepData& data) {
  model_ = &model;
  h_ = data.h;
  std::copy(data.inertial_target.begin(), data.inertial_target.end(), y_.begin());
  std::copy(data.pin_target.begin(), data.pin_target.end(), pin_target_.begin());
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
  if (energy && !model_->colliders.empty()) {
    reason = "colliders (contacts are inequality constraints)";
    energy = false;
  }
  return energy;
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
  // Inertia.
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (dof_[i] < 0) continue;
    const Real m = model.mass[i];
    energy += Real(0.5) * m * inv_h2 * (x[i] - y_[i]).squaredNorm();
    add_grad(Index(i), m * inv_h2 * (x[i] - y_[i]));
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
  return energy;
}

}  // namespace taut
