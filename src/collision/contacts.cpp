#include "collision/contacts.hpp"

#include <algorithm>

namespace taut::collision {

void collide(const Model& model, const std::vector<Vec3>& start, const std::vector<Vec3>& predicted,
             std::vector<Contact>& contacts) {
  contacts.clear();
  if (model.colliders.empty()) return;
  for (std::size_t i = 0; i < predicted.size(); ++i) {
    if (model.inverse_mass[i] == 0) continue;
    const Real reach = (predicted[i] - start[i]).norm() + model.longest_rest_edge;
    for (std::size_t c = 0; c < model.colliders.size(); ++c) {
      Vec3 n;
      if (signed_distance(model.colliders[c], predicted[i], n) - model.colliders[c].margin <= reach)
        contacts.push_back({Index(i), std::uint32_t(c)});
    }
  }
}

Real max_penetration(const Model& model, const std::vector<Vec3>& position) {
  Real worst = 0;
  for (const Collider& c : model.colliders)
    for (std::size_t i = 0; i < position.size(); ++i) {
      if (model.inverse_mass[i] == 0) continue;
      Vec3 n;
      worst = std::max(worst, c.margin - signed_distance(c, position[i], n));
    }
  return worst;
}

}  // namespace taut::collision
