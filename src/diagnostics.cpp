#include <taut/diagnostics.hpp>
#include <taut/model.hpp>
#include <taut/state.hpp>

#include "collision/contacts.hpp"
#include "elements/bending.hpp"
#include "elements/distance.hpp"
#include "elements/membrane.hpp"
#include "elements/pin.hpp"
#include "elements/tet_constraints.hpp"

#include <algorithm>
#include <cmath>

namespace taut {

using elements::Bending;
using elements::Distance;
using elements::Pin;

Real elastic_energy(const Model& model, const std::vector<Vec3>& x, const std::vector<Vec3>& pin_target) {
  Real e = 0;
  const auto& d = model.distance;
  for (std::size_t j = 0; j < d.size(); ++j) {
    if (d.compliance[j] == 0) continue;
    const Real c = Distance::value(x[d.particles[j][0]], x[d.particles[j][1]], d.rest_length[j]);
    e += c * c / (2 * d.compliance[j]);
  }
  const auto& b = model.bending;
  for (std::size_t j = 0; j < b.size(); ++j) {
    if (b.compliance[j] == 0) continue;
    const auto& p = b.particles[j];
    const Real c = Bending::value(x[p[0]], x[p[1]], x[p[2]], x[p[3]], b.rest_angle[j]);
    e += c * c / (2 * b.compliance[j]);
  }
  for (std::size_t j = 0; j < model.pins.size(); ++j)
    e += Pin::value(x[model.pins.particle[j]], pin_target[j]).squaredNorm() / (2 * model.pins.compliance[j]);
  const auto& mb = model.membranes;
  for (std::size_t j = 0; j < mb.size(); ++j) {
    const auto& p = mb.particles[j];
    e += elements::Membrane::energy({x[p[0]], x[p[1]], x[p[2]]}, elements::Membrane::rest_matrix(mb.rest_inverse[j]),
                                    mb.measure[j], {mb.mu[j], mb.lambda[j]});
  }
  // Solids: V psi(F) of their material (src/elements/tet.hpp), the same energy their constraints encode.
  for (const auto& t : model.tets)
    for (std::size_t j = 0; j < t.size(); ++j) {
      const auto& p = t.particles[j];
      const std::array<Vec3, 4> xe{x[p[0]], x[p[1]], x[p[2]], x[p[3]]};
      const elements::Lame l{t.mu[j], t.lambda[j]};
      switch (t.material) {
        case SolidMaterial::stvk: e += elements::TetElement<elements::StVK>::energy(xe, t.rest_inverse[j], t.rest_volume[j], l); break;
        case SolidMaterial::neo_hookean: e += elements::TetElement<elements::NeoHookean>::energy(xe, t.rest_inverse[j], t.rest_volume[j], l); break;
        case SolidMaterial::corotated: e += elements::TetElement<elements::Corotated>::energy(xe, t.rest_inverse[j], t.rest_volume[j], l); break;
      }
    }
  const auto& v = model.volume;
  for (std::size_t j = 0; j < v.size(); ++j) {
    if (v.compliance[j] == 0) continue;
    const auto& p = v.particles[j];
    const Real c = elements::VolumeConstraint::value(elements::deformation_gradient({x[p[0]], x[p[1]], x[p[2]], x[p[3]]}, v.rest_inverse[j]));
    e += c * c / (2 * v.compliance[j]);
  }
  return e;
}

FrameDiagnostics compute_diagnostics(const Model& model, const State& state, const StepReport& report) {
  FrameDiagnostics f;
  f.frame = state.frame;
  f.time = state.time;
  const auto& x = state.position;
  const auto& v = state.velocity;
  Real mass = 0, ke = 0, pe = 0;
  Vec3 com = Vec3::Zero();
  f.bbox_min = Vec3::Constant(std::numeric_limits<Real>::infinity());
  f.bbox_max = -f.bbox_min;
  for (std::size_t i = 0; i < x.size(); ++i) {
    const Real m = model.mass[i];
    mass += m;
    com += m * x[i];
    if (model.inverse_mass[i] > 0) ke += Real(0.5) * m * v[i].squaredNorm();
    pe -= m * model.gravity.dot(x[i]);
    f.bbox_min = f.bbox_min.cwiseMin(x[i]);
    f.bbox_max = f.bbox_max.cwiseMax(x[i]);
  }
  if (x.empty()) f.bbox_min = f.bbox_max = Vec3::Zero();
  f.center_of_mass = mass > 0 ? Vec3(com / mass) : Vec3::Zero();
  f.elastic_energy = elastic_energy(
      model, x, state.controls.pin_target.size() == model.pins.size() ? state.controls.pin_target : model.pins.target);
  f.kinetic_energy = ke;
  f.potential_energy = pe + f.elastic_energy;

  // Hard constraints: distance and bending with zero compliance, contact penetration.
  Real worst = 0, strain = 0;
  const auto& d = model.distance;
  for (std::size_t j = 0; j < d.size(); ++j) {
    const Real c = Distance::value(x[d.particles[j][0]], x[d.particles[j][1]], d.rest_length[j]);
    if (d.compliance[j] == 0) worst = std::max(worst, std::abs(c));
    strain += std::abs(c) / d.rest_length[j];
  }
  // Membranes have no edge constraints: their triangles' edges, each counted once per triangle,
  // rest lengths from the element's own rest shape Dm = B^-1 (columns X1 - X0, X2 - X0).
  const auto& mb = model.membranes;
  for (std::size_t j = 0; j < mb.size(); ++j) {
    const auto& t = mb.particles[j];
    const elements::Mat2 Dm = elements::Membrane::rest_matrix(mb.rest_inverse[j]).inverse();
    const Real rest[3] = {Dm.col(0).norm(), (Dm.col(1) - Dm.col(0)).norm(), Dm.col(1).norm()};
    for (int k = 0; k < 3; ++k) strain += std::abs((x[t[k]] - x[t[(k + 1) % 3]]).norm() / rest[k] - 1);
  }
  const std::size_t edges = d.size() + 3 * mb.size();
  f.mean_edge_strain = edges ? strain / Real(edges) : 0;
  const auto& b = model.bending;
  for (std::size_t j = 0; j < b.size(); ++j) {
    if (b.compliance[j] != 0) continue;
    const auto& p = b.particles[j];
    worst = std::max(worst, std::abs(Bending::value(x[p[0]], x[p[1]], x[p[2]], x[p[3]], b.rest_angle[j])));
  }
  const auto& vol = model.volume;
  for (std::size_t j = 0; j < vol.size(); ++j) {
    if (vol.compliance[j] != 0) continue;
    const auto& p = vol.particles[j];
    worst = std::max(worst, std::abs(elements::VolumeConstraint::value(
                                elements::deformation_gradient({x[p[0]], x[p[1]], x[p[2]], x[p[3]]}, vol.rest_inverse[j]))));
  }
  f.max_penetration = collision::max_penetration(model, x, state.time);
  f.max_violation = std::max(worst, f.max_penetration);
  f.contacts = report.contacts;
  f.residual = report.primal_residual;
  f.constraint_residual = report.constraint_residual;
  return f;
}

}  // namespace taut
