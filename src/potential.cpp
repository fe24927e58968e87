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

IncrementalPotential::IncrementalPotential(const Model& model) : model_(model) {
  dof_.assign(model.particle_count(), -1);
  for (std::size_t i = 0; i < model.particle_count(); ++i)
    if (model.inverse_mass[i] > 0) {
      dof_[i] = Index(dofs_);
      dofs_ += 3;
    }
  y_.resize(model.particle_count());
}

void IncrementalPotential::set_step(const State& start, Real h) {
  h_ = h;
  const Real decay = std::exp(-model_.damping * h);
  for (std::size_t i = 0; i < y_.size(); ++i)
    y_[i] = dof_[i] < 0 ? start.position[i]
                        : Vec3(start.position[i] + h * decay * start.velocity[i] + (h * h) * model_.gravity);
}

bool IncrementalPotential::is_energy(std::string& reason) const {
  for (Real a : model_.distance.compliance)
    if (a == 0) { reason = "inextensible (hard) stretch constraints: give stretch_compliance > 0 or young"; return false; }
  for (Real a : model_.bending.compliance)
    if (a == 0) { reason = "hard bending constraints"; return false; }
  for (Real a : model_.volume.compliance)
    if (a == 0) { reason = "hard volume constraints (volume_compliance 0)"; return false; }
  if (!model_.colliders.empty()) { reason = "colliders (contacts are inequality constraints)"; return false; }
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

Real IncrementalPotential::assemble(const std::vector<Vec3>& x, Eigen::VectorXd* gp,
                                   std::vector<Eigen::Triplet<Real>>* triplets) const {
  const Model& model = model_;
  const bool hessian = triplets != nullptr;
  Eigen::VectorXd scratch;
  Eigen::VectorXd& g = gp ? *gp : scratch;
  g.setZero(dofs_);
  if (hessian) triplets->clear();
  Real energy = 0;
  const Real inv_h2 = 1 / (h_ * h_);
  auto add_grad = [&](Index particle, const Vec3& v) {
    if (dof_[particle] >= 0) g.segment<3>(dof_[particle]) += v;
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
  // Springs.
  const auto& d = model.distance;
  for (std::size_t j = 0; j < d.size(); ++j) {
    if (d.compliance[j] == 0) continue;  // hard: a constraint, not an energy (see the header)
    const Index a = d.particles[j][0], b = d.particles[j][1];
    const Real c = Distance::value(x[a], x[b], d.rest_length[j]);
    energy += c * c / (2 * d.compliance[j]);
    Vec3 ga, gb;
    Distance::gradient(x[a], x[b], ga, gb);
    add_grad(a, (c / d.compliance[j]) * ga);
    add_grad(b, (c / d.compliance[j]) * gb);
    if (hessian) {
      const Mat3 K = Distance::hessian_block(x[a], x[b], d.rest_length[j], d.compliance[j], true);
      add_block(a, a, K);
      add_block(b, b, K);
      add_block(a, b, -K);
      add_block(b, a, -K);
    }
  }
  // Bending: exact gradient, Gauss-Newton Hessian (1/alpha) grad theta grad theta^T (PSD).
  const auto& bb = model.bending;
  for (std::size_t j = 0; j < bb.size(); ++j) {
    if (bb.compliance[j] == 0) continue;
    const auto& p = bb.particles[j];
    Vec3 gr[4];
    Bending::gradient(x[p[0]], x[p[1]], x[p[2]], x[p[3]], gr[0], gr[1], gr[2], gr[3]);
    const Real c = Bending::value(x[p[0]], x[p[1]], x[p[2]], x[p[3]], bb.rest_angle[j]);
    const Real k = 1 / bb.compliance[j];
    energy += Real(0.5) * k * c * c;
    for (int a = 0; a < 4; ++a) add_grad(p[a], k * c * gr[a]);
    if (hessian)
      for (int a = 0; a < 4; ++a)
        for (int b = 0; b < 4; ++b) add_block(p[a], p[b], k * gr[a] * gr[b].transpose());
  }
  // Compliant pins.
  for (std::size_t j = 0; j < model.pins.size(); ++j) {
    const Index i = model.pins.particle[j];
    const Real k = 1 / model.pins.compliance[j];
    const Vec3 c = x[i] - model.pins.target[j];
    energy += Real(0.5) * k * c.squaredNorm();
    add_grad(i, k * c);
    if (hessian) add_block(i, i, k * Mat3::Identity());
  }
  // Membranes: A t psi(F), its gradient and PSD-projected Hessian.
  const auto& mb = model.membranes;
  for (std::size_t j = 0; j < mb.size(); ++j) {
    const auto& p = mb.particles[j];
    const std::array<Vec3, 3> xe{x[p[0]], x[p[1]], x[p[2]]};
    const elements::Mat2 B = elements::Membrane::rest_matrix(mb.rest_inverse[j]);
    const elements::Lame l{mb.mu[j], mb.lambda[j]};
    energy += elements::Membrane::energy(xe, B, mb.measure[j], l);
    const elements::Vec9 ge = elements::Membrane::gradient(xe, B, mb.measure[j], l);
    for (int a = 0; a < 3; ++a) add_grad(p[a], ge.segment<3>(3 * a));
    if (hessian) {
      const elements::Mat9 He = elements::project_psd(elements::Membrane::hessian(xe, B, mb.measure[j], l));
      for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b) add_block(p[a], p[b], He.block<3, 3>(3 * a, 3 * b));
    }
  }
  // Tetrahedra: V psi(F), its gradient and the PSD-projected Hessian of its material.
  for (const auto& t : model.tets) {
    for (std::size_t j = 0; j < t.size(); ++j) {
      const auto& p = t.particles[j];
      const std::array<Vec3, 4> xe{x[p[0]], x[p[1]], x[p[2]], x[p[3]]};
      const elements::Lame l{t.mu[j], t.lambda[j]};
      elements::Vec12 ge;
      elements::Mat12 He;
      auto eval = [&](auto material) {
        using M = elements::TetElement<decltype(material)>;
        energy += M::energy(xe, t.rest_inverse[j], t.rest_volume[j], l);
        ge = M::gradient(xe, t.rest_inverse[j], t.rest_volume[j], l);
        if (hessian) He = elements::project_psd(M::hessian(xe, t.rest_inverse[j], t.rest_volume[j], l));
      };
      switch (t.material) {
        case SolidMaterial::stvk: eval(elements::StVK{}); break;
        case SolidMaterial::neo_hookean: eval(elements::NeoHookean{}); break;
        case SolidMaterial::corotated: eval(elements::Corotated{}); break;
      }
      for (int a = 0; a < 4; ++a) add_grad(p[a], ge.segment<3>(3 * a));
      if (hessian)
        for (int a = 0; a < 4; ++a)
          for (int b = 0; b < 4; ++b) add_block(p[a], p[b], He.block<3, 3>(3 * a, 3 * b));
    }
  }
  // Compliant volume constraints: exact gradient, Gauss-Newton Hessian.
  const auto& v = model.volume;
  for (std::size_t j = 0; j < v.size(); ++j) {
    if (v.compliance[j] == 0) continue;
    const auto& p = v.particles[j];
    const Mat3 F = elements::deformation_gradient({x[p[0]], x[p[1]], x[p[2]], x[p[3]]}, v.rest_inverse[j]);
    const Mat3 C = elements::cofactor(F);
    const auto b = elements::shape_gradients(v.rest_inverse[j]);
    const Real c = F.determinant() - 1, k = 1 / v.compliance[j];
    energy += Real(0.5) * k * c * c;
    Vec3 gr[4];
    for (int a = 0; a < 4; ++a) {
      gr[a] = C * b[a];
      add_grad(p[a], k * c * gr[a]);
    }
    if (hessian)
      for (int a = 0; a < 4; ++a)
        for (int bb2 = 0; bb2 < 4; ++bb2) add_block(p[a], p[bb2], k * gr[a] * gr[bb2].transpose());
  }
  return energy;
}

}  // namespace taut
