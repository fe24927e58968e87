// Hard constraints as one vector C(x) = 0 (src/solvers/hard_constraints.hpp): every hard
// element of the table (src/elements/element_types.hpp) that has a constraint_curvature, i.e.
// the equalities (tethers, unilateral, are not among them).
#include "solvers/hard_constraints.hpp"

#include "elements/element_types.hpp"

#include <algorithm>
#include <cmath>

namespace taut {

namespace {
template <class E>
constexpr bool is_equality = requires { &E::constraint_curvature; };
}  // namespace

bool HardConstraints::any(const Model& model) {
  bool found = false;
  elements::for_each_element_type([&]<class E>() {
    if constexpr (is_equality<E>)
      elements::for_each_element_of<E>(model, [&](const auto& batch, std::size_t, Index j) {
        found = found || !E::in_energy(batch, j);
      });
  });
  return found;
}

HardConstraints::HardConstraints(const Model& model, const IncrementalPotential& potential) : model_(&model) {
  dof_.resize(model.particle_count());
  for (std::size_t i = 0; i < dof_.size(); ++i) dof_[i] = potential.dof(Index(i));
  elements::for_each_element_type([&]<class E>() {
    if constexpr (is_equality<E>)
      elements::for_each_element_of<E>(model, [&](const auto& batch, std::size_t b, Index j) {
        if (E::in_energy(batch, j)) return;
        const auto p = E::particles(batch, j);
        Row r{E::kind, std::uint32_t(b), j, E::arity, {0, 0, 0, 0}, E::constraint_scale(batch, j)};
        bool moves = false;
        for (int k = 0; k < E::arity; ++k) {
          r.particle[k] = p[k];
          moves = moves || dof_[p[k]] >= 0;
        }
        if (moves) rows_.push_back(r);  // a row between pinned particles cannot move
      });
  });
  grad_.resize(rows_.size());
}

// Row j's element through its traits: f(E, batch, nodes).
template <class F>
void HardConstraints::with_row(std::size_t j, const std::vector<Vec3>& x, F&& f) const {
  const Row& r = rows_[j];
  elements::with_element_type(r.kind, [&]<class E>() {
    if constexpr (is_equality<E>) {
      const auto& batch = E::batches(*model_)[r.batch];
      f.template operator()<E>(batch, elements::gather(x, E::particles(batch, r.element)));
    }
  });
}

void HardConstraints::evaluate(const std::vector<Vec3>& x, Eigen::VectorXd& c, bool gradients) {
  c.resize(size());
  const elements::ElementContext context{};
  for (std::size_t j = 0; j < rows_.size(); ++j)
    with_row(j, x, [&]<class E>(const auto& batch, const auto& nodes) {
      const Index e = rows_[j].element;
      E::constraint_value(batch, e, nodes, context, &c[Eigen::Index(j)]);
      if (gradients) {
        const Real one = 1;  // grad C^T lambda at lambda = 1 is grad C
        E::constraint_force(batch, e, nodes, context, 0, &one, grad_[j].data());
      }
    });
}

Real HardConstraints::max_scaled(const Eigen::VectorXd& c) const {
  Real worst = 0;
  for (std::size_t j = 0; j < rows_.size(); ++j) worst = std::max(worst, std::abs(c[Eigen::Index(j)]) / rows_[j].scale);
  return worst;
}

void HardConstraints::add_jacobian_transpose(const Eigen::VectorXd& v, Eigen::VectorXd& out) const {
  for (std::size_t j = 0; j < rows_.size(); ++j)
    for (int k = 0; k < rows_[j].arity; ++k) {
      const Index d = dof_[rows_[j].particle[k]];
      if (d >= 0) out.segment<3>(d) += v[Eigen::Index(j)] * grad_[j][k];
    }
}

void HardConstraints::jacobian_times(const Eigen::VectorXd& v, Eigen::VectorXd& out) const {
  out.resize(size());
  for (std::size_t j = 0; j < rows_.size(); ++j) {
    Real s = 0;
    for (int k = 0; k < rows_[j].arity; ++k) {
      const Index d = dof_[rows_[j].particle[k]];
      if (d >= 0) s += grad_[j][k].dot(v.segment<3>(d));
    }
    out[Eigen::Index(j)] = s;
  }
}

void HardConstraints::add_jacobian_triplets(Eigen::Index row_offset, std::vector<Eigen::Triplet<Real>>& t) const {
  for (std::size_t j = 0; j < rows_.size(); ++j)
    for (int k = 0; k < rows_[j].arity; ++k) {
      const Index d = dof_[rows_[j].particle[k]];
      if (d < 0) continue;
      const Eigen::Index r = row_offset + Eigen::Index(j);
      for (int a = 0; a < 3; ++a) {
        t.emplace_back(r, d + a, grad_[j][k][a]);
        t.emplace_back(d + a, r, grad_[j][k][a]);
      }
    }
}

void HardConstraints::add_curvature(const std::vector<Vec3>& x, const Eigen::VectorXd& lambda,
                                    std::vector<Eigen::Triplet<Real>>& t) const {
  auto add_block = [&](Index a, Index b, const Mat3& K) {
    if (dof_[a] < 0 || dof_[b] < 0) return;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) t.emplace_back(dof_[a] + r, dof_[b] + c, K(r, c));
  };
  for (std::size_t j = 0; j < rows_.size(); ++j)
    with_row(j, x, [&]<class E>(const auto& batch, const auto& nodes) {
      const Row& row = rows_[j];
      Mat3 K[E::arity * E::arity];
      E::constraint_curvature(batch, row.element, nodes, lambda[Eigen::Index(j)], K);
      for (int a = 0; a < E::arity; ++a)
        for (int c = 0; c < E::arity; ++c) add_block(row.particle[a], row.particle[c], K[E::arity * a + c]);
    });
}

Real HardConstraints::schur_diagonal(Eigen::Index j) const {
  const auto& inverse_mass = model_->inverse_mass;
  const Row& r = rows_[std::size_t(j)];
  Real s = 0;
  for (int k = 0; k < r.arity; ++k) s += inverse_mass[r.particle[k]] * grad_[std::size_t(j)][k].squaredNorm();
  return s;
}

}  // namespace taut
