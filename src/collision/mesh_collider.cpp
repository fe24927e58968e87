#include "collision/mesh_collider.hpp"

#include <taut/error.hpp>

#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>
#include <utility>

namespace taut::collision {

namespace {

// The nearest point of a triangle with no area (two corners coincide, or all three lie on a
// line; a deforming mesh's face can collapse between its files): the nearest of its edges'
// nearest points, each a clamped projection (a zero-length edge: its first corner), on the
// feature it lies on. The general formulas below would divide 0 by 0 there.
TrianglePoint closest_point_on_flat_triangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3* corner[3] = {&a, &b, &c};
  constexpr TriangleFeature vertex[3] = {TriangleFeature::vertex0, TriangleFeature::vertex1, TriangleFeature::vertex2};
  constexpr TriangleFeature edge[3] = {TriangleFeature::edge01, TriangleFeature::edge12, TriangleFeature::edge20};
  TrianglePoint best{a, TriangleFeature::vertex0};
  Real best_d2 = (p - a).squaredNorm();
  for (int k = 0; k < 3; ++k) {
    const Vec3& u = *corner[k];
    const Vec3& v = *corner[(k + 1) % 3];
    const Vec3 e = v - u;
    const Real l2 = e.squaredNorm();
    const Real t = l2 > 0 ? std::clamp(e.dot(p - u) / l2, Real(0), Real(1)) : Real(0);
    const TrianglePoint q = t <= 0 ? TrianglePoint{u, vertex[k]}
                            : t >= 1 ? TrianglePoint{v, vertex[(k + 1) % 3]}
                                     : TrianglePoint{u + t * e, edge[k]};
    const Real d2 = (p - q.point).squaredNorm();
    if (d2 < best_d2) {
      best_d2 = d2;
      best = q;
    }
  }
  return best;
}

}  // namespace

TrianglePoint closest_point_on_triangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  // Ericson 2005, sec. 5.1.5: the Voronoi regions of the vertices, then of the edges, tested
  // with the same dot products; what remains is the face, by barycentric coordinates. Each
  // denominator below is a squared edge length or |ab x ac|^2: zero only for a triangle with no
  // area, which closest_point_on_flat_triangle answers.
  const Vec3 ab = b - a, ac = c - a, ap = p - a;
  const Real d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return {a, TriangleFeature::vertex0};
  const Vec3 bp = p - b;
  const Real d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return {b, TriangleFeature::vertex1};
  const Real vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    if (!(d1 - d3 > 0)) return closest_point_on_flat_triangle(p, a, b, c);
    return {a + d1 / (d1 - d3) * ab, TriangleFeature::edge01};
  }
  const Vec3 cp = p - c;
  const Real d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return {c, TriangleFeature::vertex2};
  const Real vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    if (!(d2 - d6 > 0)) return closest_point_on_flat_triangle(p, a, b, c);
    return {a + d2 / (d2 - d6) * ac, TriangleFeature::edge20};
  }
  const Real va = d3 * d6 - d5 * d4;
  if (va <= 0 && d4 - d3 >= 0 && d5 - d6 >= 0) {
    if (!((d4 - d3) + (d5 - d6) > 0)) return closest_point_on_flat_triangle(p, a, b, c);
    return {b + (d4 - d3) / ((d4 - d3) + (d5 - d6)) * (c - b), TriangleFeature::edge12};
  }
  // va + vb + vc = |ab x ac|^2 = |ab|^2 |ac|^2 sin^2(angle at a), computed with a round-off of
  // a few epsilon of |ab|^2 |ac|^2 (it cancels): where it is not well above that, the face's
  // barycentrics are round-off, and the triangle (a sliver within ~1e-7 of its edges) is flat.
  const Real area2 = va + vb + vc;
  if (!(area2 > 64 * std::numeric_limits<Real>::epsilon() * ab.squaredNorm() * ac.squaredNorm()))
    return closest_point_on_flat_triangle(p, a, b, c);
  const Real denom = 1 / area2;
  return {a + ab * (vb * denom) + ac * (vc * denom), TriangleFeature::face};
}

namespace {

Real box_distance_squared(const ColliderMesh::Node& n, const Vec3& x) {
  const Vec3 d = (n.lo - x).cwiseMax(x - n.hi).cwiseMax(0);
  return d.squaredNorm();
}

// Median split on the longest axis of the centroids' box; leaves of at most 4 triangles. The
// depth is at most ceil(log2(n / 4)) + 1, far below the query stack's 64.
Index build_node(ColliderMesh& m, const std::vector<Vec3>& centroid, Index first, Index count) {
  const Index self = Index(m.nodes.size());
  m.nodes.emplace_back();
  Vec3 lo = Vec3::Constant(std::numeric_limits<Real>::infinity()), hi = -lo;
  Vec3 clo = lo, chi = hi;
  for (Index k = first; k < first + count; ++k) {
    const auto& t = m.triangles[std::size_t(m.order[std::size_t(k)])];
    for (Index v : t) {
      lo = lo.cwiseMin(m.vertices[std::size_t(v)]);
      hi = hi.cwiseMax(m.vertices[std::size_t(v)]);
    }
    clo = clo.cwiseMin(centroid[std::size_t(m.order[std::size_t(k)])]);
    chi = chi.cwiseMax(centroid[std::size_t(m.order[std::size_t(k)])]);
  }
  m.nodes[std::size_t(self)].lo = lo;
  m.nodes[std::size_t(self)].hi = hi;
  if (count <= 4) {
    m.nodes[std::size_t(self)].first = first;
    m.nodes[std::size_t(self)].count = count;
    return self;
  }
  int axis = 0;
  (chi - clo).maxCoeff(&axis);
  const Index half = count / 2;
  auto begin = m.order.begin() + first;
  std::nth_element(begin, begin + half, begin + count, [&](Index p, Index q) {
    const Real cp = centroid[std::size_t(p)][axis], cq = centroid[std::size_t(q)][axis];
    return cp < cq || (cp == cq && p < q);  // a total order: the same tree on every platform
  });
  build_node(m, centroid, first, half);
  const Index right = build_node(m, centroid, first + half, count - half);
  m.nodes[std::size_t(self)].right = right;
  return self;
}

}  // namespace

namespace {

// The pseudonormal of the closest feature of triangle t (Baerentzen & Aanaes 2005).
Vec3 feature_normal(const ColliderMesh& mesh, std::size_t t, TriangleFeature feature) {
  const auto& tri = mesh.triangles[t];
  switch (feature) {
    case TriangleFeature::vertex0: return mesh.vertex_normal[std::size_t(tri[0])];
    case TriangleFeature::vertex1: return mesh.vertex_normal[std::size_t(tri[1])];
    case TriangleFeature::vertex2: return mesh.vertex_normal[std::size_t(tri[2])];
    case TriangleFeature::edge01: return mesh.edge_normal[t][0];
    case TriangleFeature::edge12: return mesh.edge_normal[t][1];
    case TriangleFeature::edge20: return mesh.edge_normal[t][2];
    case TriangleFeature::face: break;
  }
  return mesh.face_normal[t];
}

TrianglePoint closest_on(const ColliderMesh& mesh, Index t, const Vec3& x) {
  const auto& tri = mesh.triangles[std::size_t(t)];
  return closest_point_on_triangle(x, mesh.vertices[std::size_t(tri[0])], mesh.vertices[std::size_t(tri[1])],
                                   mesh.vertices[std::size_t(tri[2])]);
}

// Whether triangle t at squared distance d2 beats `best`: nearer, or as near with a lower
// number. Every search below then finds the same triangle however it is ordered or bounded
// (hierarchy, hint, nearby triangles): no search's answer depends on the searches before it.
bool nearer(Real d2, Index t, const MeshPoint& best) {
  return d2 < best.distance_squared || (d2 == best.distance_squared && t < best.triangle);
}

}  // namespace

MeshPoint nearest_among(const ColliderMesh& mesh, const Vec3& x, const NearbyTriangles& near, Real max_distance_squared) {
  MeshPoint best;
  best.distance_squared = max_distance_squared;
  TriangleFeature feature = TriangleFeature::face;
  for (std::uint32_t k = 0; k < near.count; ++k) {
    const Index t = near.triangles[k];
    const TrianglePoint p = closest_on(mesh, t, x);
    const Real d2 = (x - p.point).squaredNorm();
    if (nearer(d2, t, best)) {
      best.distance_squared = d2;
      best.triangle = t;
      best.point = p.point;
      feature = p.feature;
    }
  }
  if (best.triangle >= 0) best.pseudonormal = feature_normal(mesh, std::size_t(best.triangle), feature);
  return best;
}

void nearby_triangles(const ColliderMesh& mesh, const Vec3& x, Real radius, std::vector<Index>& out) {
  const Real r2 = radius * radius;
  Index stack[64];
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const Index i = stack[--top];
    const ColliderMesh::Node& n = mesh.nodes[std::size_t(i)];
    if (box_distance_squared(n, x) > r2) continue;
    if (n.count > 0) {
      for (Index k = n.first; k < n.first + n.count; ++k) {
        const Index t = mesh.order[std::size_t(k)];
        if ((x - closest_on(mesh, t, x).point).squaredNorm() <= r2) out.push_back(t);
      }
      continue;
    }
    stack[top++] = n.right;
    stack[top++] = i + 1;
  }
}

MeshPoint nearest_point(const ColliderMesh& mesh, const Vec3& x, Real max_distance_squared, NearbyGather& gather) {
  // nearest_point's traversal, its boxes pruned at the running nearby radius instead of the
  // running nearest distance; each triangle within that radius kept (up to `cap`), those within
  // the final radius appended in order.
  constexpr int cap = 64;
  Index kept[cap];
  Real kept_d2[cap];
  int count = 0;
  bool overflow = false;
  MeshPoint best;
  best.distance_squared = max_distance_squared;
  TriangleFeature feature = TriangleFeature::face;
  auto radius_squared = [&] {
    const Real r = nearby_radius(std::sqrt(best.distance_squared), gather.extra, x);
    return r * r;
  };
  Real r2 = radius_squared();
  Index stack[64];
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const Index i = stack[--top];
    const ColliderMesh::Node& n = mesh.nodes[std::size_t(i)];
    if (box_distance_squared(n, x) > r2) continue;
    if (n.count > 0) {
      for (Index k = n.first; k < n.first + n.count; ++k) {
        const Index t = mesh.order[std::size_t(k)];
        const TrianglePoint p = closest_on(mesh, t, x);
        const Real d2 = (x - p.point).squaredNorm();
        if (nearer(d2, t, best)) {
          best.distance_squared = d2;
          best.triangle = t;
          best.point = p.point;
          feature = p.feature;
          r2 = radius_squared();
        }
        if (d2 <= r2) {
          if (count < cap) {
            kept[count] = t;
            kept_d2[count++] = d2;
          } else {
            overflow = true;
          }
        }
      }
      continue;
    }
    const Index l = i + 1, r = n.right;
    const Real dl = box_distance_squared(mesh.nodes[std::size_t(l)], x), dr = box_distance_squared(mesh.nodes[std::size_t(r)], x);
    if (dl < dr) {
      stack[top++] = r;
      stack[top++] = l;
    } else {
      stack[top++] = l;
      stack[top++] = r;
    }
  }
  if (best.triangle >= 0) {
    best.pseudonormal = feature_normal(mesh, std::size_t(best.triangle), feature);
    gather.gathered = !overflow && gather.out;
    if (gather.gathered)
      for (int k = 0; k < count; ++k)
        if (kept_d2[k] <= r2) gather.out->push_back(kept[k]);
  }
  return best;
}

MeshPoint nearest_point(const ColliderMesh& mesh, const Vec3& x, Real max_distance_squared) {
  MeshPoint best;
  best.distance_squared = max_distance_squared;
  TriangleFeature feature = TriangleFeature::face;
  Index stack[64];
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const Index i = stack[--top];
    const ColliderMesh::Node& n = mesh.nodes[std::size_t(i)];
    if (box_distance_squared(n, x) > best.distance_squared) continue;  // equally near: a lower number may lie there
    if (n.count > 0) {
      for (Index k = n.first; k < n.first + n.count; ++k) {
        const Index t = mesh.order[std::size_t(k)];
        const auto& tri = mesh.triangles[std::size_t(t)];
        const TrianglePoint p = closest_point_on_triangle(x, mesh.vertices[std::size_t(tri[0])],
                                                          mesh.vertices[std::size_t(tri[1])], mesh.vertices[std::size_t(tri[2])]);
        const Real d2 = (x - p.point).squaredNorm();
        if (nearer(d2, t, best)) {
          best.distance_squared = d2;
          best.triangle = t;
          best.point = p.point;
          feature = p.feature;
        }
      }
      continue;
    }
    // Nearer child last, so it is searched first and prunes the other.
    const Index l = i + 1, r = n.right;
    const Real dl = box_distance_squared(mesh.nodes[std::size_t(l)], x), dr = box_distance_squared(mesh.nodes[std::size_t(r)], x);
    if (dl < dr) {
      stack[top++] = r;
      stack[top++] = l;
    } else {
      stack[top++] = l;
      stack[top++] = r;
    }
  }
  if (best.triangle >= 0) best.pseudonormal = feature_normal(mesh, std::size_t(best.triangle), feature);
  return best;
}

bool closed_surface(const std::vector<std::array<Index, 3>>& triangles) {
  std::map<std::pair<Index, Index>, int> directed;
  for (const auto& f : triangles)
    for (int e = 0; e < 3; ++e) ++directed[{f[std::size_t(e)], f[std::size_t((e + 1) % 3)]}];
  return std::all_of(directed.begin(), directed.end(), [&](const auto& kv) {
    const auto rev = directed.find({kv.first.second, kv.first.first});
    return kv.second == 1 && rev != directed.end() && rev->second == 1;
  });
}

ColliderMesh make_collider_mesh(std::vector<Vec3> vertices, std::vector<std::array<Index, 3>> triangles,
                                const std::string& where, const std::vector<int>& triangle_line) {
  ColliderMesh m;
  m.vertices = std::move(vertices);
  m.triangles = std::move(triangles);
  const std::size_t nt = m.triangles.size();
  if (nt == 0) throw InputError(where, "the mesh has no faces");
  for (std::size_t t = 0; t < nt; ++t) {
    const auto& f = m.triangles[t];
    const Vec3 n = (m.vertices[std::size_t(f[1])] - m.vertices[std::size_t(f[0])])
                       .cross(m.vertices[std::size_t(f[2])] - m.vertices[std::size_t(f[0])]);
    if (!(n.norm() > 0))
      throw InputError(t < triangle_line.size() ? where + ":" + std::to_string(triangle_line[t]) : where,
                       "a zero-area face: a collider surface needs a normal on every triangle");
  }
  m.closed = closed_surface(m.triangles);
  if (m.closed) {
    // Divergence theorem: 6 V = sum over faces of a . (b x c). Negative: the faces point inward.
    Real six_volume = 0;
    for (const auto& f : m.triangles)
      six_volume += m.vertices[std::size_t(f[0])].dot(m.vertices[std::size_t(f[1])].cross(m.vertices[std::size_t(f[2])]));
    if (six_volume < 0)
      for (auto& f : m.triangles) std::swap(f[1], f[2]);
  }
  // Unique edges and their triangles (any number: an open or non-manifold surface too).
  std::map<std::pair<Index, Index>, Index> edge_id;
  m.edge_index.resize(nt);
  std::vector<Index> count;
  for (std::size_t t = 0; t < nt; ++t)
    for (int e = 0; e < 3; ++e) {
      const Index i = m.triangles[t][std::size_t(e)], j = m.triangles[t][std::size_t((e + 1) % 3)];
      const auto [it, fresh] = edge_id.try_emplace({std::min(i, j), std::max(i, j)}, Index(count.size()));
      if (fresh) count.push_back(0);
      ++count[std::size_t(it->second)];
      m.edge_index[t][std::size_t(e)] = it->second;
    }
  m.edge_face_begin.assign(count.size() + 1, 0);
  for (std::size_t k = 0; k < count.size(); ++k) m.edge_face_begin[k + 1] = m.edge_face_begin[k] + count[k];
  m.edge_faces.resize(std::size_t(m.edge_face_begin.back()));
  std::vector<Index> fill(m.edge_face_begin.begin(), m.edge_face_begin.end() - 1);
  for (std::size_t t = 0; t < nt; ++t)
    for (int e = 0; e < 3; ++e) m.edge_faces[std::size_t(fill[std::size_t(m.edge_index[t][std::size_t(e)])]++)] = Index(t);
  m.face_normal.resize(nt);
  m.vertex_normal.resize(m.vertices.size());
  m.edge_normal.resize(nt);
  std::vector<Vec3> centroid(nt);
  for (std::size_t t = 0; t < nt; ++t) {
    const auto& f = m.triangles[t];
    centroid[t] = (m.vertices[std::size_t(f[0])] + m.vertices[std::size_t(f[1])] + m.vertices[std::size_t(f[2])]) / 3;
  }
  m.order.resize(nt);
  std::iota(m.order.begin(), m.order.end(), Index(0));
  m.nodes.reserve(2 * nt);
  build_node(m, centroid, 0, Index(nt));
  refit(m);  // the pseudonormals
  return m;
}

void refit(ColliderMesh& m) {
  const std::size_t nt = m.triangles.size();
  for (auto& n : m.vertex_normal) n.setZero();
  for (std::size_t t = 0; t < nt; ++t) {
    const auto& f = m.triangles[t];
    const Vec3 p[3] = {m.vertices[std::size_t(f[0])], m.vertices[std::size_t(f[1])], m.vertices[std::size_t(f[2])]};
    const Vec3 c = (p[1] - p[0]).cross(p[2] - p[0]);
    // A face that collapsed while deforming keeps its last normal.
    const Real len = c.norm();
    if (len > 0) m.face_normal[t] = c / len;
    const Vec3& n = m.face_normal[t];
    // Angle-weighted vertex pseudonormal (Baerentzen & Aanaes 2005, eq. 3; Thuermer & Wuethrich 1998).
    for (int k = 0; k < 3; ++k) {
      const Vec3 u = (p[(k + 1) % 3] - p[k]).normalized(), v = (p[(k + 2) % 3] - p[k]).normalized();
      m.vertex_normal[std::size_t(f[std::size_t(k)])] += std::acos(std::clamp(u.dot(v), Real(-1), Real(1))) * n;
    }
  }
  for (auto& n : m.vertex_normal)
    if (n.norm() > 0) n.normalize();
  // Edge pseudonormal: the sum of the normals of the edge's faces.
  for (std::size_t t = 0; t < nt; ++t)
    for (int e = 0; e < 3; ++e) {
      const Index k = m.edge_index[t][std::size_t(e)];
      Vec3 sum = Vec3::Zero();
      for (Index q = m.edge_face_begin[std::size_t(k)]; q < m.edge_face_begin[std::size_t(k) + 1]; ++q)
        sum += m.face_normal[std::size_t(m.edge_faces[std::size_t(q)])];
      m.edge_normal[t][std::size_t(e)] = sum;
    }
  // Boxes bottom up: children have larger indices than their parent (depth-first order).
  for (std::size_t i = m.nodes.size(); i-- > 0;) {
    ColliderMesh::Node& n = m.nodes[i];
    if (n.count > 0) {
      n.lo = Vec3::Constant(std::numeric_limits<Real>::infinity());
      n.hi = -n.lo;
      for (Index k = n.first; k < n.first + n.count; ++k)
        for (Index v : m.triangles[std::size_t(m.order[std::size_t(k)])]) {
          n.lo = n.lo.cwiseMin(m.vertices[std::size_t(v)]);
          n.hi = n.hi.cwiseMax(m.vertices[std::size_t(v)]);
        }
    } else {
      const ColliderMesh::Node& l = m.nodes[i + 1];
      const ColliderMesh::Node& r = m.nodes[std::size_t(n.right)];
      n.lo = l.lo.cwiseMin(r.lo);
      n.hi = l.hi.cwiseMax(r.hi);
    }
  }
}

Vec3 barycentric(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 v0 = b - a, v1 = c - a, v2 = p - a;
  const Real d00 = v0.dot(v0), d01 = v0.dot(v1), d11 = v1.dot(v1), d20 = v2.dot(v0), d21 = v2.dot(v1);
  const Real denom = d00 * d11 - d01 * d01;
  if (!(denom > 64 * std::numeric_limits<Real>::epsilon() * d00 * d11)) {
    // No area (closest_point_on_flat_triangle): the weights of the point of its edges nearest p.
    const TrianglePoint q = closest_point_on_flat_triangle(p, a, b, c);
    auto along = [&](const Vec3& u, const Vec3& v) {
      const Real l2 = (v - u).squaredNorm();
      return l2 > 0 ? std::clamp((q.point - u).dot(v - u) / l2, Real(0), Real(1)) : Real(0);
    };
    switch (q.feature) {
      case TriangleFeature::vertex1: return {0, 1, 0};
      case TriangleFeature::vertex2: return {0, 0, 1};
      case TriangleFeature::edge01: { const Real t = along(a, b); return {1 - t, t, 0}; }
      case TriangleFeature::edge12: { const Real t = along(b, c); return {0, 1 - t, t}; }
      case TriangleFeature::edge20: { const Real t = along(c, a); return {t, 0, 1 - t}; }
      default: return {1, 0, 0};
    }
  }
  const Real v = (d11 * d20 - d01 * d21) / denom, w = (d00 * d21 - d01 * d20) / denom;
  return {1 - v - w, v, w};
}

Real bounding_box_distance(const ColliderMesh& mesh, const Vec3& x) {
  return std::sqrt(box_distance_squared(mesh.nodes[0], x));
}

Real hinted_bound(const ColliderMesh& mesh, const Vec3& x, const Index* hint, Real bound) {
  if (!hint || *hint < 0 || std::size_t(*hint) >= mesh.triangles.size()) return bound;
  const auto& t = mesh.triangles[std::size_t(*hint)];
  const TrianglePoint p = closest_point_on_triangle(x, mesh.vertices[std::size_t(t[0])], mesh.vertices[std::size_t(t[1])],
                                                    mesh.vertices[std::size_t(t[2])]);
  const Real d2 = (x - p.point).squaredNorm();
  return std::min(bound, d2 + d2 * Real(1e-12) + std::numeric_limits<Real>::min());
}

Real mesh_signed_distance(const ColliderMesh& mesh, const Vec3& x, const Vec3* side, Real reach, Vec3& normal,
                          Index* hint, const NearbyTriangles* near, NearbyGather* gather) {
  constexpr Real inf = std::numeric_limits<Real>::infinity();
  if (gather) gather->gathered = false;
  normal = Vec3::UnitY();
  if (mesh.closed) {
    // Outside the bounding box by more than reach: outside the solid, farther than reach.
    if (box_distance_squared(mesh.nodes[0], x) > reach * reach) return inf;
    reach = inf;  // a point inside is inside at any depth
  } else if (side) {
    reach = std::max(reach, (x - *side).norm());  // a shell crossed since `side` lies within this
  }
  const MeshPoint q = near && near->covers(x) ? nearest_among(mesh, x, *near, reach * reach)
                      : gather ? nearest_point(mesh, x, hinted_bound(mesh, x, hint, reach * reach), *gather)
                               : nearest_point(mesh, x, hinted_bound(mesh, x, hint, reach * reach));
  if (q.triangle < 0) return inf;
  if (hint) *hint = q.triangle;
  const Real d = std::sqrt(q.distance_squared);
  const Vec3 diff = x - q.point;
  const Real s = diff.dot(q.pseudonormal);
  Real sign = 1;
  Vec3 out = q.pseudonormal;  // the outward direction where x lies on the surface
  if (mesh.closed) {
    sign = s >= 0 ? 1 : -1;
  } else if (side) {
    // A two-sided shell: outside is the side the particle came from.
    const Real from = (*side - q.point).dot(q.pseudonormal);
    if ((from > 0 && s < 0) || (from < 0 && s > 0)) sign = -1;
    if (from < 0) out = -out;
  }
  normal = d > 0 ? Vec3(sign * diff / d) : Vec3(out.normalized());
  return sign * d;
}

}  // namespace taut::collision
