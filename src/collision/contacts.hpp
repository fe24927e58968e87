#pragma once
// Particle contacts with static analytic colliders, as inequality constraints
//   C(x) = signed_distance(x) - margin >= 0,  grad C = n (the surface normal at x),
// projected only while violated (hard, lambda >= 0), with position-level static and kinetic
// friction (Macklin et al. 2014, "Unified particle physics", sec. 6.1, eq. 24).
#include <taut/model.hpp>
#include <taut/solver.hpp>

namespace taut::collision {

/// Signed distance from x to the collider surface and the outward normal there.
inline Real signed_distance(const Collider& c, const Vec3& x, Vec3& normal) {
  if (c.type == ColliderType::plane) {
    normal = c.normal;
    return (x - c.point).dot(c.normal);
  }
  const Vec3 d = x - c.center;
  const Real len = d.norm();
  normal = len > 0 ? Vec3(d / len) : Vec3::UnitY();
  return len - c.radius;
}

/// Projects one particle out of one collider and applies friction against the motion since
/// the start of the substep (x_start). Returns the correction applied (zero if separated).
inline Vec3 project_contact(const Collider& c, Vec3& x, const Vec3& x_start) {
  Vec3 n;
  const Real depth = c.margin - signed_distance(c, x, n);  // > 0: penetrating
  if (depth <= 0) return Vec3::Zero();
  Vec3 dx = depth * n;
  // Tangential motion over the substep, after the normal correction.
  const Vec3 motion = x + dx - x_start;
  const Vec3 tangential = motion - motion.dot(n) * n;
  const Real t = tangential.norm();
  if (t > 0) {
    if (t < c.static_friction * depth) dx -= tangential;                   // sticks
    else dx -= tangential * std::min(c.friction * depth / t, Real(1));     // slides
  }
  x += dx;
  return dx;
}

/// The collide stage (include/taut/solver.hpp): every (free particle, collider) pair that the
/// substep may bring into contact, sorted by particle. A pair is a candidate when the predicted
/// position y lies within margin + |y - x_n| + the model's longest rest edge of the surface:
/// the particle's own motion plus how far its elements' corrections can carry it (Jolt and
/// Macklin et al. 2014 likewise fix a step's contact set from the prediction).
void collide(const Model& model, const std::vector<Vec3>& start, const std::vector<Vec3>& predicted,
             std::vector<Contact>& contacts);

/// Largest penetration (margin - signed distance) over all particles and colliders, >= 0.
Real max_penetration(const Model& model, const std::vector<Vec3>& position);

}  // namespace taut::collision
