#include <taut/diagnostics.hpp>
#include <taut/model.hpp>
#include <taut/state.hpp>

#include "collision/contacts.hpp"
#include "elements/element_types.hpp"

#include <algorithm>
#include <cmath>

namespace taut {

Real elastic_energy(const Model& model, const std::vector<Vec3>& x, const std::vector<Vec3>& pin_target) {
  // Every compliant element's energy, the same E the potential and the constraints encode.
  Real e = 0;
  const elements::ElementContext context{pin_target.data()};
  elements::for_each_element_type([&]<class E>() {
    if constexpr (E::has_energy)
      elements::for_each_element_of<E>(model, [&](const auto& batch, std::size_t, Index j) {
        if (E::in_energy(batch, j))
          e += E::energy_terms(batch, j, elements::gather(x, E::particles(batch, j)), context, nullptr, nullptr, false);
      });
  });
  return e;
}

FrameDiagnostics compute_diagnostics(const Model& model, const State& state, const StepReport& report) {
  FrameDiagnostics f;
  f.frame = state.frame;
  f.time = state.time;
  f.contacts = report.contacts;
  f.vertex_triangle_contacts = report.vertex_triangle_contacts;
  f.edge_edge_contacts = report.edge_edge_contacts;
  f.collide_ms = report.collide_ms;
  f.warnings = report.warnings;
  f.substeps = report.substeps;
  if (report.static_solve) {
    f.load_steps = report.load_steps;
    f.load_halvings = report.load_halvings;
    f.load_fraction = report.load_fraction;
  }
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

  // Hard constraints (compliance 0, tethers) and contact penetration.
  Real worst = 0, strain = 0;
  const elements::ElementContext context{state.controls.pin_target.data()};
  elements::for_each_element_type([&]<class E>() {
    if constexpr (E::constraint_reason != nullptr)
      elements::for_each_element_of<E>(model, [&](const auto& batch, std::size_t, Index j) {
        worst = std::max(worst, E::violation(batch, j, elements::gather(x, E::particles(batch, j)), context));
      });
  });
  const auto& d = model.distance;
  for (std::size_t j = 0; j < d.size(); ++j)
    strain += std::abs(elements::Distance::value(x[d.particles[j][0]], x[d.particles[j][1]], d.rest_length[j])) / d.rest_length[j];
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
  f.max_penetration = collision::max_penetration(model, x, state.time);
  f.max_violation = std::max(worst, f.max_penetration);
  f.residual = report.primal_residual;
  f.constraint_residual = report.constraint_residual;
  return f;
}

}  // namespace taut
