#include "solvers/projective/projective_system.hpp"

#include <taut/error.hpp>

#include "elements/membrane.hpp"
#include "elements/tet.hpp"

#include <Eigen/OrderingMethods>

namespace taut {

namespace {

// Calls f(particle_k, particle_l, L_kl) for every entry of one element's w A^T A.
template <class F>
void for_each_entry(const Model& model, const ProjectiveWeights& weights, F&& f) {
  const auto& d = model.distance;
  for (std::size_t j = 0; j < d.size(); ++j) {
    const Real k = 1 / d.compliance[j];
    const Index a = d.particles[j][0], b = d.particles[j][1];
    f(a, a, k);
    f(b, b, k);
    f(a, b, -k);
    f(b, a, -k);
  }
  for (std::size_t j = 0; j < model.pins.size(); ++j) {
    const Index i = model.pins.particle[j];
    f(i, i, 1 / model.pins.compliance[j]);
  }
  // Isometric bending (Bergou et al. 2006): E = k/2 |K x|^2 is of projective form with A x = K x
  // and the constant projection p = 0, so it lies in S exactly and needs no local step.
  const auto& ib = model.isometric_bending;
  for (std::size_t j = 0; j < ib.size(); ++j) {
    const Real k = 1 / ib.compliance[j];
    const auto& K = ib.weight[j];
    for (int a = 0; a < 4; ++a)
      for (int c = 0; c < 4; ++c) f(ib.particles[j][a], ib.particles[j][c], k * K[a] * K[c]);
  }
  auto tet = [&](const std::array<Index, 4>& p, const Mat3& rest_inverse, Real w) {
    const auto b = elements::shape_gradients(rest_inverse);
    for (int k = 0; k < 4; ++k)
      for (int l = 0; l < 4; ++l) f(p[k], p[l], w * b[k].dot(b[l]));
  };
  for (const auto& t : model.tets)
    for (std::size_t j = 0; j < t.size(); ++j)
      tet(t.particles[j], t.rest_inverse[j], (weights.tet_mu * t.mu[j] + weights.tet_lambda * t.lambda[j]) * t.rest_volume[j]);
  // Membranes: the triangle's Laplacian with the tets' Lame weighting (the initial Hessian of
  // quasi-newton; projective itself refuses membranes).
  const auto& mb = model.membranes;
  for (std::size_t j = 0; j < mb.size(); ++j) {
    const auto b = elements::Membrane::shape_gradients(elements::Membrane::rest_matrix(mb.rest_inverse[j]));
    const Real w = (weights.tet_mu * mb.mu[j] + weights.tet_lambda * mb.lambda[j]) * mb.measure[j];
    for (int k = 0; k < 3; ++k)
      for (int l = 0; l < 3; ++l) f(mb.particles[j][k], mb.particles[j][l], w * b[k].dot(b[l]));
  }
  if (weights.volume)
    for (std::size_t j = 0; j < model.volume.size(); ++j)
      tet(model.volume.particles[j], model.volume.rest_inverse[j], 1 / model.volume.compliance[j]);
}

}  // namespace

ProjectiveSystem::ProjectiveSystem(const Model& model, ProjectiveWeights weights) : model_(&model), weights_(weights) {
  free_.assign(model.particle_count(), -1);
  for (std::size_t i = 0; i < model.particle_count(); ++i)
    if (model.inverse_mass[i] > 0) free_[i] = free_count_++;
  // L over free-free pairs, then a fill-reducing order (as SimplicialLLT would choose it).
  std::vector<Eigen::Triplet<Real>> natural;
  for (Index i = 0; i < free_count_; ++i) natural.emplace_back(i, i, 0.0);  // the mass diagonal
  for_each_entry(model, weights_, [&](Index a, Index b, Real v) {
    if (free_[a] >= 0 && free_[b] >= 0) natural.emplace_back(free_[a], free_[b], v);
  });
  perm_.assign(std::size_t(free_count_), 0);
  S_.resize(free_count_, free_count_);
  permuted_.resize(free_count_, 3);
  if (free_count_ == 0) return;  // everything pinned: nothing to solve
  Eigen::SparseMatrix<Real> pattern(free_count_, free_count_);
  pattern.setFromTriplets(natural.begin(), natural.end());
  Eigen::PermutationMatrix<Eigen::Dynamic, Eigen::Dynamic, int> pinv;
  Eigen::AMDOrdering<int> amd;
  amd(pattern, pinv);
  if (pinv.size() == free_count_) {
    const auto p = pinv.inverse().eval();
    for (Index i = 0; i < free_count_; ++i) perm_[std::size_t(i)] = p.indices()[i];
  } else {
    for (Index i = 0; i < free_count_; ++i) perm_[std::size_t(i)] = i;
  }
  laplacian_.reserve(natural.size());
  for (const auto& t : natural) laplacian_.emplace_back(perm_[std::size_t(t.row())], perm_[std::size_t(t.col())], t.value());
}

void ProjectiveSystem::factor(Real h) {
  if (h == h_) return;
  if (free_count_ == 0) {
    h_ = h;
    return;
  }
  const Real inv_h2 = 1 / (h * h);
  std::vector<Eigen::Triplet<Real>> t(laplacian_);
  for (std::size_t i = 0; i < model_->particle_count(); ++i)
    if (free_[i] >= 0) {
      const Index r = perm_[std::size_t(free_[i])];
      t.emplace_back(r, r, model_->mass[i] * inv_h2);
    }
  S_.setFromTriplets(t.begin(), t.end());
  if (h_ == 0) llt_.analyzePattern(S_);
  llt_.factorize(S_);
  if (llt_.info() != Eigen::Success)
    throw SimulationError("projective-dynamics matrix M/h^2 + sum w A^T A is not positive definite");
  h_ = h;
}

void ProjectiveSystem::solve(const Eigen::MatrixX3d& B, Eigen::MatrixX3d& X) {
  if (free_count_ == 0) return;
  for (Index i = 0; i < free_count_; ++i) permuted_.row(perm_[std::size_t(i)]) = B.row(i);
  X = llt_.solve(permuted_);  // natural ordering: copy and two in-place triangular solves
  permuted_ = X;
  for (Index i = 0; i < free_count_; ++i) X.row(i) = permuted_.row(perm_[std::size_t(i)]);
}

void ProjectiveSystem::couple_pinned(const Model& model, const std::vector<Vec3>& x, Eigen::MatrixX3d& B) const {
  for_each_entry(model, weights_, [&](Index a, Index b, Real v) {
    if (free_[a] >= 0 && free_[b] < 0) B.row(free_[a]) -= v * x[b].transpose();
  });
}

}  // namespace taut
