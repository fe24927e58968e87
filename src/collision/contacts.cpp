#include "collision/contacts.hpp"

#include <algorithm>

namespace taut::collision {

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
