#pragma once
// The smooth contact barrier of the energy-based solvers (newton, quasi-newton, vbd, projective):
// Incremental Potential Contact (Li et al. 2020, "Incremental Potential Contact", SIGGRAPH).
//
// On every candidate (particle, collider) pair of the collide stage, with d = signed distance
// of x to the collider at the substep's end pose minus the collider's margin:
//   barrier    B = kappa b(d),  b(d) = -(d - dhat)^2 ln(d / dhat) for 0 < d < dhat, else 0
//              (IPC eq. 6: C2 at dhat, infinite at d = 0, so a minimiser keeps d > 0);
//   friction   D = mu lambda f0(|u|),  u = P (q(x) - anchor)  (IPC eqs. 14-16, sec. 5), lagged:
//              lambda = -kappa b'(d(x_n)) the normal force and P = I - n n^T the tangent
//              projector at x_n, fixed during the step; q(x) is x in the collider's defined pose
//              at the substep's end and `anchor` x_n in it at the substep's start (plus a deforming
//              mesh's own motion), so u is the tangential motion relative to the surface and a
//              moving collider drags what it touches; f0 is Coulomb's |u| smoothed below
//              eps_v h, f1 = f0' = min(1, 2y/e - y^2/e^2), e = eps_v h.
// Only distances are needed, so every collider shape (and later point-triangle pairs) plugs in
// through its signed distance, normal and distance Hessian (distance_hessian below).
#include <taut/model.hpp>
#include <taut/potential.hpp>
#include <taut/solver.hpp>

#include "collision/contacts.hpp"
#include "collision/distance_kernels.hpp"
#include "collision/mesh_collider.hpp"

#include <cmath>
#include <limits>

namespace taut::collision {

/// b(d), b'(d), b''(d) of the IPC barrier (without kappa); all 0 for d >= dhat.
struct BarrierTerms {
  Real b = 0, db = 0, d2b = 0;
};
inline BarrierTerms barrier(Real d, Real dhat) {
  if (d >= dhat) return {};
  if (!(d > 0)) return {std::numeric_limits<Real>::infinity(), -std::numeric_limits<Real>::infinity(), 0};
  const Real r = d - dhat, l = std::log(d / dhat);
  return {-r * r * l, -2 * r * l - r * r / d, -2 * l - 4 * r / d + r * r / (d * d)};
}

/// IPC's smoothed Coulomb profile (Li et al. 2020, eq. 15): f0(y) and f1(y)/y for the tangential
/// slip y >= 0 over a substep, with the static-to-kinetic transition at slip e = eps_v h.
inline Real friction_f0(Real y, Real e) { return y >= e ? y : -y * y * y / (3 * e * e) + y * y / e + e / 3; }
inline Real friction_f1_over_y(Real y, Real e) { return y >= e ? 1 / y : 2 / e - y / (e * e); }

/// The collider's signed distance at q (defined pose) with its gradient n and Hessian H = d2(sd)/dq2
/// (exact, piecewise: zero on planes and box faces, (I - n n^T - t t^T)/r about an edge or axis
/// with direction t, (I - n n^T)/r about a point). `side` and `surface` as in signed_distance.
Real distance_hessian(const Collider& c, const Vec3& q, const Vec3* side, const ColliderMesh* surface, Vec3& n, Mat3& H);

/// Largest t in [0, 1] such that the signed distance stays above `level` along q + s p for all
/// s in [0, t] (q above level): closed form for planes and spheres; conservative advancement
/// (Mirtich 1996) for capsules, boxes and meshes, whose distance is 1-Lipschitz, so every
/// advance is safe and it converges to the time of impact (stopped within 1% of the gap,
/// which stays conservative).
Real time_of_impact(const Collider& c, const Vec3& q, const Vec3& p, Real level, const Vec3* side,
                    const ColliderMesh* surface);

/// One contact pair's terms at x (world): energy, and optionally the world gradient and the
/// Hessian block (psd: its eigenvalues clamped at 0, as Newton assembles it). `kappa`, `dhat`,
/// the lagged `mu_lambda`, `normal` (defined pose) and `anchor` as in the header comment.
/// (BarrierPair: include/taut/potential.hpp.)

/// x (world) into the collider's defined pose at the substep's end; dq/dx = R^T.
inline Vec3 defined_position(const Collider& c, const ColliderPose& pose, const Vec3& x) {
  return pose.moving ? to_defined_pose(c, pose.rotation, pose.translation, x) : x;
}
inline const ColliderMesh* pose_surface(const ColliderPose& pose) {
  return pose.deformed ? &pose.deformed->mesh : nullptr;
}

Real pair_terms(const BarrierPair& pair, const Collider& c, const ColliderPose& pose, Real dhat, Real slip,
                const Vec3& x, Vec3* grad, Mat3* hess, bool psd);

/// The pair's lagged data at x_n (start, world): normal, anchor, and mu lambda from the barrier's
/// force there; `d0` receives d(x_n) (signed distance minus margin, end pose).
BarrierPair lag_pair(Index particle, std::uint32_t collider, const Collider& c, const ColliderPose& pose, Real kappa,
                     Real dhat, const Vec3& x_start, Real& d0);

/// d(x) (signed distance minus margin at the end pose) and the world outward normal.
Real pair_distance(const BarrierPair& pair, const Collider& c, const ColliderPose& pose, const Vec3& x, Vec3& normal);

// --- Contact between bodies (scene `contact`) ---
//
// On every vertex-triangle and edge-edge pair of the collide stage (StepData::surface_contacts),
// with d the unsigned distance between the primitives (distance_kernels.hpp) minus their radii
// (ropes) and dhat = contact.thickness:
//   barrier    kappa b(d), the b above (IPC eq. 6 on the distance; Li et al. 2020 use d^2 with
//              dhat^2, the same zero set and reach), grad = kappa b' grad d,
//              Hessian kappa (b'' grad d grad d^T + b' grad^2 d), projected to PSD as one 12 x 12
//              block (its eigenvalues clamped at 0; IPC sec. 4.3);
//   friction   mu lambda f0(|u|), u = P sum_k c_k (x_k - x_n,k), lagged at x_n (IPC eqs. 14-16):
//              the closest-point coefficients c_k, the tangent projector P = I - n n^T of the
//              closest direction n, and lambda = -kappa b'(d(x_n)), fixed for the step.
// The distance is unsigned: a pair that starts apart stays apart because the barrier is
// infinite at d = 0 and the line search never lets d reach 0 (max_surface_step).

/// The pair's distance d (between the primitives, minus the radii) at positions x of its four
/// particles; optionally its gradient and Hessian over them.
inline Real surface_pair_distance(const SurfaceBarrierPair& pair, const std::array<Vec3, 4>& x, Vec12* grad = nullptr,
                                  Mat12* hess = nullptr) {
  Vec12 g;
  const Real d2 = pair.kind == SurfaceContactKind::vertex_triangle
                      ? point_triangle_distance2_derivatives(x[0], x[1], x[2], x[3], grad ? &g : nullptr, hess)
                      : segment_segment_distance2_derivatives(x[0], x[1], x[2], x[3], grad ? &g : nullptr, hess);
  if (!grad) return std::sqrt(d2) - pair.radius;
  if (!(d2 > 0)) {
    grad->setZero();
    if (hess) hess->setZero();
    return -pair.radius;
  }
  const Real d = distance_from_squared(d2, g, hess);
  *grad = g;
  return d - pair.radius;
}

/// The pair's lagged data at x_n (`start`): coefficients, closest direction, and mu lambda from
/// the barrier's force there (`mu` the contact friction); `d0` receives d(x_n).
SurfaceBarrierPair lag_surface_pair(const SurfaceContact& contact, Real thickness, Real kappa, Real mu,
                                    const std::array<Vec3, 4>& start, Real& d0);

/// The pair's barrier and friction at x (its particles' positions; `start` their x_n): energy,
/// optionally the gradient and the Hessian (psd: projected as Newton assembles it).
Real surface_pair_terms(const SurfaceBarrierPair& pair, Real dhat, Real slip, const std::array<Vec3, 4>& x,
                        const std::array<Vec3, 4>& start, Vec12* grad, Mat12* hess, bool psd);

/// surface_pair_terms' gradient and Hessian at one of the pair's particles, `slot` (0-3): its
/// 3-vector and its (slot, slot) block, unprojected, for a vertex's block step (VBD) or force
/// (projective); the same energy. Only that block is formed (the squared distance's 12 x 12
/// Hessian from its kernel, then 3 x 3 algebra), not the pair's 12 x 12.
Real surface_pair_vertex_terms(const SurfaceBarrierPair& pair, Real dhat, Real slip, const std::array<Vec3, 4>& x,
                               const std::array<Vec3, 4>& start, int slot, Vec3* grad, Mat3* hess);

/// Largest t in [0, 1] such that the pair's d stays above `level` along x + s dx for s in
/// [0, t] (x above level): conservative advancement on d, which moves at most
/// L = max over one primitive's particles of |dx| plus the other's per unit t (closest points
/// are convex combinations), so each advance by gap / L is safe (the additive CCD bound of
/// Li et al. 2021, "Codimensional IPC", sec. 4.3, without its subtraction of the mean motion).
/// Stops within 1% of the first gap, which stays conservative.
Real surface_time_of_impact(const SurfaceBarrierPair& pair, const std::array<Vec3, 4>& x,
                            const std::array<Vec3, 4>& dx, Real level);

}  // namespace taut::collision
