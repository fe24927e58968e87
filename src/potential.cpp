// The incremental potential G of a step and its derivatives (include/taut/potential.hpp).
#include <taut/potential.hpp>

#include "elements/bending.hpp"
#include "elements/distance.hpp"
#include "elements/membrane.hpp"
#include "elements/tet.hpp"
#include "elements/tet_constraints.hpp"

#include <cmath>

namespace taut {

using elements::Bending;
using elements::Distance;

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
  for (Real a : model_->distance.compliance)
    if (a == 0) { reason = "inextensible (hard) stretch constraints: give stretch_compliance > 0 or young"; return false; }
  for (Real a : model_->bending.compliance)
    if (a == 0) { reason = "hard bending constraints"; return false; }
  for (Real a : model_->volume.compliance)
    if (a == 0) { reason = "hard volume constraints (volume_compliance 0)"; return false; }
  if (!model_->colliders.empty()) { reason = "colliders (contacts are inequality constraints)"; return false; }
  if (model_->tethers.size() > 0) { reason = "tethers (long-range attachments are inequality constraints)"; return false; }
  return true;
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
  const Model& m = *model_;
  for (std::size_t j = 0; j < m.distance.size(); ++j)
    if (m.distance.compliance[j] != 0) f(ElementRef{ElementKind::spring, 0, Index(j)});
  for (std::size_t j = 0; j < m.bending.size(); ++j)
    if (m.bending.compliance[j] != 0) f(ElementRef{ElementKind::bending, 0, Index(j)});
  for (std::size_t j = 0; j < m.pins.size(); ++j) f(ElementRef{ElementKind::pin, 0, Index(j)});
  for (std::size_t j = 0; j < m.membranes.size(); ++j) f(ElementRef{ElementKind::membrane, 0, Index(j)});
  for (std::size_t b = 0; b < m.tets.size(); ++b)
    for (std::size_t j = 0; j < m.tets[b].size(); ++j) f(ElementRef{ElementKind::tet, std::uint32_t(b), Index(j)});
  for (std::size_t j = 0; j < m.volume.size(); ++j)
    if (m.volume.compliance[j] != 0) f(ElementRef{ElementKind::volume, 0, Index(j)});
}

std::vector<ElementRef> IncrementalPotential::elements() const {
  std::vector<ElementRef> e;
  for_each_element([&](ElementRef r) { e.push_back(r); });
  return e;
}

int IncrementalPotential::element_particles(ElementRef e, Index* p) const {
  auto copy = [&](const auto& a) {
    for (std::size_t k = 0; k < a.size(); ++k) p[k] = a[k];
    return int(a.size());
  };
  switch (e.kind) {
    case ElementKind::spring: return copy(model_->distance.particles[e.index]);
    case ElementKind::bending: return copy(model_->bending.particles[e.index]);
    case ElementKind::pin: p[0] = model_->pins.particle[e.index]; return 1;
    case ElementKind::membrane: return copy(model_->membranes.particles[e.index]);
    case ElementKind::tet: return copy(model_->tets[e.batch].particles[e.index]);
    case ElementKind::volume: return copy(model_->volume.particles[e.index]);
  }
  return 0;
}

namespace {

// Calls f(material tag) for a tet batch's material.
template <class F>
decltype(auto) with_material(SolidMaterial m, F&& f) {
  switch (m) {
    case SolidMaterial::stvk: return f(elements::StVK{});
    case SolidMaterial::neo_hookean: return f(elements::NeoHookean{});
    case SolidMaterial::corotated: break;
  }
  return f(elements::Corotated{});
}

}  // namespace

Real IncrementalPotential::element_energy(ElementRef e, const std::vector<Vec3>& x) const {
  return element_terms(e, x, nullptr, nullptr);
}

Real IncrementalPotential::element_terms(ElementRef e, const std::vector<Vec3>& x, Vec3* grad, Mat3* hess,
                                         bool psd) const {
  const Model& model = *model_;
  const Index j = e.index;
  switch (e.kind) {
    case ElementKind::spring: {
      const auto& d = model.distance;
      const Index a = d.particles[j][0], b = d.particles[j][1];
      const Real alpha = d.compliance[j];
      const Real c = Distance::value(x[a], x[b], d.rest_length[j]);
      if (grad) {
        Distance::gradient(x[a], x[b], grad[0], grad[1]);
        grad[0] *= c / alpha;
        grad[1] *= c / alpha;
      }
      if (hess) {
        const Mat3 K = Distance::hessian_block(x[a], x[b], d.rest_length[j], alpha, psd);
        hess[0] = hess[3] = K;
        hess[1] = hess[2] = -K;
      }
      return c * c / (2 * alpha);
    }
    case ElementKind::bending: {
      // Exact gradient, Gauss-Newton Hessian (1/alpha) grad theta grad theta^T (PSD).
      const auto& bb = model.bending;
      const auto& p = bb.particles[j];
      const Real c = Bending::value(x[p[0]], x[p[1]], x[p[2]], x[p[3]], bb.rest_angle[j]);
      const Real k = 1 / bb.compliance[j];
      if (grad || hess) {
        Vec3 gr[4];
        Bending::gradient(x[p[0]], x[p[1]], x[p[2]], x[p[3]], gr[0], gr[1], gr[2], gr[3]);
        for (int a = 0; a < 4; ++a) {
          if (grad) grad[a] = k * c * gr[a];
          if (hess)
            for (int b = 0; b < 4; ++b) hess[4 * a + b] = k * gr[a] * gr[b].transpose();
        }
      }
      return Real(0.5) * k * c * c;
    }
    case ElementKind::pin: {
      const Index i = model.pins.particle[j];
      const Real k = 1 / model.pins.compliance[j];
      const Vec3 c = x[i] - pin_target_[j];
      if (grad) grad[0] = k * c;
      if (hess) hess[0] = k * Mat3::Identity();
      return Real(0.5) * k * c.squaredNorm();
    }
    case ElementKind::membrane: {
      // A t psi(F) of the plane-stress StVK membrane, its gradient and (PSD-projected) Hessian.
      const auto& mb = model.membranes;
      const auto& p = mb.particles[j];
      const std::array<Vec3, 3> xe{x[p[0]], x[p[1]], x[p[2]]};
      const elements::Mat2 B = elements::Membrane::rest_matrix(mb.rest_inverse[j]);
      const elements::Lame l{mb.mu[j], mb.lambda[j]};
      if (grad) {
        const elements::Vec9 ge = elements::Membrane::gradient(xe, B, mb.measure[j], l);
        for (int a = 0; a < 3; ++a) grad[a] = ge.segment<3>(3 * a);
      }
      if (hess) {
        elements::Mat9 He = elements::Membrane::hessian(xe, B, mb.measure[j], l);
        if (psd) He = elements::project_psd(He);
        for (int a = 0; a < 3; ++a)
          for (int b = 0; b < 3; ++b) hess[3 * a + b] = He.block<3, 3>(3 * a, 3 * b);
      }
      return elements::Membrane::energy(xe, B, mb.measure[j], l);
    }
    case ElementKind::tet: {
      // V psi(F), its gradient and the (PSD-projected) Hessian of its material.
      const auto& t = model.tets[e.batch];
      const auto& p = t.particles[j];
      const std::array<Vec3, 4> xe{x[p[0]], x[p[1]], x[p[2]], x[p[3]]};
      const elements::Lame l{t.mu[j], t.lambda[j]};
      return with_material(t.material, [&](auto material) {
        using M = elements::TetElement<decltype(material)>;
        if (grad) {
          const elements::Vec12 ge = M::gradient(xe, t.rest_inverse[j], t.rest_volume[j], l);
          for (int a = 0; a < 4; ++a) grad[a] = ge.segment<3>(3 * a);
        }
        if (hess) {
          elements::Mat12 He = M::hessian(xe, t.rest_inverse[j], t.rest_volume[j], l);
          if (psd) He = elements::project_psd(He);
          for (int a = 0; a < 4; ++a)
            for (int b = 0; b < 4; ++b) hess[4 * a + b] = He.block<3, 3>(3 * a, 3 * b);
        }
        return M::energy(xe, t.rest_inverse[j], t.rest_volume[j], l);
      });
    }
    case ElementKind::volume: {
      // Compliant volume constraint: exact gradient, Gauss-Newton Hessian.
      const auto& v = model.volume;
      const auto& p = v.particles[j];
      const Mat3 F = elements::deformation_gradient({x[p[0]], x[p[1]], x[p[2]], x[p[3]]}, v.rest_inverse[j]);
      const Real c = F.determinant() - 1, k = 1 / v.compliance[j];
      if (grad || hess) {
        const Mat3 C = elements::cofactor(F);
        const auto b = elements::shape_gradients(v.rest_inverse[j]);
        Vec3 gr[4];
        for (int a = 0; a < 4; ++a) gr[a] = C * b[a];
        for (int a = 0; a < 4; ++a) {
          if (grad) grad[a] = k * c * gr[a];
          if (hess)
            for (int b2 = 0; b2 < 4; ++b2) hess[4 * a + b2] = k * gr[a] * gr[b2].transpose();
        }
      }
      return Real(0.5) * k * c * c;
    }
  }
  return 0;
}

void IncrementalPotential::vertex_terms(ElementRef e, int local, const std::vector<Vec3>& x, Vec3& grad,
                                        Mat3& hess) const {
  if (e.kind == ElementKind::tet) {
    // The exact 3 x 3 block (3 stress differentials, not 12) clamped to PSD.
    const auto& t = model_->tets[e.batch];
    const Index j = e.index;
    const auto& p = t.particles[j];
    const std::array<Vec3, 4> xe{x[p[0]], x[p[1]], x[p[2]], x[p[3]]};
    const elements::Lame l{t.mu[j], t.lambda[j]};
    with_material(t.material, [&](auto material) {
      using M = elements::TetElement<decltype(material)>;
      const Mat3 F = elements::deformation_gradient(xe, t.rest_inverse[j]);
      grad = t.rest_volume[j] * (decltype(material)::stress(F, l) * elements::shape_gradients(t.rest_inverse[j])[local]);
      hess = elements::project_psd(M::vertex_hessian(xe, t.rest_inverse[j], t.rest_volume[j], l, local));
      return 0;
    });
    return;
  }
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
