#include "collision/body_contact.hpp"

#include <algorithm>
#include <cmath>
#include <utility>

namespace taut::collision {

namespace {

// The pair (box i < box j) as a SurfaceContact with its objects and radii.
struct PairInfo {
  SurfaceContact c;
  Index object_a, object_b;
};

PairInfo pair_of(const ContactSurface& s, std::uint32_t i, std::uint32_t j) {
  const std::size_t nv = s.vertices.size(), e0 = nv, t0 = nv + s.edges.size();
  PairInfo r;
  Real ra, rb;
  if (i < e0) {
    const std::size_t v = i, t = j - t0;
    r.c.kind = SurfaceContactKind::vertex_triangle;
    r.c.particles = {s.vertices[v], s.triangles[t][0], s.triangles[t][1], s.triangles[t][2]};
    r.object_a = s.vertex_object[v];
    r.object_b = s.triangle_object[t];
    ra = s.vertex_radius[v];
    rb = 0;
  } else {
    const std::size_t e = i - e0, f = j - e0;
    r.c.kind = SurfaceContactKind::edge_edge;
    r.c.particles = {s.edges[e][0], s.edges[e][1], s.edges[f][0], s.edges[f][1]};
    r.object_a = s.edge_object[e];
    r.object_b = s.edge_object[f];
    ra = s.edge_radius[e];
    rb = s.edge_radius[f];
  }
  r.c.distance = s.thickness + ra + rb;
  return r;
}

bool shares_particle(SurfaceContactKind kind, const std::array<Index, 4>& p) {
  if (kind == SurfaceContactKind::vertex_triangle) return p[0] == p[1] || p[0] == p[2] || p[0] == p[3];
  return p[0] == p[2] || p[0] == p[3] || p[1] == p[2] || p[1] == p[3];
}

// The boxes of every primitive over the particles' positions a and b, grown by its radius plus
// `half` plus the largest grow_i of its particles (none: no per-particle term). Returns the sum
// of the edges' and triangles' largest box extents (the grid's cell size).
Real fill_boxes(const ContactSurface& s, const std::vector<Vec3>& a, const std::vector<Vec3>& b, Real half,
                const std::vector<Real>* grow, std::vector<Box>& boxes) {
  const std::size_t nv = s.vertices.size(), ne = s.edges.size(), nt = s.triangles.size();
  boxes.resize(nv + ne + nt);
  auto box_of = [&](const Index* p, int count, Real g) {
    Box x{a[std::size_t(p[0])].cwiseMin(b[std::size_t(p[0])]), a[std::size_t(p[0])].cwiseMax(b[std::size_t(p[0])])};
    Real most = grow ? (*grow)[std::size_t(p[0])] : Real(0);
    for (int k = 1; k < count; ++k) {
      const std::size_t i = std::size_t(p[k]);
      x.lo = x.lo.cwiseMin(a[i]).cwiseMin(b[i]);
      x.hi = x.hi.cwiseMax(a[i]).cwiseMax(b[i]);
      if (grow) most = std::max(most, (*grow)[i]);
    }
    x.lo.array() -= g + most;
    x.hi.array() += g + most;
    return x;
  };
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
  return extent;
}

// Cells as large as the mean edge/triangle box: each such box covers at most 2 cells an axis
// on average, and a cell holds a few primitives of a surface in its rest state.
Real cell_size(const ContactSurface& s, Real extent) {
  return std::max(extent / Real(s.edges.size() + s.triangles.size()), Real(1e-9));
}

// Vertex-triangle pairs first, then edge-edge pairs, each in the grid's order.
template <class F>
void for_each_box_pair(const ContactSurface& s, const SortedGrid& grid, const F& f) {
  const auto e0 = std::uint32_t(s.vertices.size()), t0 = std::uint32_t(e0 + s.edges.size()),
             end = std::uint32_t(t0 + s.triangles.size());
  grid.for_each_pair_between(0, e0, t0, end, f);
  grid.for_each_pair_between(e0, t0, e0, t0, f);
}

}  // namespace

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
  if (shares_particle(kind, p)) return true;
  const auto& w = model.inverse_mass;
  return w[std::size_t(p[0])] == 0 && w[std::size_t(p[1])] == 0 && w[std::size_t(p[2])] == 0 &&
         w[std::size_t(p[3])] == 0;
}

void build_rest_neighbourhood(const Model& model, BodyContactScratch& scratch) {
  // The pairs of one object, sharing no particle, within their search distance D + thickness at
  // rest: from the grid over the rest boxes grown by radius + thickness (a pair within its search
  // distance has overlapping boxes), then the exact distance, once.
  const ContactSurface& s = model.contact;
  const std::size_t listed = s.vertices.size() + s.edges.size();
  scratch.rest_neighbour_first.assign(listed + 1, 0);
  scratch.rest_neighbour.clear();
  scratch.rest_revision = model.revision;
  scratch.rest_built = true;
  if (s.edges.empty() && s.triangles.empty()) return;
  const auto& rest = model.rest_position;
  std::vector<Box> boxes;
  const Real extent = fill_boxes(s, rest, rest, s.thickness, nullptr, boxes);
  SortedGrid grid;
  grid.build(boxes, cell_size(s, extent));
  std::vector<std::array<std::uint32_t, 2>> pairs;
  for_each_box_pair(s, grid, [&](std::uint32_t i, std::uint32_t j) {
    const PairInfo q = pair_of(s, i, j);
    const auto& p = q.c.particles;
    if (q.object_a != q.object_b || shares_particle(q.c.kind, p)) return;
    if (pair_distance(q.c.kind, rest[std::size_t(p[0])], rest[std::size_t(p[1])], rest[std::size_t(p[2])],
                      rest[std::size_t(p[3])]) <= q.c.distance + s.thickness)
      pairs.push_back({i, j});
  });
  std::sort(pairs.begin(), pairs.end());
  for (const auto& [i, j] : pairs) {
    ++scratch.rest_neighbour_first[i + 1];
    scratch.rest_neighbour.push_back(j);
  }
  for (std::size_t k = 0; k < listed; ++k) scratch.rest_neighbour_first[k + 1] += scratch.rest_neighbour_first[k];
}

bool rest_neighbours(const BodyContactScratch& scratch, std::uint32_t i, std::uint32_t j) {
  if (std::size_t(i) + 1 >= scratch.rest_neighbour_first.size()) return false;
  const std::uint32_t* first = scratch.rest_neighbour.data() + scratch.rest_neighbour_first[i];
  const std::uint32_t* last = scratch.rest_neighbour.data() + scratch.rest_neighbour_first[i + 1];
  return first != last && std::binary_search(first, last, j);  // mostly empty: a mesh's rest spacing exceeds it
}

namespace {

// A detection at P = start: the bound b, the boxes at P grown by b, the grid, the candidate list.
void detect(const Model& model, const std::vector<Vec3>& start, const std::vector<Vec3>& predicted, int substeps_left,
            Real h, BodyContactScratch& scratch) {
  const ContactSurface& s = model.contact;
  if (!scratch.rest_built || scratch.rest_revision != model.revision) build_rest_neighbourhood(model, scratch);
  ++scratch.detections;
  scratch.anchor.resize(start.size());
  scratch.bound.resize(start.size());
  const Real k = Real(std::max(substeps_left, 1));
  const Real reach = model.gravity.norm() * (k * h) * (k * h) / 2;
  for (Index i : s.vertices) {
    const std::size_t u = std::size_t(i);
    scratch.anchor[u] = start[u];
    scratch.bound[u] = s.thickness / 2 + Real(1.25) * (k * (predicted[u] - start[u]).norm() + reach);
  }
  const Real half = s.thickness;  // (D + slack) / 2 without the radii
  const Real extent = fill_boxes(s, start, start, half, &scratch.bound, scratch.boxes);
  scratch.grid.build(scratch.boxes, cell_size(s, extent));
  auto& list = scratch.candidates;
  list.clear();
  for_each_box_pair(s, scratch.grid, [&](std::uint32_t i, std::uint32_t j) {
    const PairInfo q = pair_of(s, i, j);
    if (excluded_pair(model, q.c.kind, q.c.particles, q.object_a, q.object_b)) return;
    if (q.object_a == q.object_b && rest_neighbours(scratch, i, j)) return;
    // Out of reach while the bound holds: d >= d(P) - (B_A + B_B) > D + slack all along.
    const auto& p = q.c.particles;
    const auto& b = scratch.bound;
    const bool vt = q.c.kind == SurfaceContactKind::vertex_triangle;
    const Real ba = vt ? b[std::size_t(p[0])] : std::max(b[std::size_t(p[0])], b[std::size_t(p[1])]);
    const Real bb = vt ? std::max({b[std::size_t(p[1])], b[std::size_t(p[2])], b[std::size_t(p[3])]})
                       : std::max(b[std::size_t(p[2])], b[std::size_t(p[3])]);
    if (pair_distance(q.c.kind, start[std::size_t(p[0])], start[std::size_t(p[1])], start[std::size_t(p[2])],
                      start[std::size_t(p[3])]) - (ba + bb) > q.c.distance + s.thickness)
      return;
    list.push_back({i, j});
  });
  // Room for half as many again: a detection a little larger than the last allocates nothing.
  if (list.capacity() < list.size() + list.size() / 2) list.reserve(2 * list.size());
  scratch.detected = true;
}

// Whether every surface particle's path x_n -> y of this substep stays within its bound of P.
bool within_bound(const ContactSurface& s, const std::vector<Vec3>& start, const std::vector<Vec3>& predicted,
                  const BodyContactScratch& scratch) {
  if (!scratch.detected || scratch.anchor.size() != start.size()) return false;
  for (Index i : s.vertices) {
    const std::size_t u = std::size_t(i);
    const Real b2 = scratch.bound[u] * scratch.bound[u];
    if ((start[u] - scratch.anchor[u]).squaredNorm() > b2 || (predicted[u] - scratch.anchor[u]).squaredNorm() > b2)
      return false;
  }
  return true;
}

}  // namespace

void collide_bodies(const Model& model, const std::vector<Vec3>& start, const std::vector<Vec3>& predicted,
                    BodyContactScratch& scratch, std::vector<SurfaceContact>& contacts, int substeps_left, Real h,
                    bool detect_now) {
  contacts.clear();
  scratch.gap_at_prediction.clear();
  const ContactSurface& s = model.contact;
  if (!s.enabled() || s.edges.size() + s.triangles.size() == 0) return;
  if (detect_now || !within_bound(s, start, predicted, scratch)) detect(model, start, predicted, substeps_left, h, scratch);
  // The substep's own boxes over x_n and y, and its sweeps.
  auto& sweep = scratch.sweep;
  sweep.resize(predicted.size());
  for (Index i : s.vertices) sweep[std::size_t(i)] = (predicted[std::size_t(i)] - start[std::size_t(i)]).norm();
  const Real slack = s.thickness;  // beyond the contact distance: room for the solve's corrections
  fill_boxes(s, start, predicted, (s.thickness + slack) / 2, nullptr, scratch.boxes);
  const auto& boxes = scratch.boxes;
  const auto& x = predicted;
  const std::size_t nv = s.vertices.size();
  auto& gaps = scratch.gap_at_prediction;
  gaps.clear();
  for (const auto& [i, j] : scratch.candidates) {
    if (!boxes[i].overlaps(boxes[j])) continue;
    const PairInfo q = pair_of(s, i, j);
    const auto& p = q.c.particles;
    const bool vt = i < nv;
    const Real sa = vt ? sweep[std::size_t(p[0])] : std::max(sweep[std::size_t(p[0])], sweep[std::size_t(p[1])]);
    const Real sb = vt ? std::max({sweep[std::size_t(p[1])], sweep[std::size_t(p[2])], sweep[std::size_t(p[3])]})
                       : std::max(sweep[std::size_t(p[2])], sweep[std::size_t(p[3])]);
    if (pair_distance(q.c.kind, x[std::size_t(p[0])], x[std::size_t(p[1])], x[std::size_t(p[2])], x[std::size_t(p[3])]) -
            (sa + sb) > q.c.distance + slack)
      continue;  // the motion bound
    contacts.push_back(q.c);
    std::array<Vec3, 4> xy, x0;
    for (std::size_t k = 0; k < 4; ++k) {
      xy[k] = x[std::size_t(p[k])];
      x0[k] = start[std::size_t(p[k])];
    }
    std::array<Real, 4> c;
    Vec3 n;
    Real gap;
    gaps.push_back(surface_contact_gap(q.c.kind, xy, x0, c, n, gap) ? gap : Real(0));
  }
  if (contacts.capacity() < contacts.size() + contacts.size() / 2) contacts.reserve(2 * contacts.size());
  if (gaps.capacity() < contacts.capacity()) gaps.reserve(contacts.capacity());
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
