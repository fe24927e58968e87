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

}  // namespace taut::collision
