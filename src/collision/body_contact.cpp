#include "collision/body_contact.hpp"

#include <algorithm>
#include <cmath>
#include <utility>

namespace taut::collision {

void build_contact_surface(Model& model, const SceneDesc& scene) {
  ContactSurface& s = model.contact;
  s = ContactSurface{};
  if (!scene.contact || !scene.contact->any()) return;
  s.self = scene.contact->self;
  s.objects = scene.contact->objects;
  s.thickness = scene.contact->thickness;
  s.friction = scene.contact->friction;
  // build_model makes one ObjectRange per scene object, in order.
  std::vector<Real> radius(model.particle_count(), 0);
  std::vector<Index> owner(model.particle_count(), -1);
  std::vector<std::pair<std::array<Index, 2>, Index>> edges;
  for (std::size_t o = 0; o < model.objects.size(); ++o) {
    const ObjectRange& r = model.objects[o];
    const Real rope_radius = r.type == ObjectType::rope ? scene.objects[o].material.radius.value_or(0) : Real(0);
    for (const auto& t : r.triangles) {
      s.triangles.push_back(t);
      s.triangle_object.push_back(Index(o));
      for (int k = 0; k < 3; ++k) {
        const Index a = t[std::size_t(k)], b = t[std::size_t((k + 1) % 3)];
        edges.push_back({{std::min(a, b), std::max(a, b)}, Index(o)});
        owner[std::size_t(a)] = Index(o);
      }
    }
    for (std::size_t k = 0; k + 1 < r.polyline.size(); ++k) {
      const Index a = r.polyline[k], b = r.polyline[k + 1];
      edges.push_back({{std::min(a, b), std::max(a, b)}, Index(o)});
    }
    for (Index i : r.polyline) {
      owner[std::size_t(i)] = Index(o);
      radius[std::size_t(i)] = rope_radius;
    }
  }
  std::sort(edges.begin(), edges.end());
  edges.erase(std::unique(edges.begin(), edges.end()), edges.end());
  for (const auto& [e, o] : edges) {
    s.edges.push_back(e);
    s.edge_object.push_back(o);
    s.edge_radius.push_back(std::max(radius[std::size_t(e[0])], radius[std::size_t(e[1])]));
  }
  for (std::size_t i = 0; i < owner.size(); ++i)
    if (owner[i] >= 0) {
      s.vertices.push_back(Index(i));
      s.vertex_object.push_back(owner[i]);
      s.vertex_radius.push_back(radius[i]);
    }
}

bool excluded_pair(const Model& model, SurfaceContactKind kind, const std::array<Index, 4>& p, Index object_a,
                   Index object_b) {
  const ContactSurface& s = model.contact;
  if (object_a == object_b ? !s.self : !s.objects) return true;
  // Shares a particle: the vertex is a corner of the triangle, or the edges meet.
  if (kind == SurfaceContactKind::vertex_triangle) {
    if (p[0] == p[1] || p[0] == p[2] || p[0] == p[3]) return true;
  } else if (p[0] == p[2] || p[0] == p[3] || p[1] == p[2] || p[1] == p[3]) {
    return true;
  }
  const auto& w = model.inverse_mass;
  return w[std::size_t(p[0])] == 0 && w[std::size_t(p[1])] == 0 && w[std::size_t(p[2])] == 0 &&
         w[std::size_t(p[3])] == 0;
}

void collide_bodies(const Model& model, const std::vector<Vec3>& start, const std::vector<Vec3>& predicted,
                    BodyContactScratch& scratch, std::vector<SurfaceContact>& contacts) {
  contacts.clear();
  const ContactSurface& s = model.contact;
  if (!s.enabled()) return;
  const std::size_t nv = s.vertices.size(), ne = s.edges.size(), nt = s.triangles.size();
  auto& boxes = scratch.boxes;
  auto& sweep = scratch.sweep;
  boxes.resize(nv + ne + nt);
  sweep.resize(predicted.size());
  for (Index i : s.vertices) sweep[std::size_t(i)] = (predicted[std::size_t(i)] - start[std::size_t(i)]).norm();
  const Real slack = s.thickness;  // beyond the contact distance: room for the solve's corrections
  auto box_of = [&](const Index* p, int count, Real grow) {
    Box b{start[std::size_t(p[0])].cwiseMin(predicted[std::size_t(p[0])]),
          start[std::size_t(p[0])].cwiseMax(predicted[std::size_t(p[0])])};
    for (int k = 1; k < count; ++k) {
      const std::size_t i = std::size_t(p[k]);
      b.lo = b.lo.cwiseMin(start[i]).cwiseMin(predicted[i]);
      b.hi = b.hi.cwiseMax(start[i]).cwiseMax(predicted[i]);
    }
    // Each box grows by its radius and by half the search distance's thickness plus slack: two
    // boxes overlap when their primitives may come within D + slack.
    b.lo.array() -= grow;
    b.hi.array() += grow;
    return b;
  };
  const Real half = (s.thickness + slack) / 2;
  Real extent = 0;
  for (std::size_t k = 0; k < nv; ++k) boxes[k] = box_of(&s.vertices[k], 1, s.vertex_radius[k] + half);
  for (std::size_t k = 0; k < ne; ++k) {
    boxes[nv + k] = box_of(s.edges[k].data(), 2, s.edge_radius[k] + half);
    extent += (boxes[nv + k].hi - boxes[nv + k].lo).maxCoeff();
  }
  for (std::size_t k = 0; k < nt; ++k) {
    boxes[nv + ne + k] = box_of(s.triangles[k].data(), 3, half);
    extent += (boxes[nv + ne + k].hi - boxes[nv + ne + k].lo).maxCoeff();
  }
  if (ne + nt == 0) return;
  // Cells as large as the mean edge/triangle box: each such box covers at most 2 cells an axis
  // on average, and a cell holds a few primitives of a surface in its rest state.
  const Real cell = std::max(extent / Real(ne + nt), Real(1e-9));
  scratch.grid.build(boxes, cell);
  const std::size_t e0 = nv, t0 = nv + ne;
  auto kind_of = [&](std::uint32_t b) { return b < e0 ? 0 : b < t0 ? 1 : 2; };
  const auto& rest = model.rest_position;
  const auto& x = predicted;
  auto consider = [&](std::uint32_t i, std::uint32_t j) {
        SurfaceContact c;
        Index oa, ob;
        Real ra, rb;
        if (kind_of(i) == 0) {
          const std::size_t v = i, t = j - t0;
          c.kind = SurfaceContactKind::vertex_triangle;
          c.particles = {s.vertices[v], s.triangles[t][0], s.triangles[t][1], s.triangles[t][2]};
          oa = s.vertex_object[v];
          ob = s.triangle_object[t];
          ra = s.vertex_radius[v];
          rb = 0;
        } else {
          const std::size_t e = i - e0, f = j - e0;
          c.kind = SurfaceContactKind::edge_edge;
          c.particles = {s.edges[e][0], s.edges[e][1], s.edges[f][0], s.edges[f][1]};
          oa = s.edge_object[e];
          ob = s.edge_object[f];
          ra = s.edge_radius[e];
          rb = s.edge_radius[f];
        }
        if (excluded_pair(model, c.kind, c.particles, oa, ob)) return;
        c.distance = s.thickness + ra + rb;
        const auto& p = c.particles;
        const Real search = c.distance + slack;
        if (oa == ob && pair_distance(c.kind, rest[std::size_t(p[0])], rest[std::size_t(p[1])], rest[std::size_t(p[2])],
                                      rest[std::size_t(p[3])]) <= search)
          return;  // the rest neighbourhood
        const bool vt = c.kind == SurfaceContactKind::vertex_triangle;
        const Real sa = vt ? sweep[std::size_t(p[0])] : std::max(sweep[std::size_t(p[0])], sweep[std::size_t(p[1])]);
        const Real sb = vt ? std::max({sweep[std::size_t(p[1])], sweep[std::size_t(p[2])], sweep[std::size_t(p[3])]})
                           : std::max(sweep[std::size_t(p[2])], sweep[std::size_t(p[3])]);
        if (pair_distance(c.kind, x[std::size_t(p[0])], x[std::size_t(p[1])], x[std::size_t(p[2])], x[std::size_t(p[3])]) -
                (sa + sb) > search)
          return;  // the motion bound
        contacts.push_back(c);
  };
  // Vertex-triangle pairs first, then edge-edge pairs, each in the grid's order.
  scratch.grid.for_each_pair_between(0, std::uint32_t(e0), std::uint32_t(t0), std::uint32_t(t0 + nt), consider);
  scratch.grid.for_each_pair_between(std::uint32_t(e0), std::uint32_t(t0), std::uint32_t(e0), std::uint32_t(t0), consider);
}

std::size_t count_crossing_triangles(const Model& model, const std::vector<Vec3>& x, BodyContactScratch& scratch) {
  auto& boxes = scratch.boxes;
  boxes.clear();
  std::vector<const std::array<Index, 3>*> triangles;  // diagnostics: outside the step, may allocate
  Real extent = 0;
  for (const ObjectRange& o : model.objects)
    for (const auto& t : o.triangles) {
      const Vec3& a = x[std::size_t(t[0])];
      const Vec3& b = x[std::size_t(t[1])];
      const Vec3& c = x[std::size_t(t[2])];
      boxes.push_back({a.cwiseMin(b).cwiseMin(c), a.cwiseMax(b).cwiseMax(c)});
      extent += (boxes.back().hi - boxes.back().lo).maxCoeff();
      triangles.push_back(&t);
    }
  if (boxes.empty()) return 0;
  scratch.grid.build(boxes, std::max(extent / Real(boxes.size()), Real(1e-9)));
  std::size_t crossing = 0;
  scratch.grid.for_each_pair([](std::uint32_t, std::uint32_t) { return true; },
                             [&](std::uint32_t i, std::uint32_t j) {
                               const auto& t = *triangles[i];
                               const auto& u = *triangles[j];
                               for (Index a : t)
                                 for (Index b : u)
                                   if (a == b) return;  // neighbours meet at shared particles
                               if (triangles_cross({x[std::size_t(t[0])], x[std::size_t(t[1])], x[std::size_t(t[2])]},
                                                   {x[std::size_t(u[0])], x[std::size_t(u[1])], x[std::size_t(u[2])]}))
                                 ++crossing;
                             });
  return crossing;
}

}  // namespace taut::collision
