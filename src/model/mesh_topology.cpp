#include "model/mesh_topology.hpp"

#include <taut/error.hpp>
#include <taut/io.hpp>

#include <algorithm>
#include <iterator>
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
      if (pa == pb) continue;  // no length: a needle (without_zero_area)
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

namespace {

bool zero_area(const std::array<Index, 3>& t, const std::vector<Vec3>& x) {
  const Vec3 &a = x[std::size_t(t[0])], &b = x[std::size_t(t[1])], &c = x[std::size_t(t[2])];
  const Real longest2 = std::max({(b - a).squaredNorm(), (c - b).squaredNorm(), (a - c).squaredNorm()});
  return !((b - a).cross(c - a).norm() > kZeroArea * longest2);
}

bool has_corner(const std::array<Index, 3>& t, Index v) { return t[0] == v || t[1] == v || t[2] == v; }

// Two corners this close, relative to the longest edge, are one point (a needle is collapsed).
constexpr Real kCoincident = 1e-6;

}  // namespace

ZeroAreaRepair without_zero_area(const std::vector<std::array<Index, 3>>& input,
                                 const std::vector<const std::vector<Vec3>*>& frames) {
  ZeroAreaRepair r;
  const std::size_t nv = frames.empty() ? 0 : frames.front()->size();
  r.to.resize(nv);
  std::iota(r.to.begin(), r.to.end(), Index(0));
  std::vector<std::array<Index, 3>> tri(input);
  std::vector<Index> source(input.size());
  std::iota(source.begin(), source.end(), Index(0));
  std::vector<char> alive(input.size(), 1);
  std::vector<std::vector<Index>> incident(nv);  // may hold stale entries: checked on use
  std::vector<Index> queue;
  for (std::size_t t = 0; t < tri.size(); ++t) {
    const auto& f = tri[t];
    if (f[0] == f[1] || f[1] == f[2] || f[2] == f[0]) {
      alive[t] = 0;
      ++r.dropped;
      continue;
    }
    for (Index v : f) incident[std::size_t(v)].push_back(Index(t));
    if (!frames.empty() && zero_area(f, *frames.front())) queue.push_back(Index(t));
  }
  // The live triangles with corner u (and v, unless v < 0), each once.
  auto with = [&](Index u, Index v, std::vector<Index>& out) {
    out.clear();
    for (Index t : incident[std::size_t(u)])
      if (alive[std::size_t(t)] && has_corner(tri[std::size_t(t)], u) && (v < 0 || has_corner(tri[std::size_t(t)], v)))
        out.push_back(t);
    std::sort(out.begin(), out.end());
    out.erase(std::unique(out.begin(), out.end()), out.end());
  };
  std::vector<Index> scratch;
  auto neighbours = [&](Index w) {
    with(w, -1, scratch);
    std::vector<Index> out;
    for (Index s : scratch)
      for (Index c : tri[std::size_t(s)])
        if (c != w) out.push_back(c);
    std::sort(out.begin(), out.end());
    out.erase(std::unique(out.begin(), out.end()), out.end());
    return out;
  };
  auto add = [&](const std::array<Index, 3>& f, Index from) {
    const Index t = Index(tri.size());
    tri.push_back(f);
    source.push_back(from);
    alive.push_back(1);
    for (Index v : f) incident[std::size_t(v)].push_back(t);
    return t;
  };
  auto fail = [&](Index t, std::string why) {
    r.unrepaired = source[std::size_t(t)];
    r.why = std::move(why);
  };
  const std::vector<Vec3>* first = frames.empty() ? nullptr : frames.front();
  const std::size_t limit = 4 * input.size() + 16;  // splits that feed each other (all corners on a line)
  std::size_t steps = 0;
  std::vector<Index> shared, around;
  for (std::size_t q = 0; q < queue.size() && r.unrepaired < 0; ++q) {
    const Index t = queue[q];
    if (!alive[std::size_t(t)] || !zero_area(tri[std::size_t(t)], *first)) continue;
    const std::array<Index, 3> f = tri[std::size_t(t)];
    if (++steps > limit) {
      fail(t, "it lies among zero-area faces that cannot be re-triangulated");
      break;
    }
    if (!std::all_of(frames.begin(), frames.end(), [&](const std::vector<Vec3>* x) { return zero_area(f, *x); })) {
      fail(t, "its corners are collinear in the first file of the sequence but not in every file");
      break;
    }
    auto lengths = [&](const std::vector<Vec3>& x, std::array<Real, 3>& l) {
      for (int k = 0; k < 3; ++k) l[std::size_t(k)] = (x[std::size_t(f[std::size_t((k + 1) % 3)])] - x[std::size_t(f[std::size_t(k)])]).norm();
    };
    std::array<Real, 3> l;
    lengths(*first, l);
    const int shortest = int(std::min_element(l.begin(), l.end()) - l.begin());
    const int longest = int(std::max_element(l.begin(), l.end()) - l.begin());
    const bool needle = std::all_of(frames.begin(), frames.end(), [&](const std::vector<Vec3>* x) {
      std::array<Real, 3> lx;
      lengths(*x, lx);
      return lx[std::size_t(shortest)] <= kCoincident * *std::max_element(lx.begin(), lx.end());
    });
    if (needle) {
      // Edge collapse (Hoppe et al. 1993), kept manifold by the link condition (Dey et al. 1999).
      const Index p = f[std::size_t(shortest)], p2 = f[std::size_t((shortest + 1) % 3)];
      const Index u = std::min(p, p2), v = std::max(p, p2);
      with(u, v, shared);
      std::vector<Index> thirds;
      for (Index s : shared)
        for (Index c : tri[std::size_t(s)])
          if (c != u && c != v) thirds.push_back(c);
      std::sort(thirds.begin(), thirds.end());
      thirds.erase(std::unique(thirds.begin(), thirds.end()), thirds.end());
      const std::vector<Index> nu = neighbours(u), nw = neighbours(v);
      std::vector<Index> common;
      std::set_intersection(nu.begin(), nu.end(), nw.begin(), nw.end(), std::back_inserter(common));
      if (common != thirds) {
        fail(t, "two of its corners coincide, and merging them would join the surface to itself at a vertex");
        break;
      }
      for (Index s : shared) alive[std::size_t(s)] = 0;
      with(v, -1, around);
      for (Index s : around) {
        for (Index& c : tri[std::size_t(s)])
          if (c == v) c = u;
        incident[std::size_t(u)].push_back(s);
        if (zero_area(tri[std::size_t(s)], *first)) queue.push_back(s);
      }
      r.to[std::size_t(v)] = u;
      ++r.collapsed;
      continue;
    }
    // A cap: c lies on the edge (a, b) opposite it.
    const Index a = f[std::size_t(longest)], b = f[std::size_t((longest + 1) % 3)], c = f[std::size_t((longest + 2) % 3)];
    with(a, b, shared);
    shared.erase(std::remove(shared.begin(), shared.end(), t), shared.end());
    const auto twin = std::find_if(shared.begin(), shared.end(), [&](Index s) { return has_corner(tri[std::size_t(s)], c); });
    if (twin != shared.end()) {
      // The same corners twice (a fold of no volume): together they add nothing.
      alive[std::size_t(*twin)] = 0;
      alive[std::size_t(t)] = 0;
      r.dropped += 2;
      continue;
    }
    for (Index s : shared) {
      const auto& g = tri[std::size_t(s)];
      for (Index d : g)
        if (d != a && d != b) {
          with(c, d, scratch);
          if (!scratch.empty()) {
            fail(t, "splitting the face across its longest edge at its middle corner would give an edge a third triangle");
            break;
          }
        }
      if (r.unrepaired >= 0) break;
    }
    if (r.unrepaired >= 0) break;
    for (Index s : shared) {
      const std::array<Index, 3> g = tri[std::size_t(s)];
      auto on_ab = [&](Index w) { return w == a || w == b; };
      int k = 0;
      while (!(on_ab(g[std::size_t(k)]) && on_ab(g[std::size_t((k + 1) % 3)]))) ++k;
      const Index x0 = g[std::size_t(k)], y0 = g[std::size_t((k + 1) % 3)], d = g[std::size_t((k + 2) % 3)];
      tri[std::size_t(s)] = {x0, c, d};  // g split at c, its orientation kept
      incident[std::size_t(c)].push_back(s);
      const Index half = add({c, y0, d}, source[std::size_t(s)]);
      if (zero_area(tri[std::size_t(s)], *first)) queue.push_back(s);
      if (zero_area(tri[std::size_t(half)], *first)) queue.push_back(half);
    }
    alive[std::size_t(t)] = 0;
    if (shared.empty()) ++r.dropped;
    else ++r.split;
  }
  if (r.unrepaired >= 0) return r;
  for (std::size_t v = 0; v < nv; ++v) r.to[v] = r.to[std::size_t(r.to[v])];  // to[v] <= v: resolved in order
  for (std::size_t t = 0; t < tri.size(); ++t)
    if (alive[t]) {
      r.triangles.push_back(tri[t]);
      r.source.push_back(source[t]);
    }
  return r;
}

void retriangulate_zero_area(TriangleMesh& mesh, const std::vector<const std::vector<Vec3>*>& frames,
                             const std::string& file) {
  ZeroAreaRepair fixed = without_zero_area(mesh.triangles, frames);
  auto at = [&](Index t) {
    return std::size_t(t) < mesh.triangle_line.size() ? file + ":" + std::to_string(mesh.triangle_line[std::size_t(t)]) : file;
  };
  if (fixed.unrepaired >= 0)
    throw InputError(at(fixed.unrepaired), "face " + std::to_string(fixed.unrepaired) +
                                               " has zero area (collinear or coinciding corners) and cannot be re-triangulated away: " +
                                               fixed.why);
  std::vector<int> line;
  line.reserve(fixed.source.size());
  for (Index t : fixed.source)
    line.push_back(std::size_t(t) < mesh.triangle_line.size() ? mesh.triangle_line[std::size_t(t)] : 0);
  mesh.triangles = std::move(fixed.triangles);
  mesh.triangle_line = std::move(line);
}

std::vector<std::array<Index, 3>> joined(std::vector<std::array<Index, 3>> triangles, const std::vector<Index>& to) {
  for (auto& t : triangles)
    for (Index& k : t) k = to[std::size_t(k)];
  return triangles;
}

}  // namespace taut
