#include "model/mesh_topology.hpp"

#include <algorithm>
#include <numeric>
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

namespace {

std::uint64_t edge_key(Index a, Index b) {
  return (std::uint64_t(std::uint32_t(std::min(a, b))) << 32) | std::uint32_t(std::max(a, b));
}

// A position as a sortable key (-0 and 0 alike).
std::array<Real, 3> position_key(const Vec3& p) { return {p[0] + Real(0), p[1] + Real(0), p[2] + Real(0)}; }

}  // namespace

std::vector<Index> seam_joins(const std::vector<std::array<Index, 3>>& triangles,
                              const std::vector<const std::vector<Vec3>*>& frames) {
  const std::size_t n = frames.empty() ? 0 : frames.front()->size();
  std::vector<Index> to(n);
  std::iota(to.begin(), to.end(), Index(0));
  if (frames.empty()) return to;
  const std::vector<Vec3>& x = *frames.front();
  // The open edges: those of one triangle.
  std::unordered_map<std::uint64_t, int> uses;
  uses.reserve(3 * triangles.size());
  for (const auto& t : triangles)
    for (int k = 0; k < 3; ++k) ++uses[edge_key(t[std::size_t(k)], t[std::size_t((k + 1) % 3)])];
  struct Open {
    std::array<Real, 3> lo, hi;  // the corners' positions, ordered
    Index a, b;                  // the corners at lo and hi
  };
  std::vector<Open> open;
  for (const auto& t : triangles)
    for (int k = 0; k < 3; ++k) {
      Index a = t[std::size_t(k)], b = t[std::size_t((k + 1) % 3)];
      if (uses[edge_key(a, b)] != 1) continue;
      auto pa = position_key(x[std::size_t(a)]), pb = position_key(x[std::size_t(b)]);
      if (pa == pb) continue;  // no length: a face with no area, refused elsewhere
      if (pb < pa) {
        std::swap(pa, pb);
        std::swap(a, b);
      }
      open.push_back({pa, pb, a, b});
    }
  if (open.empty()) return to;
  std::sort(open.begin(), open.end(), [](const Open& p, const Open& q) {
    return p.lo != q.lo ? p.lo < q.lo : p.hi != q.hi ? p.hi < q.hi : std::make_pair(p.a, p.b) < std::make_pair(q.a, q.b);
  });
  // Union-find, each class rooted at its lowest vertex.
  std::vector<Index> root(to);
  auto find = [&](Index v) {
    while (root[std::size_t(v)] != v) v = root[std::size_t(v)] = root[std::size_t(root[std::size_t(v)])];
    return v;
  };
  auto unite = [&](Index u, Index v) {
    u = find(u);
    v = find(v);
    if (u != v) root[std::size_t(std::max(u, v))] = std::min(u, v);
  };
  auto coincide = [&](Index u, Index v) {
    for (const std::vector<Vec3>* f : frames)
      if (!((*f)[std::size_t(u)] == (*f)[std::size_t(v)])) return false;
    return true;
  };
  bool any = false;
  for (std::size_t r = 0; r < open.size();) {
    std::size_t e = r + 1;
    while (e < open.size() && open[e].lo == open[r].lo && open[e].hi == open[r].hi) ++e;
    if (e - r == 2 && coincide(open[r].a, open[r + 1].a) && coincide(open[r].b, open[r + 1].b)) {
      unite(open[r].a, open[r + 1].a);
      unite(open[r].b, open[r + 1].b);
      any = true;
    }
    r = e;
  }
  if (!any) return to;
  for (std::size_t v = 0; v < n; ++v) to[v] = find(Index(v));
  // Kept only where every edge has at most two triangles and no two triangles the same corners.
  std::unordered_map<std::uint64_t, int> joined_uses;
  joined_uses.reserve(3 * triangles.size());
  std::vector<std::array<Index, 3>> corners;
  corners.reserve(triangles.size());
  for (const auto& t : triangles) {
    std::array<Index, 3> c{to[std::size_t(t[0])], to[std::size_t(t[1])], to[std::size_t(t[2])]};
    for (int k = 0; k < 3; ++k)
      if (++joined_uses[edge_key(c[std::size_t(k)], c[std::size_t((k + 1) % 3)])] > 2) {
        std::iota(to.begin(), to.end(), Index(0));
        return to;
      }
    std::sort(c.begin(), c.end());
    corners.push_back(c);
  }
  std::sort(corners.begin(), corners.end());
  if (std::adjacent_find(corners.begin(), corners.end()) != corners.end()) std::iota(to.begin(), to.end(), Index(0));
  return to;
}

std::vector<std::array<Index, 3>> joined(std::vector<std::array<Index, 3>> triangles, const std::vector<Index>& to) {
  for (auto& t : triangles)
    for (Index& k : t) k = to[std::size_t(k)];
  return triangles;
}

}  // namespace taut
