#include "solvers/vbd/vbd_solver.hpp"

#include <taut/error.hpp>

#include <omp.h>

#include <algorithm>
#include <cmath>

namespace taut {

namespace {

VertexBlockDescentSolver::Start start_of(const std::string& s) {
  using S = VertexBlockDescentSolver::Start;
  if (s == "previous") return S::previous;
  if (s == "inertia") return S::inertia;
  if (s == "adaptive") return S::adaptive;
  return S::lower_potential;  // scene_parse admits only the four names
}

}  // namespace

VertexBlockDescentSolver::VertexBlockDescentSolver(const SolverDesc& desc, const Model& model)
    : potential_(model),
      start_(start_of(desc.initial_guess)),
      line_search_(desc.line_search),
      chebyshev_(desc.chebyshev),
      rho_(desc.chebyshev_rho),
      chebyshev_delay_(desc.chebyshev_delay) {
  if (desc.chebyshev_auto)
    throw InputError("solver.chebyshev", "vbd takes a given spectral radius (a number in (0, 1)), not \"auto\"");
  prepare(model);
}

void VertexBlockDescentSolver::prepare(const Model& model) {
  potential_ = IncrementalPotential(model);
  std::string reason;
  if (!potential_.is_energy(reason)) throw InputError("solver.name", "vbd needs a scene that is all energy; this one has " + reason);
  x_feasible_.resize(model.particle_count());
  const std::size_t n = model.particle_count();
  elements_ = potential_.elements();
  // Adjacency (CSR), counted then filled: vertex -> (element, local index).
  adjacency_begin_.assign(n + 1, 0);
  Index p[4];
  for (const ElementRef& e : elements_) {
    const int k = potential_.element_particles(e, p);
    for (int a = 0; a < k; ++a) ++adjacency_begin_[p[a] + 1];
  }
  for (std::size_t i = 0; i < n; ++i) adjacency_begin_[i + 1] += adjacency_begin_[i];
  adjacency_element_.resize(adjacency_begin_[n]);
  adjacency_local_.resize(adjacency_begin_[n]);
  std::vector<Index> next(adjacency_begin_.begin(), adjacency_begin_.end() - 1);
  for (std::size_t j = 0; j < elements_.size(); ++j) {
    const int k = potential_.element_particles(elements_[j], p);
    for (int a = 0; a < k; ++a) {
      adjacency_element_[next[p[a]]] = Index(j);
      adjacency_local_[next[p[a]]++] = std::uint8_t(a);
    }
  }
  // Greedy vertex colouring of the free vertices: the smallest colour no vertex sharing an
  // element with i has (pinned vertices do not move, so they constrain nothing).
  std::vector<int> color(n, -1);
  std::vector<char> taken;
  int colors = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (model.inverse_mass[i] <= 0) continue;
    taken.assign(std::size_t(colors) + 1, 0);
    for (Index a = adjacency_begin_[i]; a < adjacency_begin_[i + 1]; ++a) {
      const int k = potential_.element_particles(elements_[adjacency_element_[a]], p);
      for (int b = 0; b < k; ++b)
        if (color[p[b]] >= 0) taken[color[p[b]]] = 1;
    }
    int c = 0;
    while (taken[c]) ++c;
    color[i] = c;
    colors = std::max(colors, c + 1);
  }
  color_begin_.assign(colors + 1, 0);
  for (std::size_t i = 0; i < n; ++i)
    if (color[i] >= 0) ++color_begin_[color[i] + 1];
  for (int c = 0; c < colors; ++c) color_begin_[c + 1] += color_begin_[c];
  color_vertex_.resize(color_begin_[colors]);
  std::vector<Index> fill(color_begin_.begin(), color_begin_.end() - 1);
  for (std::size_t i = 0; i < n; ++i)
    if (color[i] >= 0) color_vertex_[fill[color[i]]++] = Index(i);
  x_prev_.resize(n);
  x_cur_.resize(n);
  coupled_.clear();
  coupled_.reserve(color_vertex_.size());
  coupled_mark_.assign(n, 0);
  zone_hit_.assign(n, 0);
  d_.resize(potential_.dofs());
  g_.resize(potential_.dofs());
  prepared(model);
}

// G restricted to x_i (the terms that depend on it): (m_i/2h^2)|x_i - y_i|^2 + sum_e E_e.
Real VertexBlockDescentSolver::local_potential(const Model& model, Index i, const std::vector<Vec3>& x) const {
  Real G = Real(0.5) * model.mass[i] * inv_h2_ * (x[i] - potential_.inertial_target()[i]).squaredNorm();
  for (Index a = adjacency_begin_[i]; a < adjacency_begin_[i + 1]; ++a)
    G += potential_.element_energy(elements_[adjacency_element_[a]], x);
  if (has_contacts_) G += potential_.contact_vertex_terms(i, x[i], nullptr, nullptr);
  if (has_body_contact_) G += potential_.surface_vertex_terms(i, x, nullptr, nullptr);
  return G;
}

// One vertex's block Newton step (Chen et al. 2024, eqs. 5-8), with an optional backtracking
// line search on the local potential (Armijo, c = 1e-4).
void VertexBlockDescentSolver::update_vertex(const Model& model, Index i, std::vector<Vec3>& x) {
  const Real m = model.mass[i] * inv_h2_;
  Vec3 f = -m * (x[i] - potential_.inertial_target()[i]);
  Mat3 H = m * Mat3::Identity();
  for (Index a = adjacency_begin_[i]; a < adjacency_begin_[i + 1]; ++a) {
    Vec3 g;
    Mat3 K;
    potential_.vertex_terms(elements_[adjacency_element_[a]], adjacency_local_[a], x, g, K);
    f -= g;
    H += K;
  }
  if (has_contacts_) {  // the vertex's barrier and lagged friction terms (PSD block)
    Vec3 g;
    Mat3 K;
    potential_.contact_vertex_terms(i, x[i], &g, &K);
    f -= g;
    H += K;
  }
  if (has_body_contact_ && coupled_mark_[std::size_t(i)]) {  // its pairs between bodies (PSD block)
    Vec3 g;
    Mat3 K;
    potential_.surface_vertex_terms(i, x, &g, &K);
    f -= g;
    H += K;
  }
  // H >= (m/h^2) I by construction; the test guards against non-finite input.
  const Real det = H.determinant();
  if (!(std::abs(det) > Real(1e-300)) || !std::isfinite(det)) return;
  Vec3 dx = H.inverse() * f;
  // The vertex's own bound: no step crosses its contacts or leaves its zone (1 without contacts).
  if (has_contacts_) dx *= potential_.max_vertex_step(i, x[i], dx);
  if (has_body_contact_) {  // its zone and its pairs between bodies, the other vertices fixed
    bool reached = false;
    dx *= potential_.max_surface_vertex_step(i, x, dx, reached);
    if (reached) zone_hit_[std::size_t(i)] = 1;
  }
  if (!line_search_) {
    x[i] += dx;
    return;
  }
  const Vec3 x0 = x[i];
  const Real G0 = local_potential(model, i, x);
  const Real slope = -f.dot(dx);  // grad G_i . dx < 0 (H is positive definite)
  // G_i is a sum of cancelling terms, known to ~1e-14 |G_i| (measured). Once the predicted
  // decrease is below 1e-12 |G_i| the test cannot tell a decrease from round-off and would freeze
  // the vertex short of its block minimiser (VBD's error then stalls near 1e-7); the step is
  // then tiny, the quadratic model exact far below that, and H >= the true block Hessian, so
  // the full step decreases G_i: take it.
  if (-slope <= Real(1e-12) * std::abs(G0)) {
    x[i] = x0 + dx;
    return;
  }
  Real step = 1;
  for (int ls = 0; ls < 20; ++ls, step *= Real(0.5)) {
    x[i] = x0 + step * dx;
    if (local_potential(model, i, x) <= G0 + Real(1e-4) * step * slope) return;
  }
  x[i] = x0;  // no decrease
}

// One sweep: every colour in turn; a colour's vertices share no element, so they update in
// parallel and read only vertices of other colours (same result for any thread count).
// With contact between bodies a pair joins vertices that the element colouring may have put in
// one colour (a sheet's vertex over the net's triangle): two of them updating at once would each
// read the other mid-update, and the result would depend on the threads. The colouring is not
// redone per detection (the pairs change every step and at every re-detection, a greedy
// colouring costs more than it saves at two threads); instead the vertices in a pair
// (coupled_) are left out of the coloured sweep and run serially after it, in colour order.
// The serial path runs the same order, so 1 and N threads give the same bits.
void VertexBlockDescentSolver::sweep(const Model& model, std::vector<Vec3>& x, int threads) {
  const std::size_t colors = color_count();
  const bool coupled = has_body_contact_;
  if (threads <= 1) {
    for (Index i : color_vertex_)
      if (!coupled || !coupled_mark_[std::size_t(i)]) update_vertex(model, i, x);
  } else {
#pragma omp parallel num_threads(threads)
    for (std::size_t c = 0; c < colors; ++c) {
      const Index begin = color_begin_[c], end = color_begin_[c + 1];
#pragma omp for schedule(static)
      for (Index k = begin; k < end; ++k)
        if (!coupled || !coupled_mark_[std::size_t(color_vertex_[k])]) update_vertex(model, color_vertex_[k], x);
    }
  }
  if (!coupled) return;
  for (Index i : coupled_) update_vertex(model, i, x);
  // A vertex whose zone cut its step: the pairs anew around the path to x (Newton's re-detection,
  // IncrementalPotential::redetect_surface), between sweeps, where no vertex is mid-update.
  bool reached = false;
  for (Index i : coupled_) reached = reached || zone_hit_[std::size_t(i)];
  if (!reached)
    for (Index i : color_vertex_) reached = reached || zone_hit_[std::size_t(i)];
  if (!reached) return;
  std::fill(zone_hit_.begin(), zone_hit_.end(), char(0));
  potential_.redetect_surface(x);
  couple_surface_vertices();
}

void VertexBlockDescentSolver::couple_surface_vertices() {
  for (Index i : coupled_) coupled_mark_[std::size_t(i)] = 0;
  coupled_.clear();
  for (Index i : color_vertex_)
    if (potential_.surface_pair_count(i) > 0) {
      coupled_.push_back(i);
      coupled_mark_[std::size_t(i)] = 1;
    }
}

void VertexBlockDescentSolver::solve(const Model& model, const StepData& data, State& state, StepReport& report) {
  const int iterations = data.iterations;
  const Real h = data.h;
  inv_h2_ = 1 / (h * h);
  // A colour's barrier costs more than it saves below ~512 vertices per thread.
  const int threads = std::max(1, std::min<int>(data.threads, int(color_vertex_.size() / 512)));
  last_threads_ = threads;
  auto& x = state.position;
  const auto& v = state.velocity;
  potential_.set_step(model, data);
  has_contacts_ = !model.colliders.empty();
  has_body_contact_ = model.contact.enabled();
  if (has_contacts_) potential_.make_feasible(x);  // a start on or inside a surface (a moving collider's sweep)
  if (has_contacts_ || has_body_contact_) x_feasible_ = x;
  if (has_body_contact_) couple_surface_vertices();
  const std::vector<Vec3>& y = potential_.inertial_target();
  switch (start_) {
    case Start::previous: break;
    case Start::inertia: x = y; break;
    case Start::lower_potential:
      if (potential_.value(y) < potential_.value(x)) x = y;
      break;
    case Start::adaptive: {
      // Paper sec. 3.7: x_n + h v_n + h^2 a~, a~ = g clamp(a_n . g / |g|^2, 0, 1) with
      // a_n = (v_n - v_(n-1))/h the last step's acceleration: a~ = g in free fall, 0 at rest
      // on a support. Written as y - h^2 g + h^2 a~, so y's damping is kept. v_(n-1) is in the
      // state (State::memory), so a restart is exact.
      const auto& previous = state.memory.previous_velocity;
      const bool have_previous = previous.size() == x.size();
      const Real g2 = model.gravity.squaredNorm();
      for (std::size_t i = 0; i < x.size(); ++i) {
        if (model.inverse_mass[i] <= 0) continue;
        Real scale = 1;
        if (have_previous && g2 > 0)
          scale = std::clamp((v[i] - previous[i]).dot(model.gravity) / (h * g2), Real(0), Real(1));
        x[i] = y[i] - (h * h) * (1 - scale) * model.gravity;
      }
      state.memory.previous_velocity = v;  // the pipeline sets v_(n+1) after this solve
      break;
    }
  }
  // A start inside a contact (y under a floor): that vertex starts from x_n instead.
  if (has_contacts_)
    for (std::size_t i = 0; i < x.size(); ++i)
      if (model.inverse_mass[i] > 0 && !potential_.vertex_feasible(Index(i), x[i])) x[i] = x_feasible_[i];
  // A start that x_n does not reach without crossing a pair between bodies (y through the other
  // cloth) or leaving a zone: the whole start is x_n's (a pair couples two vertices, so no vertex
  // alone can be reset).
  if (has_body_contact_ && !potential_.reachable(x_feasible_, x, d_)) x = x_feasible_;
  if (observer_) observer_(0, x);
  if (chebyshev_) {
    x_prev_ = x;
    x_cur_ = x;
  }
  Real omega = 1;
  for (int k = 0; k < iterations; ++k) {
    sweep(model, x, threads);
    if (chebyshev_) {
      // x_j = omega_j (x^_j - x_(j-2)) + x_(j-2), omega from the spectral radius rho (Wang
      // 2015, eq. 12; VBD sec. 3.8), after `chebyshev_delay` plain sweeps.
      const int j = k + 1;
      omega = j < chebyshev_delay_ ? 1 : j == chebyshev_delay_ ? 2 / (2 - rho_ * rho_) : 4 / (4 - rho_ * rho_ * omega);
      if (omega != 1 && has_body_contact_) {
        // Pairs couple vertices: the extrapolation is taken whole where the whole move crosses no
        // pair, no collider and no zone (IncrementalPotential::max_step reaches 1), else not at all.
        for (std::size_t i = 0; i < x.size(); ++i)
          if (const Index f = potential_.dof(Index(i)); f >= 0) d_.segment<3>(f) = (omega - 1) * (x[i] - x_prev_[i]);
        if (potential_.max_step(x, d_) >= 1)
          for (std::size_t i = 0; i < x.size(); ++i)
            if (potential_.dof(Index(i)) >= 0) x[i] = omega * (x[i] - x_prev_[i]) + x_prev_[i];
      } else if (omega != 1 && !has_contacts_)
        for (std::size_t i = 0; i < x.size(); ++i) x[i] = omega * (x[i] - x_prev_[i]) + x_prev_[i];
      else if (omega != 1 && has_contacts_)  // an extrapolation into a contact is not taken
        for (std::size_t i = 0; i < x.size(); ++i) {
          const Vec3 e = omega * (x[i] - x_prev_[i]) + x_prev_[i];
          if (model.inverse_mass[i] > 0 && potential_.vertex_feasible(Index(i), e)) x[i] = e;
        }
      x_prev_.swap(x_cur_);
      x_cur_ = x;
    }
    if (observer_) observer_(k + 1, x);
  }
  report.iterations = iterations;
}

void VertexBlockDescentSolver::residuals(const Model& model, const State& state, const StepData& data,
                                         StepReport& report) {
  (void)model;
  (void)data;
  potential_.gradient(state.position, g_);
  report.primal_residual = g_.norm();
}

}  // namespace taut
