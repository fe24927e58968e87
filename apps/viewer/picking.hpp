#pragma once
// The mouse side of a drag in `taut view` (docs/viewer.md), free of any window: the ray through a
// pixel, the particle it picks, and where the drag puts it. Pixels as taut::Camera's: (0, 0) is
// the top-left corner, pixel centres at +0.5.
#include <taut/render.hpp>

#include <cmath>
#include <numbers>
#include <optional>
#include <vector>

namespace taut_view {

/// The world ray through window pixel (x, y) (pixel centres at +0.5, as taut::Camera).
inline taut::Vec3 pixel_ray(const taut::Camera& c, double x, double y) {
  taut::Vec3 right, true_up, forward;
  c.basis(right, true_up, forward);
  const double tan_half = std::tan(c.fov * std::numbers::pi / 360);
  const double aspect = double(c.width) / double(c.height);
  const double sx = (2 * x / c.width - 1) * tan_half * aspect, sy = (1 - 2 * y / c.height) * tan_half;
  return (forward + sx * right + sy * true_up).normalized();
}

/// The particle nearest the ray in angle, within 12 pixels; -1 if none.
inline taut::Index pick_particle(const taut::Camera& c, const std::vector<taut::Vec3>& x, double px, double py) {
  const taut::Vec3 dir = pixel_ray(c, px, py);
  const double pixel_angle = 2 * std::tan(c.fov * std::numbers::pi / 360) / c.height;
  taut::Index best = -1;
  double best_angle = 12 * pixel_angle;
  for (std::size_t i = 0; i < x.size(); ++i) {
    const taut::Vec3 q = x[i] - c.position;
    const double t = q.dot(dir);
    if (t <= 0) continue;
    const double angle = (q - t * dir).norm() / t;
    if (angle < best_angle) { best_angle = angle; best = taut::Index(i); }
  }
  return best;
}

/// Where a drag at pixel (x, y) puts the held particle: on the mouse ray, in the plane through
/// `grab_point` facing the camera (nullopt when the ray runs along that plane).
inline std::optional<taut::Vec3> drag_target(const taut::Camera& c, const taut::Vec3& grab_point, double x, double y) {
  taut::Vec3 right, true_up, forward;
  c.basis(right, true_up, forward);
  const taut::Vec3 dir = pixel_ray(c, x, y);
  const double denom = dir.dot(forward);
  if (std::abs(denom) < 1e-9) return std::nullopt;
  return taut::Vec3(c.position + ((grab_point - c.position).dot(forward) / denom) * dir);
}

}  // namespace taut_view
