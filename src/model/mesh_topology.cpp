#include "model/mesh_topology.hpp"

#include <algorithm>
#include <unordered_map>

namespace taut {

Real triangle_area(const Vec3& a, const Vec3& b, const Vec3& c) {
  return Real(0.5) * (b - a).cross(c - a).norm();
}

SurfaceTopology surface_topology(const std::vector<std::array<Index, 3>>& triangles,
                                 const std::vector<Vec3>& position) {
  struct EdgeUse {
    Index edge;        // index into edges
    Index first_tri;   // first triangle seen
    Index opposite;    // its vertex opposite the edge
    Index from, to;    // the edge as directed in that triangle
    int uses;
  };
  SurfaceTopology topo;
  std::unordered_map<std::uint64_t, EdgeUse> uses;
  uses.reserve(triangles.size() * 2);
  std::vector<Index> second_opposite;  // per edge: opposite vertex in the second triangle
  for (std::size_t t = 0; t < triangles.size(); ++t) {
    const auto& tri = triangles[t];
    const Real area = triangle_area(position[tri[0]], position[tri[1]], position[tri[2]]);
    for (int k = 0; k < 3; ++k) {
      const Index a = tri[k], b = tri[(k + 1) % 3], c = tri[(k + 2) % 3];
      const std::uint64_t key = (std::uint64_t(std::uint32_t(std::min(a, b))) << 32) |
                                std::uint32_t(std::max(a, b));
      auto [it, inserted] = uses.try_emplace(key, EdgeUse{Index(topo.edges.size()), Index(t), c, a, b, 0});
      if (inserted) {
        topo.edges.push_back({a, b});
        topo.edge_area.push_back(0);
        second_opposite.push_back(-1);
      } else if (it->second.uses == 1) {
        second_opposite[it->second.edge] = c;
      }
      ++it->second.uses;
      topo.edge_area[it->second.edge] += area / 3;
    }
  }
  // Hinges in edge order (deterministic, independent of hash order).
  std::vector<const EdgeUse*> by_edge(topo.edges.size());
  for (const auto& [key, use] : uses) by_edge[use.edge] = &use;
  for (const EdgeUse* use : by_edge) {
    if (use->uses != 2) continue;
    const Index d = second_opposite[use->edge];
    const Index a = use->from, b = use->to, c = use->opposite;
    topo.hinges.push_back({a, b, c, d});
    topo.hinge_area.push_back(triangle_area(position[a], position[b], position[c]) +
                              triangle_area(position[b], position[a], position[d]));
  }
  return topo;
}

}  // namespace taut
