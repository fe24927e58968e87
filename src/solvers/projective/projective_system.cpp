#include "solvers/projective/projective_system.hpp"

#include <taut/error.hpp>

#include "elements/element_types.hpp"

#include <Eigen/OrderingMethods>

namespace taut {

namespace {

// Calls f(particle_k, particle_l, L_kl) for every entry of every element's w A^T A (the element
// table's projective_system), in the table's order.
template <class F>
void for_each_entry(const Model& model, const ProjectiveWeights& weights, F&& f) {
  elements::for_each_element_type([&]<class E>() {
    if constexpr (requires { &E::projective_system; }) {
      Real L[E::arity * E::arity];
      elements::for_each_element_of<E>(model, [&](const auto& batch, std::size_t, Index j) {
        if (!E::projective_system(batch, j, weights, L)) return;
        const auto p = E::particles(batch, j);
        for (int k = 0; k < E::arity; ++k)
          for (int l = 0; l < E::arity; ++l) f(p[k], p[l], L[E::arity * k + l]);
      });
    }
  });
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
