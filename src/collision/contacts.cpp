#include "collision/contacts.hpp"

#include <Eigen/Geometry>

#include <algorithm>

namespace taut::collision {

void pose_at(const Model& model, const Collider& c, Real t, Mat3& rotation, Vec3& translation) {
  if (c.motion < 0) {
    rotation.setIdentity();
    translation.setZero();
    return;
  }
  std::array<Real, 4> q;
  model.motions[std::size_t(c.motion)].pose(t, q, translation);
  rotation = Eigen::Quaternion<Real>(q[3], q[0], q[1], q[2]).toRotationMatrix();
}

ColliderPose substep_pose(const Model& model, const Collider& c, Real t_start, Real t_end) {
  ColliderPose p;
  if (c.motion < 0) return p;
  p.moving = true;
  pose_at(model, c, t_start, p.start_rotation, p.start_translation);
  pose_at(model, c, t_end, p.rotation, p.translation);
  return p;
}

void collide(const Model& model, const std::vector<Vec3>& start, const std::vector<Vec3>& predicted, Real t_end,
             Real h, std::vector<ColliderPose>& poses, std::vector<Contact>& contacts) {
  contacts.clear();
  poses.resize(model.colliders.size());
  if (model.colliders.empty()) return;
  for (std::size_t c = 0; c < model.colliders.size(); ++c) poses[c] = substep_pose(model, model.colliders[c], t_end - h, t_end);
  for (std::size_t i = 0; i < predicted.size(); ++i) {
    if (model.inverse_mass[i] == 0) continue;
    const Real reach = (predicted[i] - start[i]).norm() + model.longest_rest_edge;
    for (std::size_t c = 0; c < model.colliders.size(); ++c) {
      const Collider& k = model.colliders[c];
      const ColliderPose& p = poses[c];
      Vec3 n;
      Real d;
      if (!p.moving) {
        d = signed_distance(k, predicted[i], &start[i], k.margin + reach, n);
      } else {
        const Vec3 y = to_defined_pose(k, p.rotation, p.translation, predicted[i]);
        const Vec3 x0 = to_defined_pose(k, p.start_rotation, p.start_translation, start[i]);
        const Real sweep = (y - to_defined_pose(k, p.start_rotation, p.start_translation, predicted[i])).norm();
        d = signed_distance(k, y, &x0, k.margin + reach + sweep, n) - sweep;
      }
      if (d - k.margin <= reach) contacts.push_back({Index(i), std::uint32_t(c)});
    }
  }
}

Real max_penetration(const Model& model, const std::vector<Vec3>& position, Real t) {
  Real worst = 0;
  for (const Collider& c : model.colliders) {
    Mat3 R;
    Vec3 T;
    pose_at(model, c, t, R, T);
    for (std::size_t i = 0; i < position.size(); ++i) {
      if (model.inverse_mass[i] == 0) continue;
      Vec3 n;
      // Only penetration matters: a mesh query may stop at the margin.
      const Vec3 x = c.motion < 0 ? position[i] : to_defined_pose(c, R, T, position[i]);
      worst = std::max(worst, c.margin - signed_distance(c, x, nullptr, c.margin, n));
    }
  }
  return worst;
}

}  // namespace taut::collision
