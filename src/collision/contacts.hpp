#pragma once
// Particle contacts with colliders (plane, sphere, capsule, box, triangle mesh), static or on a
// rigid scene motion, as inequality constraints
//   C(x) = signed_distance(x) - margin >= 0,  grad C = n (the outward surface normal at x),
// projected only while violated (hard, lambda >= 0), with position-level static and kinetic
// friction (Macklin et al. 2014, "Unified particle physics", sec. 6.1, eq. 24) on the motion
// relative to the collider's surface.
#include <taut/model.hpp>
#include <taut/solver.hpp>

#include "collision/mesh_collider.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace taut::collision {

/// Signed distance from x to the collider surface in its defined pose, and the outward unit
/// normal there (inside a solid shape too: the way out through the nearest surface). `side`:
/// where the particle came from, which decides the outside of an open mesh shell (ignored by
/// the other shapes). Distances beyond `reach` need not be exact for a mesh (may be infinity).
/// `surface`: a deforming mesh's surface at this time (none: the collider's own mesh).
inline Real signed_distance(const Collider& c, const Vec3& x, const Vec3* side, Real reach, Vec3& normal,
                            const ColliderMesh* surface = nullptr, Index* hint = nullptr,
                            const NearbyTriangles* near = nullptr, NearbyGather* gather = nullptr) {
  switch (c.type) {
    case ColliderType::plane:
      normal = c.normal;
      return (x - c.point).dot(c.normal);
    case ColliderType::sphere: {
      const Vec3 d = x - c.center;
      const Real len = d.norm();
      normal = len > 0 ? Vec3(d / len) : Vec3::UnitY();
      return len - c.radius;
    }
    case ColliderType::capsule: {
      // Distance to the axis segment a-b, minus the radius (a == b: a sphere).
      const Vec3 ab = c.b - c.a;
      const Real ll = ab.squaredNorm();
      const Real t = ll > 0 ? std::clamp((x - c.a).dot(ab) / ll, Real(0), Real(1)) : Real(0);
      const Vec3 d = x - (c.a + t * ab);
      const Real len = d.norm();
      if (len > 0) normal = d / len;
      else normal = ll > 0 ? Vec3(ab.unitOrthogonal()) : Vec3::UnitY();  // on the axis: any way out
      return len - c.radius;
    }
    case ColliderType::box: {
      // In the box's frame q = R^T (x - center), e = |q| - h per axis. Outside (some e > 0):
      // the distance to the nearest point of the box; inside: the nearest face, max e < 0.
      const Vec3 q = c.rotation.transpose() * (x - c.center);
      const Vec3 e = q.cwiseAbs() - c.half_size;
      if (e.maxCoeff() > 0) {
        Vec3 o = e.cwiseMax(0);
        for (int k = 0; k < 3; ++k) o[k] = std::copysign(o[k], q[k]);
        const Real len = o.norm();
        normal = c.rotation * (o / len);
        return len;
      }
      int k = 0;
      const Real d = e.maxCoeff(&k);
      normal = c.rotation.col(k) * (q[k] >= 0 ? Real(1) : Real(-1));
      return d;
    }
    case ColliderType::mesh:
      return mesh_signed_distance(surface ? *surface : *c.mesh, x, side, reach, normal, hint, near, gather);
  }
  normal = Vec3::UnitY();
  return std::numeric_limits<Real>::infinity();
}

/// The exact signed distance in the defined pose (an open mesh: unsigned, seen from x).
inline Real signed_distance(const Collider& c, const Vec3& x, Vec3& normal) {
  return signed_distance(c, x, nullptr, std::numeric_limits<Real>::infinity(), normal);
}

/// The collider's pose at time t (its motion's; identity without one).
void pose_at(const Model& model, const Collider& c, Real t, Mat3& rotation, Vec3& translation);

/// A deforming mesh's vertices at time t (linear between animation frames, the last held).
void mesh_vertices_at(const Collider& c, Real t, std::vector<Vec3>& vertices);

/// World point -> the collider's defined pose, for the pose (R, T) about its reference.
inline Vec3 to_defined_pose(const Collider& c, const Mat3& R, const Vec3& T, const Vec3& x) {
  return c.reference + R.transpose() * (x - c.reference - T);
}

/// Projects one particle out of one collider in its defined pose and applies friction against
/// its motion since `anchor`, the particle's start-of-substep position carried along by the
/// collider (for a static one, x_start). Returns the correction applied (zero if separated).
/// `hint`, `near`: a mesh collider's triangle near x and the contact's nearby triangles
/// (mesh_signed_distance).
inline Vec3 project_defined(const Collider& c, Vec3& x, const Vec3& anchor, const ColliderMesh* surface = nullptr,
                            Index* hint = nullptr, const NearbyTriangles* near = nullptr) {
  Vec3 n;
  const Real depth = c.margin - signed_distance(c, x, &anchor, c.margin, n, surface, hint, near);  // > 0: penetrating
  if (depth <= 0) return Vec3::Zero();
  Vec3 dx = depth * n;
  // Tangential motion relative to the surface over the substep, after the normal correction.
  const Vec3 motion = x + dx - anchor;
  const Vec3 tangential = motion - motion.dot(n) * n;
  const Real t = tangential.norm();
  if (t > 0) {
    if (t < c.static_friction * depth) dx -= tangential;                   // sticks
    else dx -= tangential * std::min(c.friction * depth / t, Real(1));     // slides
  }
  x += dx;
  return dx;
}

/// Whether `contact` is provably clear of its collider at x, y the position the collide stage
/// measured its clearance at: the signed distance moves by at most |x - y| (1-Lipschitz), so
/// clearance - |x - y| above the margin (with room for the round-off of both distances and of
/// the pose's transform) leaves x above it, where project_contact would return zero. The
/// solve's cheap test before the search (most of a draping cloth's candidates, most iterations).
inline bool clear_of(const Collider& c, const Contact& contact, const Vec3& x, const Vec3& y) {
  if (!(contact.clearance > c.margin)) return false;  // an open shell's -infinity too
  const Real moved = (x - y).norm();
  const Real round_off =
      Real(1e-9) * (contact.clearance + moved + c.margin) + Real(1e-12) * y.cwiseAbs().maxCoeff();
  return contact.clearance - moved > c.margin + round_off;
}

/// How far a contact's x may move from its y in the solve for its nearby triangles to hold x's
/// nearest (Contact::nearby_first): a quarter of the margin (most of a draping cloth's
/// iterations move a contact less than that; beyond it the search runs on the hierarchy).
inline Real nearby_reach(const Collider& c) { return c.margin / 4; }

/// A contact's nearby triangles (Contact::nearby_first) in the collider's defined pose, around
/// their centre. None (count 0) where the collide stage kept none.
inline NearbyTriangles nearby_of(const Collider& c, const Contact& contact, const std::vector<Index>& nearby) {
  NearbyTriangles near;
  if (contact.nearby_count == 0) return near;
  near.triangles = nearby.data() + contact.nearby_first;
  near.count = contact.nearby_count;
  near.center = contact.nearby_center;
  near.reach = nearby_reach(c);
  return near;
}

/// Projects one particle out of one collider at this substep's pose. A moving collider is
/// solved in its defined pose: x through the end pose, x_start through the start pose, so the
/// friction acts on the motion relative to the moving surface (a moving floor carries what
/// sticks to it). Returns the world correction applied (zero if separated).
/// A deforming mesh: how far the surface point nearest x moved over the substep (its
/// barycentric combination of the vertices' motion). `hint` as for mesh_signed_distance.
Vec3 surface_motion(const DeformedMesh& d, const Vec3& x, Index* hint = nullptr);

inline Vec3 project_contact(const Collider& c, const ColliderPose& pose, Vec3& x, const Vec3& x_start,
                            Index* hint = nullptr, const NearbyTriangles* near = nullptr) {
  if (!pose.moving && !pose.deformed) return project_defined(c, x, x_start, nullptr, hint, near);
  Vec3 q = pose.moving ? to_defined_pose(c, pose.rotation, pose.translation, x) : x;
  Vec3 anchor = pose.moving ? to_defined_pose(c, pose.start_rotation, pose.start_translation, x_start) : x_start;
  const ColliderMesh* surface = nullptr;
  if (pose.deformed) {
    surface = &pose.deformed->mesh;
    anchor += surface_motion(*pose.deformed, q, hint);  // carried along by the deforming surface
  }
  const Vec3 dq = project_defined(c, q, anchor, surface, hint, pose.deformed ? nullptr : near);
  if (dq == Vec3::Zero()) return dq;
  const Vec3 dx = pose.moving ? Vec3(pose.rotation * dq) : dq;
  x += dx;
  return dx;
}

/// The collide stage (include/taut/solver.hpp): poses every collider at the substep
/// [t_end - h, t_end] into `poses`, then lists every (free particle, collider) pair that the
/// substep may bring into contact, sorted by particle. A pair is a candidate when the predicted
/// position y lies within margin + |y - x_n| + the model's longest rest edge + the collider
/// surface's own sweep at y over the substep: the relative motion plus how far its elements'
/// corrections can carry it (Jolt and Macklin et al. 2014 likewise fix a step's contact set
/// from the prediction). `extra_reach` widens the search (the energy-based solvers' barrier:
/// IncrementalPotential::contact_reach; 0 for pbd/xpbd). With `threads` > 1 and `parts` (the
/// caller's scratch, kept between calls) the particles are searched in parts on that many
/// threads and the parts' lists joined in particle order: the same list on any thread count.
/// `nearest` (particles x colliders, the caller's, kept between calls): each mesh collider's
/// triangle nearest the particle at its last search, which starts the next (the same answer,
/// sooner), and goes into the contact (Contact::triangle) for the solve's searches.
/// `clearance` (particles x colliders, the caller's, kept between calls for one model): each
/// closed rigid mesh's distance at the particle's last search (ClearanceBound); a particle whose
/// bound still puts it beyond the reach is no candidate without a search (the same list).
/// `nearby` (with `nearby_parts` on several threads): each rigid mesh contact's triangles near
/// its y (Contact::nearby_first), where it lies within margin + 2 nearby_reach of the surface.
/// `previous` and `previous_nearby` (the last call's `contacts` and `nearby`, for the same
/// model): a contact whose y is still within nearby_reach of its last nearby triangles' centre
/// is searched among them alone and keeps them (the same nearest point: every search picks the
/// lowest-numbered of equally near triangles, so no search's answer depends on where it ran).
void collide(const Model& model, const std::vector<Vec3>& start, const std::vector<Vec3>& predicted, Real t_end,
             Real h, std::vector<ColliderPose>& poses, std::vector<Contact>& contacts, Real extra_reach = 0,
             int threads = 1, std::vector<std::vector<Contact>>* parts = nullptr, std::vector<Index>* nearest = nullptr,
             std::vector<ClearanceBound>* clearance = nullptr, std::vector<Index>* nearby = nullptr,
             std::vector<std::vector<Index>>* nearby_parts = nullptr, const std::vector<Contact>* previous = nullptr,
             const std::vector<Index>* previous_nearby = nullptr);

/// Largest penetration (margin - signed distance) over all particles and colliders at time t
/// (the colliders at their pose then), >= 0. An open mesh counts from the particle's side.
Real max_penetration(const Model& model, const std::vector<Vec3>& position, Real t);

}  // namespace taut::collision
