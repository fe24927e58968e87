#include "solvers/fast_projection/fast_projection_solver.hpp"

#include <taut/error.hpp>

#include "collision/body_contact.hpp"
#include "collision/contacts.hpp"
#include "elements/element_types.hpp"

#include <algorithm>
#include <cmath>

namespace taut {

namespace {
// What fast projection cannot take: it projects onto C = 0 and knows no energies or inequality
// elements (the element table says which element is which: element_types.hpp).
std::string unsupported(const Model& model) {
  const char* what = elements::first_refusal(model, []<class E>(const typename E::Batch& b, Index j) -> const char* {
    if constexpr (E::hard_form == elements::HardForm::inequality) return E::label;
    return E::in_energy(b, j) ? E::label : nullptr;
  });
  if (what) return what;
  return "";
}
}  // namespace

FastProjectionSolver::FastProjectionSolver(const SolverDesc& desc, const Model& model)
    : tolerance_(desc.tolerance), max_iterations_(desc.iterations), potential_(model), constraints_(model, potential_) {
  prepare(model);
}

void FastProjectionSolver::prepare(const Model& model) {
  potential_ = IncrementalPotential(model);
  constraints_ = HardConstraints(model, potential_);
  pattern_analyzed_ = false;
  contributions_.clear();
  const std::string what = unsupported(model);
  if (!what.empty())
    throw InputError("solver.name", "fast-projection takes hard constraints only (Goldenthal et al. 2007); this scene has " +
                                        what + ": use newton (SQP with energies) or xpbd");
  // The pattern of J W J^T: rows a, b are coupled through every free particle they share.
  const Eigen::Index m = constraints_.size();
  std::vector<std::vector<std::pair<Index, int>>> incident(model.particle_count());
  for (Eigen::Index j = 0; j < m; ++j) {
    const auto& r = constraints_.row(j);
    for (int k = 0; k < r.arity; ++k)
      if (model.inverse_mass[r.particle[k]] > 0) incident[r.particle[k]].push_back({Index(j), k});
  }
  std::vector<Eigen::Triplet<Real>> pattern;
  for (std::size_t p = 0; p < incident.size(); ++p)
    for (const auto& [a, sa] : incident[p])
      for (const auto& [b, sb] : incident[p]) {
        pattern.emplace_back(a, b, 1);
        contributions_.push_back({0, a, b, sa, sb, model.inverse_mass[p]});
      }
  for (Eigen::Index j = 0; j < m; ++j) pattern.emplace_back(j, j, 1);  // every row has a pivot
  A_.resize(m, m);
  A_.setFromTriplets(pattern.begin(), pattern.end());
  A_.makeCompressed();
  auto index_of = [&](Index r, Index c) {
    const auto* begin = A_.innerIndexPtr() + A_.outerIndexPtr()[c];
    const auto* end = A_.innerIndexPtr() + A_.outerIndexPtr()[c + 1];
    return Index(std::lower_bound(begin, end, r) - A_.innerIndexPtr());
  };
  for (auto& e : contributions_) e.value = index_of(e.a, e.b);
  diagonal_.resize(std::size_t(m));
  for (Eigen::Index j = 0; j < m; ++j) diagonal_[std::size_t(j)] = index_of(Index(j), Index(j));
  c_.resize(m);
  dl_.resize(m);
  history_.reserve(std::size_t(std::max(1, max_iterations_)) + 1);
  prepared(model);
}

void FastProjectionSolver::assemble() {
  const Real shift = 1e-10;
  Real* v = A_.valuePtr();
  std::fill(v, v + A_.nonZeros(), Real(0));
  for (const auto& e : contributions_)
    v[e.value] += e.w * constraints_.gradient(e.a, e.slot_a).dot(constraints_.gradient(e.b, e.slot_b));
  // A row whose gradient vanishes (a degenerate element) or rows that are dependent (a flat
  // triangle mesh, whose in-plane edges cannot all be independent) make A singular; a 1e-10
  // relative shift keeps the factorisation defined and moves no fixed point (C = 0 there).
  for (Index d : diagonal_) v[d] = v[d] > 0 ? v[d] * (1 + shift) : Real(1);
}

void FastProjectionSolver::solve(const Model& model, const StepData& data, State& state, StepReport& report) {
  auto& x = state.position;
  const Eigen::Index m = constraints_.size();
  for (std::size_t i = 0; i < x.size(); ++i) x[i] = data.inertial_target[i];  // kinematic: y = their target
  history_.clear();
  int it = 0;
  project_contacts(model, data, x);
  constraints_.evaluate(x, c_, true);
  Real relative = constraints_.max_scaled(c_);
  history_.push_back(relative);
  for (; it < max_iterations_ && relative > tolerance_ && m > 0; ++it) {
    assemble();
    if (!pattern_analyzed_) {
      ldlt_.analyzePattern(A_);
      pattern_analyzed_ = true;
    }
    ldlt_.factorize(A_);
    if (ldlt_.info() != Eigen::Success) break;
    dl_ = ldlt_.solve(c_);
    if (!dl_.allFinite()) break;
    // x -= W J^T dl (Goldenthal et al. 2007, Algorithm 1, line 5).
    for (Eigen::Index j = 0; j < m; ++j) {
      const auto& r = constraints_.row(j);
      for (int k = 0; k < r.arity; ++k) {
        const Index p = r.particle[k];
        x[p] -= (model.inverse_mass[p] * dl_[j]) * constraints_.gradient(j, k);
      }
    }
    project_contacts(model, data, x);
    constraints_.evaluate(x, c_, true);
    relative = constraints_.max_scaled(c_);
    history_.push_back(relative);
  }
  if (it >= max_iterations_ && relative > tolerance_) report.warnings |= warning_not_converged;
  last_iterations_ = it;
  last_relative_ = relative;
  last_violation_ = m > 0 ? c_.lpNorm<Eigen::Infinity>() : 0;
  report.iterations = it;
  report.primal_residual = last_relative_;
  report.constraint_residual = last_violation_;
}

void FastProjectionSolver::project_contacts(const Model& model, const StepData& data, std::vector<Vec3>& x) const {
  // Colliders: each particle's contacts in the collide stage's order (sorted by particle).
  for (const Contact& c : data.contacts) {
    const std::size_t i = std::size_t(c.particle);
    const Collider& collider = model.colliders[c.collider];
    const ColliderPose& pose = data.collider_pose[c.collider];
    if (collision::clear_of(collider, c, x[i], data.inertial_target[i])) continue;
    Index hint = c.triangle;
    const collision::NearbyTriangles near = collision::nearby_of(collider, c, data.collider_nearby);
    collision::project_contact(collider, pose, x[i], data.start_position[i], &hint, &near);
  }
  // Between bodies: the pairs in the broad phase's order (Gauss-Seidel, as pbd/xpbd).
  std::array<Vec3, 4> p, p0, dx;
  std::array<Real, 4> w;
  for (const SurfaceContact& c : data.surface_contacts) {
    for (std::size_t k = 0; k < 4; ++k) {
      const std::size_t i = std::size_t(c.particles[k]);
      p[k] = x[i];
      p0[k] = data.start_position[i];
      w[k] = model.inverse_mass[i];
    }
    if (!collision::project_surface_contact(c.kind, c.distance, model.contact.friction, p, p0, w, dx)) continue;
    for (std::size_t k = 0; k < 4; ++k) x[std::size_t(c.particles[k])] = p[k];
  }
}

void FastProjectionSolver::residuals(const Model& model, const State& state, const StepData& data, StepReport& report) {
  (void)model;
  (void)state;
  (void)data;
  report.primal_residual = last_relative_;
  report.constraint_residual = last_violation_;
}

}  // namespace taut
