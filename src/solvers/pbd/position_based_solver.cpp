// The position-based solve (METHODS.md sections 3-4) of one substep of the step pipeline
// (include/taut/solver.hpp), which has predicted y and found the contacts:
//   start     x <- y, lambda <- 0
//   iterate   project distance, bending and pin batches colour by colour, then the contacts
// (the pipeline then sets v = (x - x_n) / h).
// Constraints are stored colour by colour (model/coloring.hpp). A sweep takes each colour in
// blocks of `lanes` constraints: gather the particles' rows (the solver's copy of x with the
// inverse masses), run the kernel across the lanes (vectorised), store the corrected rows.
// Constraints of one colour share no particle, so a block is exact Gauss-Seidel, and blocks of
// one colour may run on different threads with bit-identical results.
#include "solvers/pbd/position_based_solver.hpp"

#include <taut/error.hpp>

#include "collision/body_contact.hpp"
#include "collision/contacts.hpp"
#include "elements/element_types.hpp"

#include "solvers/pbd/projection_blocks.hpp"
#include "solvers/schedule/anderson.hpp"
#include "solvers/schedule/colors.hpp"
#include "solvers/schedule/rows.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>

namespace taut {

namespace {
using schedule::at;
using schedule::for_each_index;
using schedule::row;
using schedule::Sweep;
}  // namespace

IterationScheme parse_scheme(const std::string& name) {
  if (name == "gauss-seidel") return IterationScheme::gauss_seidel;
  if (name == "colored-gauss-seidel") return IterationScheme::colored_gauss_seidel;
  if (name == "symmetric-gauss-seidel") return IterationScheme::symmetric_gauss_seidel;
  if (name == "colored-symmetric-gauss-seidel") return IterationScheme::colored_symmetric_gauss_seidel;
  if (name == "jacobi") return IterationScheme::jacobi;
  throw InputError("solver.scheme", "unknown scheme '" + name + "'");
}

PositionBasedSolver::PositionBasedSolver(PositionBasedKind kind, const SolverDesc& desc, const Model& model)
    : kind_(kind), scheme_(parse_scheme(desc.scheme)), relaxation_(desc.relaxation),
      primal_correction_(desc.primal_correction && kind == PositionBasedKind::xpbd), desc_(desc) {
  prepare(model);
}

void PositionBasedSolver::prepare(const Model& model) {
  const std::size_t n = model.particle_count();
  contact_dx_.resize(n);
  moved_sq_.resize(n);
  accumulated_dx_.resize(n);
  if (primal_correction_) {
    restore_force_.resize(n);
    restore_start_.resize(n);
  }
  rows_.resize(row * n);
  accumulated_rows_.assign(row * n, Real(0));
  scales_for_iterations_ = -1;
  // Multipliers and scales per element type and batch; threads pay a barrier per colour: below
  // ~4k constraints per thread they cost more than they save, so small models run on fewer
  // threads (results do not depend on the count).
  work_ = model.particle_count();
  elements::for_each_element_type([&]<class E>() {
    const auto batches = E::batches(model);
    auto& lambda = lambda_[std::size_t(E::kind)];
    auto& scale = scale_[std::size_t(E::kind)];
    lambda.assign(batches.size(), {});
    scale.assign(batches.size(), {});
    for (std::size_t b = 0; b < batches.size(); ++b) {
      lambda[b].assign(batches[b].size() * std::size_t(E::multipliers(batches[b])), Real(0));
      scale[b].assign(batches[b].size(), Real(0));
      work_ += std::size_t(E::projection_cost) * batches[b].size();
    }
  });
  if (desc_.chebyshev) {
    for (int k = 0; k < 2; ++k) {
      cheb_x_[k].resize(n);
      cheb_lambda_[k] = lambda_;
    }
    cheb_rho_ = desc_.chebyshev_auto ? 0 : desc_.chebyshev_rho;
  }
  if (primal_correction_) prepare_anderson(model);
  prepared(model);
}

std::string PositionBasedSolver::name() const { return kind_ == PositionBasedKind::pbd ? "pbd" : "xpbd"; }

std::string PositionBasedSolver::residual_name() const {
  return kind_ == PositionBasedKind::pbd ? "constraint_norm" : "xpbd_primal";
}

// PBD: stiffness k acts per iteration; k' = 1 - (1 - k)^(1/n) makes the total effect after n
// iterations independent of n (Mueller et al. 2007, sec. 3.3) -- but not of h.
// Jacobi: each constraint's step is scaled by omega / (largest number of constraints on any of
// its particles). One factor per constraint keeps the correction along M^-1 grad C^T, so momentum
// is conserved and XPBD's x - y = M^-1 grad C^T lambda still holds, unlike per-particle averaging.
void PositionBasedSolver::update_scales(const Model& model, int iterations) {
  if (iterations == scales_for_iterations_) return;
  scales_for_iterations_ = iterations;
  const bool pbd = kind_ == PositionBasedKind::pbd;
  std::vector<int> valence;
  if (scheme_ == IterationScheme::jacobi) {
    valence.assign(model.particle_count(), 0);
    elements::for_each_element_type([&]<class E>() {
      elements::for_each_element_of<E>(model, [&](const auto& batch, std::size_t, Index j) {
        for (Index i : E::moved(batch, j)) ++valence[i];
      });
    });
  }
  elements::for_each_element_type([&]<class E>() {
    elements::for_each_element_of<E>(model, [&](const auto& batch, std::size_t b, Index j) {
      Real k = relaxation_ * (pbd ? 1 - std::pow(1 - E::pbd_stiffness(batch, j), Real(1) / iterations) : Real(1));
      if (!valence.empty()) {
        int most = 1;
        for (Index i : E::moved(batch, j)) most = std::max(most, valence[i]);
        k /= most;
      }
      scale_[std::size_t(E::kind)][b][std::size_t(j)] = k;
    });
  });
}

// The iterate of the primal-corrected iteration as one flat vector: x, y, z of every particle,
// then every multiplier in element-type and batch order. Weights for Anderson's norm: the
// mass on positions and 1/m (m the mean free mass) on multipliers, so that both parts measure
// M-weighted displacement (dx = w grad C dlambda).
void PositionBasedSolver::prepare_anderson(const Model& model) {
  const std::size_t n = model.particle_count();
  std::size_t dim = 3 * n;
  for (const auto& per_batch : lambda_)
    for (const auto& l : per_batch) dim += l.size();
  Real mass_sum = 0;
  std::size_t free = 0;
  for (std::size_t i = 0; i < n; ++i)
    if (model.inverse_mass[i] > 0) {
      mass_sum += model.mass[i];
      ++free;
    }
  const Real mean_mass = free ? mass_sum / Real(free) : Real(1);
  std::vector<Real> weight(dim, 1 / mean_mass);
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t d = 0; d < 3; ++d) weight[3 * i + d] = model.inverse_mass[i] > 0 ? model.mass[i] : Real(0);
  anderson_.prepare(desc_.anderson, weight);
  anderson_z_.assign(dim, 0);
  anderson_image_.assign(dim, 0);
}

void PositionBasedSolver::gather_iterate(std::vector<Real>& z) const {
  std::size_t k = 0;
  const std::size_t n = rows_.size() / row;
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t d = 0; d < 3; ++d) z[k++] = rows_[row * i + d];
  for (const auto& per_batch : lambda_)
    for (const auto& l : per_batch)
      for (Real v : l) z[k++] = v;
}

void PositionBasedSolver::scatter_iterate(const std::vector<Real>& z) {
  std::size_t k = 0;
  const std::size_t n = rows_.size() / row;
  for (std::size_t i = 0; i < n; ++i, k += 3)
    if (rows_[row * i + 3] > 0)
      for (std::size_t d = 0; d < 3; ++d) rows_[row * i + d] = z[k + d];
  for (auto& per_batch : lambda_)
    for (auto& l : per_batch)
      for (Real& v : l) v = z[k++];
}

void PositionBasedSolver::zero_multipliers() {
  for (auto& type : lambda_)
    for (auto& batch : type) std::fill(batch.begin(), batch.end(), Real(0));
}

// The iteration starts from the prediction, every multiplier from 0.
void PositionBasedSolver::start(const Model& model, const StepData& data, std::vector<Vec3>& x) {
  for (std::size_t i = 0; i < x.size(); ++i)
    if (model.inverse_mass[i] != 0) x[i] = data.inertial_target[i];
  std::fill(contact_dx_.begin(), contact_dx_.end(), Vec3::Zero());
  zero_multipliers();
  // The neo-Hookean pair is not zero at rest (C_D = sqrt(3), C_H = 1 - gamma): from lambda = 0 it
  // needs iterations to build the balancing multipliers (docs/solvers.md).
}

void PositionBasedSolver::load_rows(const Model& model, const std::vector<Vec3>& x) {
  for (std::size_t i = 0; i < x.size(); ++i) {
    at(rows_.data(), Index(i)) = x[i];
    rows_[row * i + 3] = model.inverse_mass[i];
  }
}

void PositionBasedSolver::store_rows(std::vector<Vec3>& x) const {
  for (std::size_t i = 0; i < x.size(); ++i) x[i] = at(rows_.data(), Index(i));
}

void PositionBasedSolver::iterate(const Model& model, const StepData& data, std::vector<Vec3>& x, int threads) {
  load_rows(model, x);
  iterate_rows(model, data, threads);
  store_rows(x);
}

void PositionBasedSolver::iterate_rows(const Model& model, const StepData& data, int threads) {
  const bool serial = scheme_ == IterationScheme::gauss_seidel || scheme_ == IterationScheme::symmetric_gauss_seidel;
  const bool symmetric = scheme_ == IterationScheme::symmetric_gauss_seidel ||
                         scheme_ == IterationScheme::colored_symmetric_gauss_seidel;
  if (serial) threads = 1;
  // Contact between bodies after each sweep's elements: pairs share particles, so one thread
  // projects them all, in the broad phase's order (Gauss-Seidel; the same bits on any thread
  // count). Kept out of sweep(): its code, and so the bits of scenes without contact, stay as
  // they were (the compiler's inlining and FMA contraction there). The collider contacts come
  // last, after the pairs: a pair's correction (a layer pushed down onto the one below) would
  // otherwise leave the bottom layer inside the ground or a shell at the iteration's end, and
  // at the substep's (the world's surfaces are the hard constraints; a pair's thickness
  // gives way first).
  const bool pairs = !data.surface_contacts.empty();
  if (threads > 1) {
#pragma omp parallel num_threads(threads)
    {
      sweep<true>(model, data, false, !pairs);
      if (pairs) {
#pragma omp single
        project_surface_contacts(model, data);
        project_collider_contacts<true>(model, data);
      }
      if (symmetric) {
        sweep<true>(model, data, true, !pairs);
        if (pairs) {
#pragma omp single
          project_surface_contacts(model, data);
          project_collider_contacts<true>(model, data);
        }
      }
    }
  } else {
    sweep<false>(model, data, false, !pairs);
    if (pairs) {
      project_surface_contacts(model, data);
      project_collider_contacts<false>(model, data);
    }
    if (symmetric) {
      sweep<false>(model, data, true, !pairs);
      if (pairs) {
        project_surface_contacts(model, data);
        project_collider_contacts<false>(model, data);
      }
    }
  }
}

// One sweep over every batch; backward visits batches and colours in reverse (the second half
// of a symmetric Gauss-Seidel iteration).
template <bool Parallel>
void PositionBasedSolver::sweep(const Model& model, const StepData& data, bool backward, bool collider_contacts) {
  const Real h = data.h;
  const bool xpbd = kind_ == PositionBasedKind::xpbd;
  const bool jacobi = scheme_ == IterationScheme::jacobi;
  Real* x = rows_.data();
  Real* acc = accumulated_rows_.data();
  const Sweep s{x, jacobi ? acc : x, model.inverse_mass.data(), xpbd ? 1 / (h * h) : Real(0), xpbd,
                data.pin_target.data(), contact_dx_.data()};
  const Index n = Index(model.particle_count());
  if (jacobi) for_each_index<Parallel>(n, [&](Index i) { at(acc, i).setZero(); });
  // Every element type in list order (backward: types, batches and colours reversed).
  elements::for_each_element_type(
      [&]<class E>() {
        const auto batches = E::batches(model);
        for (std::size_t k = 0; k < batches.size(); ++k) {
          const std::size_t b = backward ? batches.size() - 1 - k : k;
          pbd::sweep_batch<Parallel>(batches[b], lambda_[std::size_t(E::kind)][b].data(),
                                scale_[std::size_t(E::kind)][b].data(), s, backward);
        }
      },
      backward);
  if (jacobi) for_each_index<Parallel>(n, [&](Index i) { at(x, i) += at(acc, i); });
  if (collider_contacts) project_collider_contacts<Parallel>(model, data);
}

template <bool Parallel>
void PositionBasedSolver::project_collider_contacts(const Model& model, const StepData& data) {
  Real* x = rows_.data();
  // Contacts (the collide stage's list, sorted by particle) touch one particle each: every
  // scheme visits them alike, one particle's run of contacts per task, in parallel.
  const std::vector<Contact>& contacts = data.contacts;
  const Index nc = Index(contacts.size());
  if (nc > 0)
    for_each_index<Parallel>(nc, [&](Index k) {
      const Index i = contacts[std::size_t(k)].particle;
      if (k > 0 && contacts[std::size_t(k) - 1].particle == i) return;  // not the first of its run
      Vec3 p = at(x, i);
      for (Index q = k; q < nc && contacts[std::size_t(q)].particle == i; ++q) {
        const Contact& c = contacts[std::size_t(q)];
        // Still clear of its collider since y (collision::clear_of): nothing to project, no search.
        if (collision::clear_of(model.colliders[c.collider], c, p, data.inertial_target[std::size_t(i)])) continue;
        // A mesh's search starts from the triangle nearest y, and runs over the triangles near y
        // while p stays close to it (Contact::nearby_first).
        const Collider& collider = model.colliders[c.collider];
        const ColliderPose& pose = data.collider_pose[c.collider];
        Index hint = c.triangle;
        const collision::NearbyTriangles near =
            collision::nearby_of(collider, c, data.collider_nearby);
        contact_dx_[std::size_t(i)] +=
            collision::project_contact(collider, pose, p, data.start_position[std::size_t(i)], &hint, &near);
      }
      at(x, i) = p;
    });
}

[[gnu::noinline]] void PositionBasedSolver::project_surface_contacts(const Model& model, const StepData& data) {
  const auto clock_start = std::chrono::steady_clock::now();
  Real* x = rows_.data();
  const Real mu = model.contact.friction;
  std::array<Vec3, 4> p, p0, dx;
  std::array<Real, 4> w;
  const auto& contacts = data.surface_contacts;
  const auto& y = data.inertial_target;
  // Each pair's gap at y from the collide stage (collision::BodyContactScratch): a pair whose
  // gap there exceeds its distance by more than its two primitives have moved since (the
  // largest |x - y| of each) is apart now, so its projection (which would do nothing) is
  // skipped; most candidates are apart in most iterations.
  const Real* gap_y = data.body_contact && data.body_contact->gap_at_prediction.size() == contacts.size()
                          ? data.body_contact->gap_at_prediction.data() : nullptr;
  // |x - y|^2 of every surface particle, kept up to date as pairs move them: four loads a pair
  // instead of four positions and their predictions.
  Real* moved = moved_sq_.data();
  if (gap_y)
    for (Index i : model.contact.vertices) moved[i] = (at(x, i) - y[std::size_t(i)]).squaredNorm();
  for (std::size_t q = 0; q < contacts.size(); ++q) {
    const SurfaceContact& c = contacts[q];
    if (gap_y) {
      const Real room = gap_y[q] - c.distance;
      if (room > 0) {
        const auto& i = c.particles;
        const bool vt = c.kind == SurfaceContactKind::vertex_triangle;
        const Real ma = vt ? moved[i[0]] : std::max(moved[i[0]], moved[i[1]]);
        const Real mb = vt ? std::max({moved[i[1]], moved[i[2]], moved[i[3]]}) : std::max(moved[i[2]], moved[i[3]]);
        if (std::sqrt(ma) + std::sqrt(mb) < room) continue;
      }
    }
    for (std::size_t k = 0; k < 4; ++k) {
      const Index i = c.particles[k];
      p[k] = at(x, i);
      p0[k] = data.start_position[std::size_t(i)];
      w[k] = x[row * std::size_t(i) + 3];
    }
    if (!collision::project_surface_contact(c.kind, c.distance, mu, p, p0, w, dx)) continue;
    for (std::size_t k = 0; k < 4; ++k) {
      const Index i = c.particles[k];
      at(x, i) = p[k];
      contact_dx_[std::size_t(i)] += dx[k];
      moved[i] = (p[k] - y[std::size_t(i)]).squaredNorm();
    }
  }
  pair_projection_ms_ += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - clock_start).count();
}

// Chebyshev semi-iterative acceleration (Wang 2015, eq. 11-12) after iteration k produced q^:
//   q_(k+1) = omega_(k+1) (q^_(k+1) - q_(k-1)) + q_(k-1),
//   omega = 1 for k < delay, 2/(2 - rho^2) at k = delay, then 4/(4 - rho^2 omega).
// Multipliers are extrapolated with the positions, which keeps x - y = M^-1 grad C^T lambda.
void PositionBasedSolver::chebyshev(const Model& model, std::vector<Vec3>& x, int k) {
  (void)model;
  auto& [prev_x, cur_x] = cheb_x_;
  if (k == 0) {
    cur_x = x;
    cheb_lambda_[1] = lambda_;
    cheb_omega_ = 1;
    return;
  }
  const int delay = desc_.chebyshev_delay;
  if (k < delay) cheb_omega_ = 1;
  else if (k == delay) cheb_omega_ = 2 / (2 - cheb_rho_ * cheb_rho_);
  else cheb_omega_ = 4 / (4 - cheb_rho_ * cheb_rho_ * cheb_omega_);
  const Real w = cheb_omega_;
  auto extrapolate = [w](auto& now, auto& prev, auto& cur) {
    for (std::size_t i = 0; i < now.size(); ++i) {
      if (w != 1) now[i] = w * (now[i] - prev[i]) + prev[i];
      prev[i] = cur[i];
      cur[i] = now[i];
    }
  };
  extrapolate(x, prev_x, cur_x);
  for (std::size_t t = 0; t < lambda_.size(); ++t)
    for (std::size_t b = 0; b < lambda_[t].size(); ++b)
      extrapolate(lambda_[t][b], cheb_lambda_[0][t][b], cheb_lambda_[1][t][b]);
}

// chebyshev "auto": the spectral radius of the plain iteration, estimated once, at the first
// substep, like a power method: run `probe` plain iterations from the prediction and take
// rho = (|dq_K| / |dq_(K-m)|)^(1/m) over the last m updates (|.| mass-weighted), times 0.95
// because overestimating rho makes the acceleration diverge (Wang 2015, sec. 4.2). The state
// is restored afterwards, so the step itself is unchanged apart from the acceleration.
void PositionBasedSolver::estimate_spectral_radius(const Model& model, const StepData& data, std::vector<Vec3>& x,
                                                   int threads) {
  constexpr int probe = 24, window = 8;
  const std::vector<Vec3> x0 = x, contact0 = contact_dx_;
  std::vector<Vec3> previous = x;
  std::vector<Real> update(probe);
  for (int k = 0; k < probe; ++k) {
    iterate(model, data, x, threads);
    Real u = 0;
    for (std::size_t i = 0; i < x.size(); ++i) u += model.mass[i] * (x[i] - previous[i]).squaredNorm();
    update[k] = std::sqrt(u);
    previous = x;
  }
  const Real ratio = update[probe - 1 - window] > 0
                         ? std::pow(update[probe - 1] / update[probe - 1 - window], Real(1) / window) : 0;
  cheb_rho_ = std::clamp(Real(0.95) * ratio, Real(0), Real(0.99));
  x = x0;
  contact_dx_ = contact0;
  zero_multipliers();
}

// grad C(x)^T lambda of every element into f (per particle); returns the sum of |C + alpha~ lambda|^2
// (inv_h2 = 1/h^2 for XPBD's residual, 0 for PBD's |C|; tethers: their violation of C <= 0).
Real PositionBasedSolver::constraint_forces(const Model& model, const std::vector<Vec3>& x, const StepData& data,
                                            Real inv_h2, std::vector<Vec3>& f) const {
  std::fill(f.begin(), f.end(), Vec3::Zero());
  Real residual2 = 0;
  const elements::ElementContext context{data.pin_target.data()};
  elements::for_each_element_type([&]<class E>() {
    elements::for_each_element_of<E>(model, [&](const auto& batch, std::size_t b, Index j) {
      const auto p = E::particles(batch, j);
      const Real* lambda = lambda_[std::size_t(E::kind)][b].data() + std::size_t(j) * std::size_t(E::multipliers(batch));
      Vec3 fe[E::arity];
      residual2 += E::constraint_force(batch, j, elements::gather(x, p), context, inv_h2, lambda, fe);
      for (int k = 0; k < E::arity; ++k) f[p[k]] += fe[k];
    });
  });
  return residual2;
}

// The primal restore (Macklin et al. 2016, eq. 15 with g kept): the step d = -M^-1 g(x) to
//   x1 = y + M^-1 grad C(x)^T lambda + (contact displacement),
// g(x) = M (x - y - contact dx) - grad C(x)^T lambda the primal residual, whose zero with
// C + alpha~ lambda = 0 is the minimiser of G. Taken whole (x <- x1) it is a fixed-point step
// with the constraint Hessian K = sum lambda_j d2C_j dropped: the exact step solves
// (M - K) d = -g. Linearised at the solution, the restore-then-sweep iteration multiplies the
// error by P M^-1 K (P: the sweep's projection onto the constraints' tangent space), and under
// tension the eigenvalues of M^-1 K are about -h^2 T / (m l) (transverse waves crossing a cell
// in less than a step): beyond 1 in size it overshoots and diverges (docs/solvers.md, issue 12).
// Safeguard: take x <- x + beta d with the beta in [0, 1] that minimises the linear model of the
// residual |g(x + beta d)|^2_(M^-1) ~ |g0 + beta (g1 - g0)|^2, g1 = g(x1) from one more pass
// (a minimal-residual step along d). beta = 1 where K is small (the plain restore), damped where
// it overshoots, 0 (the plain XPBD iterate is kept) where the restore would not lower it.
void PositionBasedSolver::restore_primal(const Model& model, const StepData& data, std::vector<Vec3>& x) {
  const auto& w = model.inverse_mass;
  const auto& m = model.mass;
  const auto& y = data.inertial_target;
  const Real inv_h2 = 1 / (data.h * data.h);
  auto& f0 = accumulated_dx_;  // grad C(x)^T lambda per particle
  auto& f1 = restore_force_;   // grad C(x1)^T lambda
  auto& x0 = restore_start_;
  constraint_forces(model, x, data, inv_h2, f0);
  for (std::size_t i = 0; i < x.size(); ++i) {
    x0[i] = x[i];
    if (w[i] > 0) x[i] = y[i] + w[i] * f0[i] + contact_dx_[i];
  }
  constraint_forces(model, x, data, inv_h2, f1);
  Real slope = 0, curvature = 0;  // <g0, g1 - g0> and |g1 - g0|^2, M^-1-weighted
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (w[i] == 0) continue;
    const Vec3 g0 = m[i] * (x0[i] - y[i] - contact_dx_[i]) - f0[i];
    const Vec3 g1 = m[i] * (x[i] - y[i] - contact_dx_[i]) - f1[i];
    slope += w[i] * g0.dot(g1 - g0);
    curvature += w[i] * (g1 - g0).squaredNorm();
  }
  const Real beta = curvature > 0 ? std::clamp(-slope / curvature, Real(0), Real(1)) : Real(1);
  if (beta == 1) return;
  for (std::size_t i = 0; i < x.size(); ++i)
    if (w[i] > 0) x[i] = x0[i] + beta * (x[i] - x0[i]);
}

void PositionBasedSolver::residuals(const Model& model, const State& state, const StepData& data, StepReport& report) {
  const auto& x = state.position;
  const Real h = data.h;
  if (h <= 0) return;  // no step yet
  const auto& w = model.inverse_mass;
  const bool xpbd = kind_ == PositionBasedKind::xpbd;
  // Constraint residual r = C + alpha~ lambda (XPBD) or C (PBD), and grad C^T lambda.
  std::vector<Vec3>& f = accumulated_dx_;  // scratch, sized once
  report.constraint_residual = std::sqrt(constraint_forces(model, x, data, xpbd ? 1 / (h * h) : Real(0), f));
  if (!xpbd) {
    report.primal_residual = report.constraint_residual;
    return;
  }
  // Primal residual g = M (x - y) - grad C^T lambda - M (contact displacement).
  Real g2 = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (w[i] == 0) continue;
    g2 += (model.mass[i] * (x[i] - data.inertial_target[i] - contact_dx_[i]) - f[i]).squaredNorm();
  }
  report.primal_residual = std::sqrt(g2);
}

void PositionBasedSolver::solve(const Model& model, const StepData& data, State& state, StepReport& report) {
  const int iterations = data.iterations;
  const int threads = std::max(1, std::min<int>(data.threads, int(work_ / 4096)));
  update_scales(model, iterations);
  pair_projection_ms_ = 0;
  auto& x = state.position;
  start(model, data, x);
  if (desc_.chebyshev) {
    if (desc_.chebyshev_auto) {
      // Estimated once, at the first substep of a run, and carried in the state.
      if (!state.memory.spectral_radius) {
        estimate_spectral_radius(model, data, x, threads);
        state.memory.spectral_radius = cheb_rho_;
      }
      cheb_rho_ = *state.memory.spectral_radius;
    }
    chebyshev(model, x, 0);  // q_0 = the prediction
  }
  // The iterations run on rows_; the steps between them that work on x (primal correction,
  // Chebyshev extrapolation) see it written back first.
  load_rows(model, x);
  // Not with Chebyshev: its weights change every iteration, so the map would not be fixed.
  const bool anderson = primal_correction_ && !desc_.chebyshev && anderson_.enabled();
  if (anderson) anderson_.restart();
  for (int k = 0; k < iterations; ++k) {
    // Anderson on the map z -> sweep(restore(z)) of iterations 1.., z = (x, lambda); the last
    // iterate is a sweep's own, so hard and inequality constraints hold as in plain XPBD.
    const bool accelerate = anderson && k > 0 && k + 1 < iterations;
    if (accelerate) gather_iterate(anderson_z_);
    if (primal_correction_ && k > 0) {
      store_rows(x);
      restore_primal(model, data, x);
      load_rows(model, x);
    }
    iterate_rows(model, data, threads);
    if (accelerate) {
      gather_iterate(anderson_image_);
      if (anderson_.mix(anderson_z_, anderson_image_)) scatter_iterate(anderson_image_);
    }
    if (desc_.chebyshev) {
      store_rows(x);
      chebyshev(model, x, k + 1);
      load_rows(model, x);
    }
  }
  store_rows(x);
  report.iterations = iterations;
  report.pair_projection_ms += pair_projection_ms_;
}

}  // namespace taut
