// Hard constraints as one vector C(x) = 0 (src/solvers/hard_constraints.hpp).
#include "solvers/hard_constraints.hpp"

#include "elements/bending.hpp"
#include "elements/distance.hpp"
#include "elements/tet.hpp"
#include "elements/tet_constraints.hpp"

#include <algorithm>
#include <cmath>

namespace taut {

using elements::Bending;
using elements::Distance;

namespace {
Mat3 skew(const Vec3& v) {
  Mat3 s;
  s << 0, -v[2], v[1], v[2], 0, -v[0], -v[1], v[0], 0;
  return s;
}
}  // namespace

Mat3 determinant_hessian_block(const Mat3& F, const Vec3& ba, const Vec3& bb) {
  // J = f0 . (f1 x f2) with f_i = sum_a b_a[i] x_a: d^2 J / df_i df_j = -sum_k eps_ijk [f_k]_x,
  // contracted with b_a[i] b_b[j] gives -[sum_k (b_a x b_b)_k f_k]_x.
  return -skew(F * ba.cross(bb));
}

bool HardConstraints::any(const Model& model) {
  auto has_zero = [](const std::vector<Real>& a) { return std::find(a.begin(), a.end(), Real(0)) != a.end(); };
  return has_zero(model.distance.compliance) || has_zero(model.bending.compliance) || has_zero(model.volume.compliance);
}

HardConstraints::HardConstraints(const Model& model, const IncrementalPotential& potential) : model_(&model) {
  dof_.resize(model.particle_count());
  for (std::size_t i = 0; i < dof_.size(); ++i) dof_[i] = potential.dof(Index(i));
  auto add = [&](Kind kind, std::size_t j, int arity, const Index* p, Real scale) {
    Row r{kind, Index(j), arity, {0, 0, 0, 0}, scale};
    bool moves = false;
    for (int k = 0; k < arity; ++k) {
      r.particle[k] = p[k];
      moves = moves || dof_[p[k]] >= 0;
    }
    if (moves) rows_.push_back(r);
  };
  const auto& d = model.distance;
  for (std::size_t j = 0; j < d.size(); ++j)
    if (d.compliance[j] == 0) add(Kind::distance, j, 2, d.particles[j].data(), d.rest_length[j]);
  const auto& b = model.bending;
  for (std::size_t j = 0; j < b.size(); ++j)
    if (b.compliance[j] == 0) add(Kind::bending, j, 4, b.particles[j].data(), 1);
  const auto& v = model.volume;
  for (std::size_t j = 0; j < v.size(); ++j)
    if (v.compliance[j] == 0) add(Kind::volume, j, 4, v.particles[j].data(), 1);
  grad_.resize(rows_.size());
}

void HardConstraints::evaluate(const std::vector<Vec3>& x, Eigen::VectorXd& c, bool gradients) {
  c.resize(size());
  for (std::size_t j = 0; j < rows_.size(); ++j) {
    const Row& r = rows_[j];
    const auto& p = r.particle;
    auto& g = grad_[j];
    switch (r.kind) {
      case Kind::distance:
        c[Eigen::Index(j)] = Distance::value(x[p[0]], x[p[1]], model_->distance.rest_length[std::size_t(r.element)]);
        if (gradients) Distance::gradient(x[p[0]], x[p[1]], g[0], g[1]);
        break;
      case Kind::bending:
        c[Eigen::Index(j)] = Bending::value(x[p[0]], x[p[1]], x[p[2]], x[p[3]], model_->bending.rest_angle[std::size_t(r.element)]);
        if (gradients) Bending::gradient(x[p[0]], x[p[1]], x[p[2]], x[p[3]], g[0], g[1], g[2], g[3]);
        break;
      case Kind::volume: {
        const Mat3& B = model_->volume.rest_inverse[std::size_t(r.element)];
        const Mat3 F = elements::deformation_gradient({x[p[0]], x[p[1]], x[p[2]], x[p[3]]}, B);
        c[Eigen::Index(j)] = elements::VolumeConstraint::value(F);
        if (gradients) {
          const Mat3 C = elements::cofactor(F);
          const auto b = elements::shape_gradients(B);
          for (int k = 0; k < 4; ++k) g[k] = C * b[k];
        }
        break;
      }
    }
  }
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
  for (std::size_t j = 0; j < rows_.size(); ++j) {
    const Row& row = rows_[j];
    const auto& p = row.particle;
    const Real l = lambda[Eigen::Index(j)];
    switch (row.kind) {
      case Kind::distance: {
        // grad^2 |d| = (I - n n^T)/|d|: PSD, so lambda grad^2 C is PSD exactly when lambda >= 0.
        const Vec3 d = x[p[0]] - x[p[1]];
        const Real len = d.norm();
        Mat3 K = Mat3::Zero();
        if (l > 0 && len > 0) {
          const Vec3 n = d / len;
          K = (l / len) * (Mat3::Identity() - n * n.transpose());
        }
        add_block(p[0], p[0], K);
        add_block(p[1], p[1], K);
        add_block(p[0], p[1], -K);
        add_block(p[1], p[0], -K);
        break;
      }
      case Kind::bending:
        break;  // curvature dropped (see the header): no entries
      case Kind::volume: {
        const Mat3& B = model_->volume.rest_inverse[std::size_t(row.element)];
        const Mat3 F = elements::deformation_gradient({x[p[0]], x[p[1]], x[p[2]], x[p[3]]}, B);
        const auto b = elements::shape_gradients(B);
        elements::Mat12 K;
        for (int a = 0; a < 4; ++a)
          for (int c = 0; c < 4; ++c) K.block<3, 3>(3 * a, 3 * c) = l * determinant_hessian_block(F, b[a], b[c]);
        K = elements::project_psd(K);
        for (int a = 0; a < 4; ++a)
          for (int c = 0; c < 4; ++c) add_block(p[a], p[c], K.block<3, 3>(3 * a, 3 * c));
        break;
      }
    }
  }
}

Real HardConstraints::schur_diagonal(Eigen::Index j) const {
  const auto& inverse_mass = model_->inverse_mass;
  const Row& r = rows_[std::size_t(j)];
  Real s = 0;
  for (int k = 0; k < r.arity; ++k) s += inverse_mass[r.particle[k]] * grad_[std::size_t(j)][k].squaredNorm();
  return s;
}

}  // namespace taut
