#include "solvers/projective/projective_solver.hpp"

#include <taut/error.hpp>

#include "elements/element_types.hpp"

#include <omp.h>

namespace taut {

ProjectiveSolver::ProjectiveSolver(const SolverDesc& desc, const Model& model)
    : potential_(model) {
  (void)desc;
  prepare(model);
}

void ProjectiveSolver::prepare(const Model& model) {
  potential_ = IncrementalPotential(model);
  std::string reason;
  if (!potential_.is_energy(reason)) throw InputError("solver.name", "projective needs a scene that is all energy; this one has " + reason);
  // Energies not of projective form (Bouaziz et al. 2014, eq. 5): each element type says which.
  if (const char* why = elements::first_refusal(
          model, []<class E>(const typename E::Batch& b, Index) -> const char* { return E::projective_refusal(b); }))
    throw InputError("solver.name", std::string("projective: ") + why);
  system_.emplace(model, ProjectiveWeights{});
  x_start_.resize(model.particle_count());
  // One slot per element particle for the local step's w A^T p, batch by batch in table order.
  std::size_t slots = 0;
  elements::for_each_element_type([&]<class E>() {
    if constexpr (requires { &E::projective_rhs; })
      for (const auto& batch : E::batches(model)) slots += E::arity * batch.size();
  });
  local_.resize(slots);
  rhs0_.resize(system_->free_count(), 3);
  rhs_.resize(system_->free_count(), 3);
  solution_.resize(system_->free_count(), 3);
  g_.resize(potential_.dofs());
  d_.resize(potential_.dofs());
  trial_.resize(model.particle_count());
  prepared(model);
}

void ProjectiveSolver::solve(const Model& model, const StepData& data, State& state, StepReport& report) {
  const Real h = data.h;
  system_->factor(h);  // a no-op while h is unchanged
  auto& x = state.position;
  // The constant part of the global step's right-hand side, M y/h^2 - (pinned particles'
  // couplings); the pins' k target comes with the local step.
  potential_.set_step(model, data);
  const auto& y = potential_.inertial_target();
  x_start_ = data.start_position;  // for residuals()
  for (std::size_t i = 0; i < x.size(); ++i)
    if (const Index f = system_->free_index(Index(i)); f >= 0) rhs0_.row(f) = model.mass[i] / (h * h) * y[i].transpose();
  system_->couple_pinned(model, x, rhs0_);
  const bool contacts = !model.colliders.empty() || model.contact.enabled();
  if (!model.colliders.empty()) potential_.make_feasible(x);  // a start on or inside a surface (a moving collider's sweep)
  if ((guess_ == InitialGuess::inertial_target ||
       (guess_ == InitialGuess::lower_potential && potential_.gradient(y, g_) < potential_.gradient(x, g_))) &&
      (!contacts || (model.contact.enabled() ? potential_.reachable(x, y, d_) : potential_.feasible(y))))
    x = y;  // with contact between bodies, only a y that x_n reaches without crossing a pair
  if (observer_) observer_(0, x);
  // Solve: local projections and the prefactored global step.
  for (int it = 1; it <= data.iterations; ++it) {
    iterate(model, x, data.threads);
    if (observer_) observer_(it, x);
  }
  report.iterations = data.iterations;
}

void ProjectiveSolver::iterate(const Model& model, std::vector<Vec3>& x, int threads) {
  rhs_ = rhs0_;
  // Local step (Bouaziz et al. 2014, sec. 4): every element's w A^T p from its projection p of
  // A x (the element table's projective_rhs), each independent of the others, then gathered in
  // element order, so that the sum does not depend on the thread count.
  const elements::ElementContext context{potential_.pin_target().data(), model.rest_position.data()};
  const ProjectiveWeights weights{};
  Vec3* slot = local_.data();
  elements::for_each_element_type([&]<class E>() {
    if constexpr (requires { &E::projective_rhs; })
      for (const auto& batch : E::batches(model)) {
        const auto n = std::ptrdiff_t(batch.size());
#pragma omp parallel for num_threads(threads) schedule(static) if (threads > 1 && n > 512)
        for (std::ptrdiff_t j = 0; j < n; ++j)
          E::projective_rhs(batch, Index(j), elements::gather(x, E::particles(batch, Index(j))), context, weights,
                            slot + E::arity * j);
        for (std::ptrdiff_t j = 0; j < n; ++j) {
          const auto p = E::particles(batch, Index(j));
          for (int k = 0; k < E::arity; ++k)
            if (const Index f = system_->free_index(p[k]); f >= 0) rhs_.row(f) += slot[E::arity * j + k].transpose();
        }
        slot += E::arity * n;
      }
  });
  // Contacts: the barrier's and friction's forces at x join the right-hand side.
  if (!model.colliders.empty()) {
    Index last = -1;  // a particle's pairs are consecutive: its terms are summed once
    for (const BarrierPair& p : potential_.contacts()) {
      if (p.particle == last) continue;
      last = p.particle;
      if (const Index f = system_->free_index(p.particle); f >= 0) {
        Vec3 g;
        potential_.contact_vertex_terms(p.particle, x[std::size_t(p.particle)], &g, nullptr);
        rhs_.row(f) -= g.transpose();
      }
    }
  }
  // Contact between bodies: each particle's pairs' forces at x (surface_vertex_terms' gradient
  // rows, the helper VBD's vertex blocks use).
  if (model.contact.enabled())
    for (std::size_t i = 0; i < x.size(); ++i)
      if (potential_.surface_pair_count(Index(i)) > 0)
        if (const Index f = system_->free_index(Index(i)); f >= 0) {
          Vec3 g;
          potential_.surface_vertex_terms(Index(i), x, &g, nullptr);
          rhs_.row(f) -= g.transpose();
        }
  // Global step.
  system_->solve(rhs_, solution_);
  if (!model.colliders.empty() || model.contact.enabled()) {
    contact_step(x);
    return;
  }
  for (std::size_t i = 0; i < x.size(); ++i)
    if (const Index f = system_->free_index(Index(i)); f >= 0) x[i] = solution_.row(f).transpose();
}

void ProjectiveSolver::contact_step(std::vector<Vec3>& x) {
  for (std::size_t i = 0; i < x.size(); ++i)
    if (const Index f = system_->free_index(Index(i)); f >= 0)
      d_.segment<3>(potential_.dof(Index(i))) = solution_.row(f).transpose() - x[i];
  const Real G = potential_.gradient(x, g_);
  const Real slope = g_.dot(d_);
  if (!(slope < 0)) return;  // at the minimiser to round-off
  Real t = potential_.max_step(x, d_);
  for (int ls = 0; ls < 40; ++ls, t *= Real(0.5)) {
    for (std::size_t i = 0; i < x.size(); ++i) {
      const Index k = potential_.dof(Index(i));
      trial_[i] = k < 0 ? x[i] : Vec3(x[i] + t * d_.segment<3>(k));
    }
    if (potential_.value(trial_) <= G + Real(1e-4) * t * slope) {
      x.swap(trial_);
      // A step cut short by a surface particle's zone: the pairs between bodies anew around the
      // path to x (as Newton's), so that the next iterations have room.
      if (potential_.surface_zone_reached()) potential_.redetect_surface(x);
      return;
    }
  }
}

void ProjectiveSolver::residuals(const Model& model, const State& state, const StepData& data, StepReport& report) {
  (void)model;
  (void)data;
  if (potential_.step_size() <= 0) return;  // no step yet
  const Real g0 = std::sqrt([&] {
    potential_.gradient(x_start_, g_);
    return g_.squaredNorm();
  }());
  potential_.gradient(state.position, g_);
  report.primal_residual = g_.norm();
  report.constraint_residual = g0 > 0 ? report.primal_residual / g0 : 0;
}

}  // namespace taut
