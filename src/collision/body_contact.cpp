#include "collision/body_contact.hpp"

#include "collision/distance_lanes.hpp"

#include <algorithm>
#include <bit>
#include <chrono>
#include <cmath>
#include <limits>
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

// The nearest float at or below v (at or above v): for the rooms (rates, boxes) kept in float,
// which must bound the double values they stand for. Where float(v) rounded the wrong way, one
// step on its bits (-1 for a positive float, +1 for a negative one or -0: toward -infinity),
// without a branch (half the values round each way). Infinities and NaN pass through.
float float_below(Real v) {
  const float f = float(v);
  const auto bits = std::bit_cast<std::uint32_t>(f);
  const std::uint32_t down = (bits >> 31) ? 1u : ~0u;
  return std::bit_cast<float>(bits + (Real(f) > v ? down : 0u));
}
float float_above(Real v) { return -float_below(-v); }

bool shares_particle(SurfaceContactKind kind, const std::array<Index, 4>& p) {
  if (kind == SurfaceContactKind::vertex_triangle) return p[0] == p[1] || p[0] == p[2] || p[0] == p[3];
  return p[0] == p[2] || p[0] == p[3] || p[1] == p[2] || p[1] == p[3];
}

// Box k (vertices, then edges, then triangles) over its particles' positions a and b, grown by
// its radius plus `half` plus the largest grow_i of its particles (none: no per-particle term);
// margin is that growth. With carry, carried is the largest carry_i of its particles.
void primitive_box(const ContactSurface& s, std::size_t k, const std::vector<Vec3>& a, const std::vector<Vec3>& b,
                   Real half, const std::vector<Real>* grow, const std::vector<Real>* carry, Box& box, Real& margin,
                   Real* carried) {
  const std::size_t nv = s.vertices.size(), ne = s.edges.size();
  const Index* p;
  int count;
  Real g = half;
  if (k < nv) {
    p = &s.vertices[k], count = 1, g += s.vertex_radius[k];
  } else if (k < nv + ne) {
    p = s.edges[k - nv].data(), count = 2, g += s.edge_radius[k - nv];
  } else {
    p = s.triangles[k - nv - ne].data(), count = 3;
  }
  Box x{a[std::size_t(p[0])].cwiseMin(b[std::size_t(p[0])]), a[std::size_t(p[0])].cwiseMax(b[std::size_t(p[0])])};
  Real most = grow ? (*grow)[std::size_t(p[0])] : Real(0);
  Real carried_most = carry ? (*carry)[std::size_t(p[0])] : Real(0);
  for (int q = 1; q < count; ++q) {
    const std::size_t i = std::size_t(p[q]);
    x.lo = x.lo.cwiseMin(a[i]).cwiseMin(b[i]);
    x.hi = x.hi.cwiseMax(a[i]).cwiseMax(b[i]);
    if (grow) most = std::max(most, (*grow)[i]);
    if (carry) carried_most = std::max(carried_most, (*carry)[i]);
  }
  x.lo.array() -= g + most;
  x.hi.array() += g + most;
  box = x;
  margin = g + most;
  if (carry) *carried = carried_most;
}

// The largest value of box k's particles.
Real primitive_most(const ContactSurface& s, std::size_t k, const std::vector<Real>& value) {
  const std::size_t nv = s.vertices.size(), ne = s.edges.size();
  if (k < nv) return value[std::size_t(s.vertices[k])];
  if (k < nv + ne) {
    const auto& e = s.edges[k - nv];
    return std::max(value[std::size_t(e[0])], value[std::size_t(e[1])]);
  }
  const auto& t = s.triangles[k - nv - ne];
  return std::max({value[std::size_t(t[0])], value[std::size_t(t[1])], value[std::size_t(t[2])]});
}

// Box k's radius (a rope's vertex or segment; 0 for a triangle).
Real primitive_radius(const ContactSurface& s, std::size_t k) {
  const std::size_t nv = s.vertices.size(), ne = s.edges.size();
  return k < nv ? s.vertex_radius[k] : k < nv + ne ? s.edge_radius[k - nv] : Real(0);
}

// Below this many boxes, a loop over them stays on one thread (its start costs more).
constexpr std::size_t parallel_boxes = 8192;

// Every primitive's box (primitive_box) into boxes, margin and (with carry) carried. Returns the
// sum of the edges' and triangles' largest box extents (the grid's cell size).
Real fill_boxes(const ContactSurface& s, const std::vector<Vec3>& a, const std::vector<Vec3>& b, Real half,
                const std::vector<Real>* grow, std::vector<Box>& boxes, std::vector<Real>& margin,
                const std::vector<Real>* carry = nullptr, std::vector<Real>* carried = nullptr, int threads = 1) {
  const std::size_t nv = s.vertices.size(), n = nv + s.edges.size() + s.triangles.size();
  boxes.resize(n);
  margin.resize(n);
  if (carry) carried->resize(n);
  // Box by box (on threads, each its own), then their extent in one order: the same bits.
#pragma omp parallel for num_threads(threads) schedule(static) if (threads > 1 && n >= parallel_boxes)
  for (std::size_t k = 0; k < n; ++k)
    primitive_box(s, k, a, b, half, grow, carry, boxes[k], margin[k], carry ? &(*carried)[k] : nullptr);
  Real extent = 0;
  for (std::size_t k = nv; k < n; ++k) extent += (boxes[k].hi - boxes[k].lo).maxCoeff();
  return extent;
}

// The most boxes a repair of the last detection may have moved since it (beyond them a full
// detection runs): a repair costs a grid query per moved box and a pass over the moved ones.
std::size_t repair_limit(const ContactSurface& s) {
  return std::max<std::size_t>(256, (s.vertices.size() + s.edges.size() + s.triangles.size()) / 16);
}

// The slack of the list and of the substep's prefilters beyond the contact distance D: the
// thickness (room for the solve's corrections) and a thousandth of it, so that a pair kept by
// comes_within (somewhere on its path within D + thickness + that thousandth) is always listed.
Real list_slack(const ContactSurface& s) { return s.thickness * (1 + Real(1e-3)); }

// Whether the pair's straight path x(tau) = x0 + tau (x1 - x0), tau in [0, 1], comes within
// `inner` of each other, decided to `outer` > inner: true only where a point of the path lies
// within outer (so a pair it keeps is always in the list), and true wherever one lies within
// inner. d(tau) moves by at most `lipschitz` (the pair's relative rate over the path) per unit
// of tau, so an interval [a, b] whose ends lie at d_a, d_b holds no point nearer than
// (d_a + d_b - L (b - a)) / 2: intervals are split at their middle, the lowest bound first,
// until a point within outer is found or every bound exceeds inner (at the latest at widths of
// 2 (outer - inner) / L: a few splits), at most 64 distances (then false). A pure function of
// x0 and x1, so the substep's pairs do not depend on which list they were filtered from.
bool comes_within(SurfaceContactKind kind, const std::array<Index, 4>& p, const std::vector<Vec3>& x0,
                  const std::vector<Vec3>& x1, Real inner, Real outer, Real lipschitz, Real d1) {
  std::array<Vec3, 4> a, w;
  for (std::size_t k = 0; k < 4; ++k) {
    a[k] = x0[std::size_t(p[k])];
    w[k] = x1[std::size_t(p[k])] - a[k];
  }
  auto at = [&](Real t) {
    return pair_distance(kind, a[0] + t * w[0], a[1] + t * w[1], a[2] + t * w[2], a[3] + t * w[3]);
  };
  const Real d0 = pair_distance(kind, a[0], a[1], a[2], a[3]);
  if (d0 <= outer || d1 <= outer) return true;
  struct Span {
    Real a, da, b, db, bound;
  };
  std::array<Span, 64> open;
  std::size_t n = 0;
  auto push = [&](Real ta, Real da, Real tb, Real db) {
    const Real bound = (da + db - lipschitz * (tb - ta)) / 2;
    if (bound <= inner && n < open.size()) open[n++] = {ta, da, tb, db, bound};
  };
  push(0, d0, 1, d1);
  for (int evaluations = 0; n > 0 && evaluations < 64; ++evaluations) {
    std::size_t best = 0;
    for (std::size_t k = 1; k < n; ++k)
      if (open[k].bound < open[best].bound) best = k;
    const Span span = open[best];
    open[best] = open[--n];
    const Real m = (span.a + span.b) / 2, dm = at(m);
    if (dm <= outer) return true;
    push(span.a, span.da, m, dm);
    push(m, dm, span.b, span.db);
  }
  return false;
}

// Whether boxes a and b (grown by margins summing to `grown` around the primitives' tight
// boxes) hold primitives farther apart than `reach`: the distance between the tight boxes, the
// norm of their separations along the axes, max(0, grown - (a.hi - b.lo), grown - (b.hi - a.lo)),
// is a lower bound on the primitives' distance. A cheap test before the closest points; the
// margin 1e-9 reach covers the round-off of taking the tight boxes back out of the grown ones.
bool boxes_beyond(const Box& a, const Box& b, Real grown, Real reach) {
  Real g2 = 0;
  for (int k = 0; k < 3; ++k) {
    const Real sep = std::max({Real(0), grown - (a.hi[k] - b.lo[k]), grown - (b.hi[k] - a.lo[k])});
    g2 += sep * sep;
  }
  const Real r = reach * (1 + Real(1e-9));
  return g2 > r * r;
}

// Cells as large as the mean edge/triangle box: each such box covers at most 2 cells an axis
// on average, and a cell holds a few primitives of a surface in its rest state.
Real cell_size(const ContactSurface& s, Real extent) {
  return std::max(extent / Real(s.edges.size() + s.triangles.size()), Real(1e-9));
}

// Vertex-triangle pairs first, then edge-edge pairs, each in the grid's order (exact: see
// SortedGrid::for_each_pair_between).
template <bool exact = true, class F>
void for_each_box_pair(const ContactSurface& s, const SortedGrid& grid, const F& f) {
  const auto e0 = std::uint32_t(s.vertices.size()), t0 = std::uint32_t(e0 + s.edges.size()),
             end = std::uint32_t(t0 + s.triangles.size());
  grid.for_each_pair_between<exact>(0, e0, t0, end, f);
  grid.for_each_pair_between<exact>(e0, t0, e0, t0, f);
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
  // The boxes (primitives) holding each particle, for a repair of a detection.
  const std::size_t nv = s.vertices.size(), ne = s.edges.size(), nt = s.triangles.size();
  scratch.primitive_first.assign(model.particle_count() + 1, 0);
  auto each_particle = [&](auto&& f) {
    for (std::size_t k = 0; k < nv; ++k) f(s.vertices[k], k);
    for (std::size_t k = 0; k < ne; ++k)
      for (Index i : s.edges[k]) f(i, nv + k);
    for (std::size_t k = 0; k < nt; ++k)
      for (Index i : s.triangles[k]) f(i, nv + ne + k);
  };
  each_particle([&](Index i, std::size_t) { ++scratch.primitive_first[std::size_t(i) + 1]; });
  for (std::size_t i = 0; i < model.particle_count(); ++i) scratch.primitive_first[i + 1] += scratch.primitive_first[i];
  scratch.primitive.resize(scratch.primitive_first.back());
  {
    std::vector<std::uint32_t> next(scratch.primitive_first.begin(), scratch.primitive_first.end() - 1);
    each_particle([&](Index i, std::size_t k) { scratch.primitive[next[std::size_t(i)]++] = std::uint32_t(k); });
  }
  if (s.edges.empty() && s.triangles.empty()) return;
  const auto& rest = model.rest_position;
  std::vector<Box> boxes;
  std::vector<Real> margin;
  const Real extent = fill_boxes(s, rest, rest, s.thickness, nullptr, boxes, margin);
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

// The motion bound of particle u for a detection (or repair) at a substep with k substeps left
// (this one included): how far u may stray from its anchor's path P + sigma w (w its substep's
// own displacement, body_contact.hpp) over the rest of the step: gravity's reach (what the
// straight path leaves out of a free fall: the substeps' semi-implicit Euler falls
// x_sigma = x_n + sigma h v_n + g h^2 sigma (sigma + 1) / 2, the path through x_n and
// y = x_n + h v_n + g h^2 is x_n + sigma (h v_n + g h^2), so the fall departs from it by
// |g| h^2 sigma (sigma - 1) / 2, at most |g| h^2 k (k - 1) / 2 at sigma = k), and prediction_room of the rest of the step at the
// substep's pace relative to the common velocity v (the forces' changes of velocity), with the
// 5/4 and thickness / 2 of room as before. Only the room for a changed velocity is per
// particle: where the path's prediction fails for a few particles a repair re-anchors them.
constexpr Real prediction_room = Real(0.25);
Real motion_bound(const Model& model, const std::vector<Vec3>& start, const std::vector<Vec3>& predicted,
                  std::size_t u, Real k, Real h, const Vec3& v) {
  const Real reach = model.gravity.norm() * h * h * k * (k - 1) / 2;
  return model.contact.thickness / 2 +
         Real(1.25) * (prediction_room * k * (predicted[u] - start[u] - v).norm() + reach);
}

// The common velocity a detection takes out of the motion bound (the translation T moves by it
// in the detection's substep): the surface particles' mean y - x_n where that leaves less
// motion in all (sum of |y - x_n - v|) than none, else zero (a cloth pinned at one side).
Vec3 common_velocity(const ContactSurface& s, const std::vector<Vec3>& start, const std::vector<Vec3>& predicted) {
  if (s.vertices.empty()) return Vec3::Zero();
  Vec3 mean = Vec3::Zero();
  for (Index i : s.vertices) mean += predicted[std::size_t(i)] - start[std::size_t(i)];
  mean /= Real(s.vertices.size());
  Real with = 0, without = 0;
  for (Index i : s.vertices) {
    const Vec3 v = predicted[std::size_t(i)] - start[std::size_t(i)];
    with += (v - mean).norm();
    without += v.norm();
  }
  return with < without ? mean : Vec3::Zero();
}

// Box k's velocity ball on its anchor paths: c the middle of the box of its particles' w, r the
// largest |w - c| (one root a primitive, once per detection or repair). The pair's relative
// rate is then r_A + r_B + |c_A - c_B|: with any common c' on the segment c_A c_B every particle
// of A moves relative to c' by at most r_A + |c_A - c'| (of B: r_B + |c_B - c'|), and
// d(P + sigma w) = d(P + sigma (w - c')) (a common translation changes no distance) while the
// closest-point distance moves at most by each primitive's largest displacement, so
// |d(P(sigma)) - d(P(sigma0))| <= |sigma - sigma0| rate.
void primitive_rate(const ContactSurface& s, std::size_t k, const std::vector<Vec3>& w, Vec3& center, Real& radius) {
  const std::size_t nv = s.vertices.size(), ne = s.edges.size();
  if (k < nv) {
    center = w[std::size_t(s.vertices[k])];
    radius = 0;
    return;
  }
  const Index* p = k < nv + ne ? s.edges[k - nv].data() : s.triangles[k - nv - ne].data();
  const int count = k < nv + ne ? 2 : 3;
  Vec3 lo = w[std::size_t(p[0])], hi = lo;
  for (int q = 1; q < count; ++q) {
    lo = lo.cwiseMin(w[std::size_t(p[q])]);
    hi = hi.cwiseMax(w[std::size_t(p[q])]);
  }
  center = (lo + hi) / 2;
  Real r2 = 0;
  for (int q = 0; q < count; ++q) r2 = std::max(r2, (w[std::size_t(p[q])] - center).squaredNorm());
  radius = std::sqrt(r2);
}

constexpr std::uint32_t pinned_bit = std::uint32_t(1) << 31;

// Box k's ReachBox from detect_boxes, detect_margin, rate_center and rate_radius (and the
// surface): the box shrunk by its margin back to its anchor paths' own box, rounded outward, the
// margin and the radius rounded up, the velocity ball's centre rounded to nearest and its
// radius grown by that rounding and rounded up (so r_A + r_B + |c_A - c_B| in float bounds the
// double rate from above, by the triangle inequality).
void pack_reach_box(const Model& model, std::size_t k, BodyContactScratch& scratch) {
  const ContactSurface& s = model.contact;
  BodyContactScratch::ReachBox& r = scratch.reach_boxes[k];
  const Box& b = scratch.detect_boxes[k];
  const Real m = scratch.detect_margin[k];
  const Vec3& c = scratch.rate_center[k];
  Real moved = 0;
  for (int a = 0; a < 3; ++a) {
    r.lo[a] = float_below(b.lo[a] + m);
    r.hi[a] = float_above(b.hi[a] - m);
    r.rate_center[a] = float(c[a]);
    moved += (Real(r.rate_center[a]) - c[a]) * (Real(r.rate_center[a]) - c[a]);
  }
  r.rate_radius = float_above((scratch.rate_radius[k] + std::sqrt(moved)) * (1 + Real(1e-12)));
  r.margin = float_above(m);
  r.radius = float_above(primitive_radius(s, k));
  const std::size_t nv = s.vertices.size(), ne = s.edges.size();
  const Index* p;
  int count;
  Index object;
  if (k < nv) p = &s.vertices[k], count = 1, object = s.vertex_object[k];
  else if (k < nv + ne) p = s.edges[k - nv].data(), count = 2, object = s.edge_object[k - nv];
  else p = s.triangles[k - nv - ne].data(), count = 3, object = s.triangle_object[k - nv - ne];
  bool pinned = true;
  for (int q = 0; q < 3; ++q) {
    r.particles[q] = q < count ? p[q] : Index(-1);
    if (q < count) pinned = pinned && model.inverse_mass[std::size_t(p[q])] == 0;
  }
  r.object = std::uint32_t(object) | (pinned ? pinned_bit : 0);
}

// The pair of detection boxes i < j as the test below measures it: its particles at P(sigma0), its
// kind, contact distance D (the radii rounded up), and the parts of its rate r_A + r_B +
// |c_A - c_B| (radii, |c_A - c_B|^2) and of its reach (its growth, margin_A + margin_B).
struct ReachCandidate {
  std::array<Vec3, 4> x;
  SurfaceContactKind kind;
  Real distance, rate_radii, center_gap2, grown;
};

// Within reach: whether the pair of detection boxes i < j may come within its search distance
// at substeps sigma0 .. detect_substeps of the detection while every particle stays within its
// bound b of its anchor path P(sigma) = P + sigma w: not excluded, not rest neighbours, and
//   d(P(sigma0)) - (K - sigma0) rate - (B_A + B_B) <= D + slack   (K = detect_substeps)
// (otherwise d(x) >= d(P(sigma)) - (B_A + B_B) >= d(P(sigma0)) - (sigma - sigma0) rate - (B_A +
// B_B) > D + slack all along). room (rounded down) is d(P(sigma0)) + sigma0 rate - (D + slack),
// rate (rounded up) the pair's: d(P(sigma)) - (D + slack) >= room - sigma rate for sigma >= sigma0.
// In two parts: reach_candidate, every test before the distance d(P(sigma0)) (on the pair's
// ReachBoxes, the double tests rounded outward), and reach_listed, the test on that distance
// and the rate (a batch of candidates takes their square roots together, DistanceBatch).
bool reach_candidate(const Model& model, const BodyContactScratch& scratch, std::uint32_t i, std::uint32_t j,
                     Real sigma0, ReachCandidate& out) {
  const ContactSurface& s = model.contact;
  const BodyContactScratch::ReachBox& A = scratch.reach_boxes[i];
  const BodyContactScratch::ReachBox& B = scratch.reach_boxes[j];
  // Excluded (excluded_pair): an object pairing the settings leave out, every particle pinned.
  const bool same = ((A.object ^ B.object) & ~pinned_bit) == 0;
  if (same ? !s.self : !s.objects) return false;
  if (A.object & B.object & pinned_bit) return false;
  // The boxes of the anchor paths (less sigma v, a common translation) farther apart than
  // margin_A + margin_B = D + slack + B_A + B_B: so are the paths, all along.
  out.grown = Real(A.margin) + Real(B.margin);
  {
    Real g2 = 0;
    for (int k = 0; k < 3; ++k) {
      const Real sep = std::max({Real(0), Real(B.lo[k]) - Real(A.hi[k]), Real(A.lo[k]) - Real(B.hi[k])});
      g2 += sep * sep;
    }
    if (g2 > out.grown * out.grown * (1 + Real(1e-9))) return false;
  }
  const bool vt = i < s.vertices.size();
  const std::array<Index, 4> p =
      vt ? std::array<Index, 4>{A.particles[0], B.particles[0], B.particles[1], B.particles[2]}
         : std::array<Index, 4>{A.particles[0], A.particles[1], B.particles[0], B.particles[1]};
  out.kind = vt ? SurfaceContactKind::vertex_triangle : SurfaceContactKind::edge_edge;
  if (shares_particle(out.kind, p)) return false;
  if (same && rest_neighbours(scratch, i, j)) return false;
  const auto& P = scratch.anchor;
  const auto& w = scratch.anchor_velocity;
  Real c2 = 0;
  for (int k = 0; k < 3; ++k) {
    const Real dc = Real(A.rate_center[k]) - Real(B.rate_center[k]);
    c2 += dc * dc;
  }
  out.rate_radii = Real(A.rate_radius) + Real(B.rate_radius);
  out.center_gap2 = c2;
  for (std::size_t k = 0; k < 4; ++k)
    out.x[k] = sigma0 == 0 ? P[std::size_t(p[k])] : Vec3(P[std::size_t(p[k])] + sigma0 * w[std::size_t(p[k])]);
  out.distance = s.thickness + Real(A.radius) + Real(B.radius);  // the radii rounded up: a room rounded down
  return true;
}

// The rest of the test, given the distance d0 = d(P(sigma0)) and the rate (from either
// distance kernel: the 1e-12 of reach covers their round-off, far inside the thousandth of the
// thickness that list_slack leaves beyond the search distance). The reach: K - sigma0 times the
// rate, and the growth (D + slack + B_A + B_B, each margin thickness + its radius + its largest
// b) with room for the round-off of summing it in another order.
bool reach_listed(const ContactSurface& s, const BodyContactScratch& scratch, Real distance, Real grown, Real pair_rate,
                  Real d0, Real sigma0, float& room, float& rate) {
  const Real reach = (Real(scratch.detect_substeps) - sigma0) * pair_rate + grown * (1 + Real(1e-12));
  if (!(d0 <= reach * (1 + Real(1e-12)))) return false;
  room = float_below(d0 + sigma0 * pair_rate - (distance + list_slack(s)));
  rate = float_above(pair_rate);
  return true;
}

// Up to `capacity` pairs of one kind (their four particles' positions, lane-major: x[3 q + k][l]
// is coordinate k of particle q of pair l) and their distances, measured a lane batch at a time
// (distance_lanes.hpp). The lanes past a batch's count hold earlier pairs or zeros: finite, unread.
template <int capacity>
struct LanePairs {
  using Lanes = elements::RealLanes;
  static_assert(capacity % int(Lanes::size()) == 0);
  alignas(64) Real x[12][capacity] = {};
  alignas(64) Real distance[capacity];

  void set(int l, const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
    const Vec3* v[4] = {&a, &b, &c, &d};
    for (int q = 0; q < 4; ++q)
      for (int k = 0; k < 3; ++k) x[3 * q + k][l] = (*v[q])[k];
  }
  /// distance[l] for l < count: vertex-triangle (particle 0 against 1-3) or edge-edge pairs.
  void measure(bool vertex_triangle, int count) {
    constexpr int W = int(Lanes::size());
    constexpr auto aligned = elements::element_aligned;
    for (int l = 0; l < count; l += W) {
      elements::V3T<Lanes> v[4];
      for (int q = 0; q < 4; ++q)
        v[q] = {Lanes(&x[3 * q][l], aligned), Lanes(&x[3 * q + 1][l], aligned), Lanes(&x[3 * q + 2][l], aligned)};
      using std::sqrt;
      sqrt(vertex_triangle ? point_triangle_distance2_lane(v[0], v[1], v[2], v[3])
                           : segment_segment_distance2_lane(v[0], v[1], v[2], v[3]))
          .copy_to(&distance[l], aligned);
    }
  }
};

// Candidates of one kind gathered from a detection's pair loop (sigma0 = 0) or a repair's
// (sigma0 its substep) and measured a lane batch at a time (distance_lanes.hpp), then listed in
// the order they came: the pairs within reach. On the stack, nothing allocated.
class DistanceBatch {
 public:
  explicit DistanceBatch(Real sigma0) : sigma0_(sigma0) {}

  static constexpr int capacity = 128;
  using Lanes = elements::RealLanes;

  /// Adds candidate (i, j); list(i, j, room, rate) is called for it if it is listed, at a flush
  /// (when the batch is full, its kind changes, or at flush()).
  template <class List>
  void add(const ContactSurface& s, const BodyContactScratch& scratch, std::uint32_t i, std::uint32_t j,
           const ReachCandidate& c, const List& list) {
    if (count_ == capacity || (count_ > 0 && c.kind != kind_)) flush(s, scratch, list);
    kind_ = c.kind;
    positions_.set(count_, c.x[0], c.x[1], c.x[2], c.x[3]);
    pairs_[count_] = {i, j};
    contact_distance_[count_] = c.distance;
    grown_[count_] = c.grown;
    rate_radii_[count_] = c.rate_radii;
    center_gap2_[count_++] = c.center_gap2;
  }

  template <class List>
  void flush(const ContactSurface& s, const BodyContactScratch& scratch, const List& list) {
    if (count_ == 0) return;
    positions_.measure(kind_ == SurfaceContactKind::vertex_triangle, count_);
    constexpr int W = int(Lanes::size());
    constexpr auto aligned = elements::element_aligned;
    for (int l = 0; l < count_; l += W) {
      using std::sqrt;
      (Lanes(&rate_radii_[l], aligned) + sqrt(Lanes(&center_gap2_[l], aligned))).copy_to(&rate_[l], aligned);
    }
    for (int l = 0; l < count_; ++l) {
      float room, rate;
      if (reach_listed(s, scratch, contact_distance_[l], grown_[l], rate_[l], positions_.distance[l], sigma0_, room,
                       rate))
        list(pairs_[l][0], pairs_[l][1], room, rate);
    }
    count_ = 0;
  }

 private:
  Real sigma0_;
  int count_ = 0;
  SurfaceContactKind kind_ = SurfaceContactKind::vertex_triangle;
  LanePairs<capacity> positions_;  // at P(sigma0), and d(P(sigma0))
  alignas(64) Real rate_radii_[capacity] = {};
  alignas(64) Real center_gap2_[capacity] = {};
  alignas(64) Real rate_[capacity];  // r_A + r_B + |c_A - c_B|, from the lanes
  std::array<std::uint32_t, 2> pairs_[capacity];
  Real contact_distance_[capacity], grown_[capacity];
};

// A detection at P = start with w = y - x_n (its anchor paths P + sigma w, sigma = 0 at this
// substep's x_n, detect_substeps = the substeps left), the bound b, the boxes over the paths
// less sigma v (v the common velocity: every box in that frame, moving with the cloth as a
// whole, so a falling cloth's boxes do not stretch along its fall; a common translation
// changes no distance) grown by b, the grid, the candidate list. Returns the substep's translation T at y: none (y
// is on the paths).
Vec3 detect(const Model& model, const std::vector<Vec3>& start, const std::vector<Vec3>& predicted, int substeps_left,
            Real h, BodyContactScratch& scratch, int threads) {
  const ContactSurface& s = model.contact;
  if (!scratch.rest_built || scratch.rest_revision != model.revision) build_rest_neighbourhood(model, scratch);
  ++scratch.detections;
  scratch.anchor.resize(start.size());
  scratch.anchor_velocity.resize(start.size());
  scratch.anchor_end.resize(start.size());
  scratch.bound.resize(start.size());
  scratch.detect_substeps = std::max(substeps_left, 1);
  const Real k = Real(scratch.detect_substeps);
  const Vec3 v = common_velocity(s, start, predicted);
  scratch.detect_velocity = v;
  for (Index i : s.vertices) {
    const std::size_t u = std::size_t(i);
    scratch.anchor[u] = start[u];
    scratch.anchor_velocity[u] = predicted[u] - start[u];
    scratch.anchor_end[u] = start[u] + k * (scratch.anchor_velocity[u] - v);
    scratch.bound[u] = motion_bound(model, start, predicted, u, k, h, v);
  }
  const Real half = (s.thickness + list_slack(s)) / 2;  // (D + slack) / 2 without the radii
  const Real extent = fill_boxes(s, scratch.anchor, scratch.anchor_end, half, &scratch.bound, scratch.detect_boxes,
                                 scratch.detect_margin, nullptr, nullptr, threads);
  scratch.rate_center.resize(scratch.detect_boxes.size());
  scratch.rate_radius.resize(scratch.detect_boxes.size());
  scratch.reach_boxes.resize(scratch.detect_boxes.size());
  const std::size_t box_count = scratch.detect_boxes.size();
#pragma omp parallel for num_threads(threads) schedule(static) if (threads > 1 && box_count >= parallel_boxes)
  for (std::size_t b = 0; b < box_count; ++b) {
    primitive_rate(s, b, scratch.anchor_velocity, scratch.rate_center[b], scratch.rate_radius[b]);
    pack_reach_box(model, b, scratch);
  }
  scratch.grid.build(scratch.detect_boxes, cell_size(s, extent), threads);
  scratch.grid_stale = false;
  scratch.moved.assign(scratch.detect_boxes.size(), 0);
  scratch.moved_list.clear();
  auto& list = scratch.candidates;
  auto& rooms = scratch.candidate_room;
  auto& rates = scratch.candidate_rate;
  list.clear();
  rooms.clear();
  rates.clear();
  const auto e0 = std::uint32_t(s.vertices.size()), t0 = std::uint32_t(e0 + s.edges.size()),
             end = std::uint32_t(t0 + s.triangles.size());
  const int parts = std::max(1, threads);
  // The grid's pairs of float boxes (reach_candidate's box test implies the double overlap),
  // measured in batches (DistanceBatch): the pairs within reach at sigma0 = 0.
  if (parts == 1) {
    DistanceBatch batch(0);
    auto keep = [&](std::uint32_t i, std::uint32_t j, float room, float rate) {
      list.push_back({i, j});
      rooms.push_back(room);
      rates.push_back(rate);
    };
    for_each_box_pair<false>(s, scratch.grid, [&](std::uint32_t i, std::uint32_t j) {
      ReachCandidate c;
      if (reach_candidate(model, scratch, i, j, 0, c)) batch.add(s, scratch, i, j, c, keep);
    });
    batch.flush(s, scratch, keep);
  } else {
    // The grid's entries in parts at cell starts, each part's vertex-triangle and edge-edge
    // pairs into its own lists, joined kind by kind in the parts' order: the same list on any
    // thread count. Eight parts a thread, taken as threads come free: the pairs crowd where
    // the cloth lies on itself.
    const int pieces = 8 * parts;
    auto& part = scratch.parts;
    part.resize(std::size_t(2 * pieces));
    const std::size_t n = scratch.grid.entry_count();
#pragma omp parallel for num_threads(parts) schedule(dynamic, 1)
    for (int t = 0; t < pieces; ++t) {
      const std::size_t first = scratch.grid.cell_start(n * std::size_t(t) / std::size_t(pieces)),
                        last = scratch.grid.cell_start(n * std::size_t(t + 1) / std::size_t(pieces));
      for (int kind = 0; kind < 2; ++kind) {
        BodyContactScratch::Part& out = part[std::size_t(2 * t + kind)];
        out.pairs.clear();
        out.rooms.clear();
        out.rates.clear();
        DistanceBatch batch(0);
        auto list_pair = [&](std::uint32_t i, std::uint32_t j, float room, float rate) {
          out.pairs.push_back({i, j});
          out.rooms.push_back(room);
          out.rates.push_back(rate);
        };
        auto keep = [&](std::uint32_t i, std::uint32_t j) {
          ReachCandidate c;
          if (reach_candidate(model, scratch, i, j, 0, c)) batch.add(s, scratch, i, j, c, list_pair);
        };
        if (kind == 0) scratch.grid.for_each_pair_between<false>(0, e0, t0, end, keep, first, last);
        else scratch.grid.for_each_pair_between<false>(e0, t0, e0, t0, keep, first, last);
        batch.flush(s, scratch, list_pair);
      }
    }
    std::size_t total = 0;
    for (auto& p : part) {
      total += p.pairs.size();
      if (p.pairs.capacity() < p.pairs.size() + p.pairs.size() / 2) {  // headroom, as for the list below
        p.pairs.reserve(2 * p.pairs.size());
        p.rooms.reserve(2 * p.pairs.size());
        p.rates.reserve(2 * p.pairs.size());
      }
    }
    if (list.capacity() < total) {
      list.reserve(total + total / 2);
      rooms.reserve(total + total / 2);
      rates.reserve(total + total / 2);
    }
    // Kind by kind in the parts' order, each part copied to its place on the threads.
    std::size_t at = 0;
    for (int kind = 0; kind < 2; ++kind)
      for (int t = 0; t < pieces; ++t) {
        BodyContactScratch::Part& p = part[std::size_t(2 * t + kind)];
        p.offset = at;
        at += p.pairs.size();
      }
    list.resize(total);
    rooms.resize(total);
    rates.resize(total);
#pragma omp parallel for num_threads(parts) schedule(dynamic, 1)
    for (int q = 0; q < 2 * pieces; ++q) {
      const BodyContactScratch::Part& p = part[std::size_t(q)];
      std::copy(p.pairs.begin(), p.pairs.end(), list.begin() + std::ptrdiff_t(p.offset));
      std::copy(p.rooms.begin(), p.rooms.end(), rooms.begin() + std::ptrdiff_t(p.offset));
      std::copy(p.rates.begin(), p.rates.end(), rates.begin() + std::ptrdiff_t(p.offset));
    }
  }
  // Room for half as many again: a detection a little larger than the last allocates nothing.
  if (list.capacity() < list.size() + list.size() / 2) list.reserve(2 * list.size());
  if (rooms.capacity() < list.capacity()) rooms.reserve(list.capacity());
  if (rates.capacity() < list.capacity()) rates.reserve(list.capacity());
  if (scratch.moved_list.capacity() < repair_limit(s)) scratch.moved_list.reserve(repair_limit(s));
  if (scratch.affected.capacity() < repair_limit(s)) scratch.affected.reserve(repair_limit(s));
  if (scratch.outside.capacity() < s.vertices.size()) scratch.outside.reserve(s.vertices.size());
  scratch.detected = true;
  return Vec3::Zero();
}

// The surface particles whose path x_n -> y of this substep (sigma .. sigma + 1 on the anchor
// paths), less a translation T common to all (t_start at x_n, t_predicted at y, straight
// between), leaves their bound of the anchor path P(sigma) -> P(sigma + 1), into
// scratch.outside (ascending): x - T - P(.) is linear along the substep, so its norm stays
// within b where it is at both ends. T is the one of two that leaves fewer outside: none, or
// the particles' mean departure from their anchor paths (a cloth falling as a whole gathers
// gravity's reach in common). Distances between primitives do not change under a common
// translation, so the argument holds for the positions less T as for the positions.
void outside_bound(const ContactSurface& s, const std::vector<Vec3>& start, const std::vector<Vec3>& predicted,
                   Real sigma, BodyContactScratch& scratch, Vec3& t_start, Vec3& t_predicted) {
  const auto& P = scratch.anchor;
  const auto& w = scratch.anchor_velocity;
  auto path = [&](std::size_t u, Real at) { return Vec3(P[u] + at * w[u]); };
  Vec3 ms = Vec3::Zero(), mp = Vec3::Zero();
  for (Index i : s.vertices) {
    ms += start[std::size_t(i)] - path(std::size_t(i), sigma);
    mp += predicted[std::size_t(i)] - path(std::size_t(i), sigma + 1);
  }
  ms /= Real(std::max<std::size_t>(s.vertices.size(), 1));
  mp /= Real(std::max<std::size_t>(s.vertices.size(), 1));
  auto out = [&](std::size_t u, const Vec3& ts, const Vec3& tp) {
    const Real b2 = scratch.bound[u] * scratch.bound[u];
    return (start[u] - ts - path(u, sigma)).squaredNorm() > b2 ||
           (predicted[u] - tp - path(u, sigma + 1)).squaredNorm() > b2;
  };
  std::size_t fixed = 0, moving = 0;
  for (Index i : s.vertices) {
    fixed += out(std::size_t(i), Vec3::Zero(), Vec3::Zero());
    moving += out(std::size_t(i), ms, mp);
  }
  t_start = moving < fixed ? ms : Vec3::Zero();
  t_predicted = moving < fixed ? mp : Vec3::Zero();
  scratch.outside.clear();
  if (std::min(fixed, moving) == 0) return;
  for (Index i : s.vertices)
    if (out(std::size_t(i), t_start, t_predicted)) scratch.outside.push_back(std::uint32_t(i));
}

// Repairs the last detection where a few particles left their bounds: each gets a new anchor
// (its x_n) and bound, the boxes of its primitives are rebuilt there, their pairs leave the list
// and those within reach (reach_candidate with the new anchors) join it again, from the grid (the
// boxes not moved since it was built) and from the boxes moved since. The argument above holds
// particle by particle (each within its own bound of its own anchor: the closest-point distance
// moves at most by each primitive's largest displacement), so nothing is missed. False (nothing
// changed) where the boxes to move would exceed repair_limit: a full detection is then cheaper.
// The new anchors are x_n less the substep's translation (t_start at x_n, t_predicted at y).
bool repair(const Model& model, const std::vector<Vec3>& start, const std::vector<Vec3>& predicted, int substeps_left,
            Real h, const Vec3& t_start, const Vec3& t_predicted, BodyContactScratch& scratch, int threads) {
  const Real sigma = Real(scratch.detect_substeps - std::max(substeps_left, 1));  // this substep on the anchor paths
  const ContactSurface& s = model.contact;
  if (scratch.grid_stale) {
    // Every box moved in the last extension: the grid over them all as they are now.
    Real extent = 0;
    for (std::size_t b = s.vertices.size(); b < scratch.detect_boxes.size(); ++b)
      extent += (scratch.detect_boxes[b].hi - scratch.detect_boxes[b].lo).maxCoeff();
    scratch.grid.build(scratch.detect_boxes, cell_size(s, extent), threads);
    for (std::uint32_t b : scratch.moved_list) scratch.moved[b] = 0;
    scratch.moved_list.clear();
    scratch.grid_stale = false;
  }
  auto& affected = scratch.affected;
  affected.clear();
  std::size_t fresh = 0;  // affected boxes not moved before
  for (std::uint32_t u : scratch.outside)
    for (std::uint32_t q = scratch.primitive_first[u]; q < scratch.primitive_first[u + 1]; ++q) {
      const std::uint32_t k = scratch.primitive[q];
      if (scratch.moved[k] & 2) continue;  // already listed
      scratch.moved[k] |= 2;
      fresh += !(scratch.moved[k] & 1);
      if (affected.size() < repair_limit(s)) affected.push_back(k);
    }
  const bool fits = affected.size() < repair_limit(s) && scratch.moved_list.size() + fresh <= repair_limit(s);
  if (!fits) {
    for (std::uint32_t k : affected) scratch.moved[k] &= 1;
    for (std::uint32_t u : scratch.outside)  // flags set beyond the list's end
      for (std::uint32_t q = scratch.primitive_first[u]; q < scratch.primitive_first[u + 1]; ++q)
        scratch.moved[scratch.primitive[q]] &= 1;
    return false;
  }
  ++scratch.repairs;
  std::sort(affected.begin(), affected.end());
  const Real k = Real(std::max(substeps_left, 1));
  // The new path passes x_n - T at sigma and y - T at sigma + 1 (P is where it would have been
  // at the detection's sigma = 0; the boxes cover it from there, a superset of sigma onwards).
  const Real K = Real(scratch.detect_substeps);
  for (std::uint32_t u : scratch.outside) {
    const Vec3 w = (predicted[u] - t_predicted) - (start[u] - t_start);
    scratch.anchor_velocity[u] = w;
    scratch.anchor[u] = start[u] - t_start - sigma * w;
    scratch.anchor_end[u] = scratch.anchor[u] + K * (w - scratch.detect_velocity);
    scratch.bound[u] = motion_bound(model, start, predicted, u, k, h, t_predicted - t_start);
  }
  const Real half = (s.thickness + list_slack(s)) / 2;
  for (std::uint32_t b : affected) {
    primitive_box(s, b, scratch.anchor, scratch.anchor_end, half, &scratch.bound, nullptr, scratch.detect_boxes[b],
                  scratch.detect_margin[b], nullptr);
    primitive_rate(s, b, scratch.anchor_velocity, scratch.rate_center[b], scratch.rate_radius[b]);
    pack_reach_box(model, b, scratch);
  }
  // The affected boxes' pairs leave the list (the others keep their order) ...
  auto& list = scratch.candidates;
  auto& rooms = scratch.candidate_room;
  auto& rates = scratch.candidate_rate;
  std::size_t kept = 0;
  for (std::size_t q = 0; q < list.size(); ++q)
    if (!(scratch.moved[list[q][0]] & 2) && !(scratch.moved[list[q][1]] & 2)) {
      list[kept] = list[q];
      rates[kept] = rates[q];
      rooms[kept++] = rooms[q];
    }
  list.resize(kept);
  rooms.resize(kept);
  rates.resize(kept);
  // ... and come back where within reach: against the grid's boxes not moved since it was built,
  // the boxes moved before, and the affected ones after them (each pair once).
  const auto e0 = std::uint32_t(s.vertices.size()), t0 = std::uint32_t(e0 + s.edges.size()),
             end = std::uint32_t(t0 + s.triangles.size());
  auto partners = [&](std::uint32_t a, std::uint32_t& lo, std::uint32_t& hi) {
    if (a < e0) lo = t0, hi = end;         // a vertex: the triangles
    else if (a < t0) lo = e0, hi = t0;     // an edge: the edges
    else lo = 0, hi = e0;                  // a triangle: the vertices
  };
  // The pairs of affected[k0, k1) onto list(i, j, room, rate), in the affected boxes' order.
  auto relist = [&](std::size_t k0, std::size_t k1, const auto& list_pair) {
    DistanceBatch batch(sigma);
    auto consider = [&](std::uint32_t a, std::uint32_t b) {
      const std::uint32_t i = std::min(a, b), j = std::max(a, b);
      ReachCandidate c;
      if (scratch.detect_boxes[i].overlaps(scratch.detect_boxes[j]) && reach_candidate(model, scratch, i, j, sigma, c))
        batch.add(s, scratch, i, j, c, list_pair);
    };
    for (std::size_t m = k0; m < k1; ++m) {
      const std::uint32_t a = affected[m];
      std::uint32_t lo, hi;
      partners(a, lo, hi);
      scratch.grid.for_each_overlapping(scratch.detect_boxes[a], [&](std::uint32_t b) {
        if (b >= lo && b < hi && b != a && !scratch.moved[b]) consider(a, b);
      });
      for (std::uint32_t b : scratch.moved_list)
        if (b >= lo && b < hi && !(scratch.moved[b] & 2)) consider(a, b);
      for (std::uint32_t b : affected)
        if (b > a && b >= lo && b < hi) consider(a, b);
    }
    batch.flush(s, scratch, list_pair);
  };
  // On several threads beyond a few boxes (a grid query each, ~5 us): the boxes in parts, each
  // part's pairs apart, joined in the boxes' order (a batch lists its pairs in the order they
  // came): the list one thread makes.
  const int parts = affected.size() >= 64 ? std::max(1, threads) : 1;
  if (parts == 1) {
    relist(0, affected.size(), [&](std::uint32_t i, std::uint32_t j, float room, float rate) {
      list.push_back({i, j});
      rooms.push_back(room);
      rates.push_back(rate);
    });
  } else {
    auto& part = scratch.parts;
    if (part.size() < std::size_t(parts)) part.resize(std::size_t(parts));
    const std::size_t n = affected.size();
#pragma omp parallel for num_threads(parts) schedule(static, 1)
    for (int t = 0; t < parts; ++t) {
      BodyContactScratch::Part& out = part[std::size_t(t)];
      out.pairs.clear();
      out.rooms.clear();
      out.rates.clear();
      relist(n * std::size_t(t) / std::size_t(parts), n * std::size_t(t + 1) / std::size_t(parts),
             [&](std::uint32_t i, std::uint32_t j, float room, float rate) {
               out.pairs.push_back({i, j});
               out.rooms.push_back(room);
               out.rates.push_back(rate);
             });
    }
    for (int t = 0; t < parts; ++t) {
      BodyContactScratch::Part& p = part[std::size_t(t)];
      if (p.pairs.capacity() < p.pairs.size() + p.pairs.size() / 2) {  // headroom, as the detection's
        p.pairs.reserve(2 * p.pairs.size());
        p.rooms.reserve(2 * p.pairs.size());
        p.rates.reserve(2 * p.pairs.size());
      }
      list.insert(list.end(), p.pairs.begin(), p.pairs.end());
      rooms.insert(rooms.end(), p.rooms.begin(), p.rooms.end());
      rates.insert(rates.end(), p.rates.begin(), p.rates.end());
    }
  }
  for (std::uint32_t b : affected) {
    if (!(scratch.moved[b] & 1)) scratch.moved_list.push_back(b);
    scratch.moved[b] = 1;
  }
  return true;
}

// Carries the list into a new window (the step after the one the last detection or extension
// covered) without a detection. Every pair not listed satisfies d(P(K)) > D + slack + B_A + B_B
// at the old window's end (the detection's and the repairs' rules), B a box's largest bound.
// Each surface particle, at x_n less a common translation T (none, or the mean departure from
// P(K), whichever departs less in all), is delta from P(K), so d(x_n - T) > D + slack +
// (B_A - delta_A) + (B_B - delta_B) (delta_A the largest of A's particles). The new paths
// P'(sigma) = x_n - T + sigma v move every particle with the new common velocity v, which
// changes no distance: every pair not listed stays beyond D + slack + B'_A + B'_B on them with
// each box's budget B' = B - delta, and each particle's new bound is the least budget of its
// boxes. A listed pair's room shrinks likewise, room' = room - K rate - delta_A - delta_B
// (rounded down), and its rate on the new paths is 0. A particle whose bound its own pace
// against v, |y - x_n - v|, would use up within the new window, or whose bound is below half
// a fresh one (motion_bound), is repaired at once (its own path and a fresh bound; their pairs
// again from the grid, rebuilt then: every box moved); false where that exceeds the repair
// limit (then a detection runs). Returns T in t.
bool extend(const Model& model, const std::vector<Vec3>& start, const std::vector<Vec3>& predicted, int substeps_left,
            Real h, BodyContactScratch& scratch, Vec3& t, int threads) {
  const ContactSurface& s = model.contact;
  const Real K = Real(scratch.detect_substeps);
  auto& P = scratch.anchor;
  auto& w = scratch.anchor_velocity;
  auto& delta = scratch.drift;  // (particles) |x_n - T - P(K)|
  delta.resize(start.size());
  Vec3 mean = Vec3::Zero();
  for (Index i : s.vertices) mean += start[std::size_t(i)] - (P[std::size_t(i)] + K * w[std::size_t(i)]);
  mean /= Real(std::max<std::size_t>(s.vertices.size(), 1));
  Real with = 0, without = 0;
  for (Index i : s.vertices) {
    const Vec3 e = start[std::size_t(i)] - (P[std::size_t(i)] + K * w[std::size_t(i)]);
    with += (e - mean).norm();
    without += e.norm();
  }
  t = with < without ? mean : Vec3::Zero();
  for (Index i : s.vertices) {
    const std::size_t u = std::size_t(i);
    delta[u] = (start[u] - t - (P[u] + K * w[u])).norm();
  }
  // Each box's budget (into box_reach) and largest delta (into box_sweep, the substep's own
  // later).
  const Real half = (s.thickness + list_slack(s)) / 2;
  const std::size_t boxes = scratch.detect_boxes.size();
  auto& budget = scratch.box_reach;
  budget.resize(boxes);
  auto& box_delta = scratch.box_sweep;
  box_delta.resize(boxes);
#pragma omp parallel for num_threads(threads) schedule(static) if (threads > 1 && boxes >= parallel_boxes)
  for (std::size_t b = 0; b < boxes; ++b) {
    box_delta[b] = primitive_most(s, b, delta);
    budget[b] = scratch.detect_margin[b] - half - primitive_radius(s, b) - box_delta[b];
  }
  const Vec3 v = common_velocity(s, start, predicted);
  const Real k = Real(std::max(substeps_left, 1));
  auto& bound = scratch.bound;
  std::size_t outside_boxes = 0;
  scratch.outside.clear();
  for (Index i : s.vertices) {
    const std::size_t u = std::size_t(i);
    Real least = std::numeric_limits<Real>::infinity();
    for (std::uint32_t q = scratch.primitive_first[u]; q < scratch.primitive_first[u + 1]; ++q)
      least = std::min(least, budget[scratch.primitive[q]]);
    const Real fresh = motion_bound(model, start, predicted, u, k, h, v);
    if (least < fresh / 2 || k * (predicted[u] - start[u] - v).norm() > least) {
      scratch.outside.push_back(std::uint32_t(u));
      outside_boxes += scratch.primitive_first[u + 1] - scratch.primitive_first[u];
    }
    bound[u] = least;  // the outside ones: a fresh bound in the repair
  }
  if (outside_boxes >= repair_limit(s)) return false;
  auto& list = scratch.candidates;
  auto& rooms = scratch.candidate_room;
  auto& rates = scratch.candidate_rate;
  const std::size_t listed = list.size();
#pragma omp parallel for num_threads(threads) schedule(static) if (threads > 1 && listed >= 8 * parallel_boxes)
  for (std::size_t l = 0; l < listed; ++l) {
    rooms[l] = float_below(Real(rooms[l]) - K * Real(rates[l]) - box_delta[list[l][0]] - box_delta[list[l][1]]);
    rates[l] = 0;
  }
  // The new paths (P' + sigma v, so the boxes over them less sigma v are their points grown),
  // boxes and velocity balls (all the same: rates 0).
  scratch.detect_substeps = int(k);
  scratch.detect_velocity = v;
  for (Index i : s.vertices) {
    const std::size_t u = std::size_t(i);
    P[u] = start[u] - t;
    w[u] = v;
    scratch.anchor_end[u] = P[u];
  }
#pragma omp parallel for num_threads(threads) schedule(static) if (threads > 1 && boxes >= parallel_boxes)
  for (std::size_t b = 0; b < boxes; ++b) {
    primitive_box(s, b, P, scratch.anchor_end, half, &bound, nullptr, scratch.detect_boxes[b], scratch.detect_margin[b],
                  nullptr);
    scratch.rate_center[b] = v;
    scratch.rate_radius[b] = 0;
    pack_reach_box(model, b, scratch);
  }
  scratch.grid_stale = true;
  ++scratch.extensions;
  if (scratch.outside.empty()) return true;
  return repair(model, start, predicted, substeps_left, h, t, t, scratch, threads);
}

}  // namespace

void collide_bodies(const Model& model, const std::vector<Vec3>& start, const std::vector<Vec3>& predicted,
                    BodyContactScratch& scratch, std::vector<SurfaceContact>& contacts, int substeps_left, Real h,
                    bool detect_now, int threads) {
  contacts.clear();
  scratch.gap_at_prediction.clear();
  const ContactSurface& s = model.contact;
  if (!s.enabled() || s.edges.size() + s.triangles.size() == 0) return;
  const auto broad_start = std::chrono::steady_clock::now();
  // The substep's common translation T (outside_bound): the positions less T stay within the
  // bounds of their anchors.
  Vec3 t_start = Vec3::Zero(), t_predicted = Vec3::Zero();
  // The anchor paths reach the window's last substep (the step's last): the next call carries the
  // list into a new window where it can (extend), else detects anew; so does a call that is not
  // the window's next substep.
  const int left = std::max(substeps_left, 1);
  if (detect_now || !scratch.detected || scratch.anchor.size() != start.size() ||
      scratch.rest_revision != model.revision) {
    t_predicted = detect(model, start, predicted, substeps_left, h, scratch, threads);
  } else if (scratch.window_next >= scratch.detect_substeps) {
    Vec3 t;
    if (extend(model, start, predicted, substeps_left, h, scratch, t, threads)) {
      t_start = t_predicted = t;
    } else {
      t_predicted = detect(model, start, predicted, substeps_left, h, scratch, threads);
    }
  } else if (scratch.window_next + left != scratch.detect_substeps) {
    t_predicted = detect(model, start, predicted, substeps_left, h, scratch, threads);
  } else {
    outside_bound(s, start, predicted, Real(scratch.detect_substeps - std::max(substeps_left, 1)), scratch, t_start,
                  t_predicted);
    if (!scratch.outside.empty() && !repair(model, start, predicted, substeps_left, h, t_start, t_predicted, scratch, threads)) {
      t_start = Vec3::Zero();
      t_predicted = detect(model, start, predicted, substeps_left, h, scratch, threads);
    }
  }
  scratch.window_next = scratch.detect_substeps - left + 1;
  scratch.broad_phase_ms +=
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - broad_start).count();
  // The substep's own boxes over x_n and y, and its sweeps.
  auto& sweep = scratch.sweep;
  sweep.resize(predicted.size());
  for (Index i : s.vertices) sweep[std::size_t(i)] = (predicted[std::size_t(i)] - start[std::size_t(i)]).norm();
  const Real slack = list_slack(s);  // beyond the contact distance: room for the solve's corrections
  fill_boxes(s, start, predicted, (s.thickness + slack) / 2 * (1 + Real(1e-9)), nullptr, scratch.boxes, scratch.box_margin, &sweep,
             &scratch.box_sweep, threads);
  // Each box's reach: the largest departure e = x - T - P of its particles from their anchor
  // paths along the substep (sigma .. sigma_end = sigma + 1 on them; e is linear along the
  // substep, so at most the larger of its ends, |x_n - T_n - P(sigma)| and |y - T_y -
  // P(sigma_end)|). A listed pair's distance on the substep's path (that of x - T) is at least
  // d(P(sigma + tau)) - (e_A + e_B) >= D + slack + room - sigma_end rate - (e_A + e_B)
  // (reach_candidate), so one whose room at sigma_end exceeds the two reaches stays beyond D +
  // slack: skipped on three numbers, before its boxes (most listed pairs in most substeps:
  // the detection's bound covers the rest of the step; a sheet falling or sliding as a whole
  // departs from its paths by little however fast it moves).
  const Real sigma_end = Real(scratch.detect_substeps - std::max(substeps_left, 1) + 1);
  auto& drift = scratch.drift;
  drift.resize(predicted.size());
  for (Index i : s.vertices) {
    const std::size_t u = std::size_t(i);
    const Vec3& P = scratch.anchor[u];
    const Vec3& w = scratch.anchor_velocity[u];
    drift[u] = std::max((start[u] - t_start - (P + (sigma_end - 1) * w)).norm(),
                        (predicted[u] - t_predicted - (P + sigma_end * w)).norm());
  }
  auto& reach = scratch.box_reach;
  reach.resize(scratch.boxes.size());
  const std::size_t box_total = reach.size();
#pragma omp parallel for num_threads(threads) schedule(static) if (threads > 1 && box_total >= parallel_boxes)
  for (std::size_t k = 0; k < box_total; ++k) reach[k] = primitive_most(s, k, drift);
  // The surface particles' mean y - x_n, u, for the relative motion bound below (where some
  // particle sweeps more than |u|: otherwise it cannot tighten the bound).
  Vec3 mean_motion = Vec3::Zero();
  Real most_sweep = 0;
  for (Index i : s.vertices) {
    mean_motion += predicted[std::size_t(i)] - start[std::size_t(i)];
    most_sweep = std::max(most_sweep, sweep[std::size_t(i)]);
  }
  mean_motion /= Real(std::max<std::size_t>(s.vertices.size(), 1));
  const bool relative = mean_motion.squaredNorm() > 0 && most_sweep > 0;
  // Each box's velocity ball over this substep (primitive_rate of w = y - x_n), for the pair's
  // own relative motion bound below.
  {
    auto& w = scratch.substep_motion;
    w.resize(predicted.size());
    for (Index i : s.vertices) w[std::size_t(i)] = predicted[std::size_t(i)] - start[std::size_t(i)];
    scratch.substep_rate_center.resize(scratch.boxes.size());
    scratch.substep_rate_radius.resize(scratch.boxes.size());
#pragma omp parallel for num_threads(threads) schedule(static) if (threads > 1 && box_total >= parallel_boxes)
    for (std::size_t b = 0; b < box_total; ++b)
      primitive_rate(s, b, w, scratch.substep_rate_center[b], scratch.substep_rate_radius[b]);
  }
  const auto& boxes = scratch.boxes;
  const auto& x = predicted;
  auto& gaps = scratch.gap_at_prediction;
  gaps.clear();
  const auto& list = scratch.candidates;
  const float* room = scratch.candidate_room.data();
  const float* rate = scratch.candidate_rate.data();
  // Each prefilter below drops a pair only where its path provably stays beyond D + slack, with
  // a relative room of 1e-9 for the round-off (comes_within's distances are computed again), so
  // that the kept pairs are those comes_within keeps, whichever list they were filtered from.
  constexpr Real round_off = Real(1e-9);
  auto& keys = scratch.contact_keys;
  keys.clear();
  const std::size_t box_count = boxes.size();
  int bits = 1;
  while ((std::size_t(1) << bits) < box_count) ++bits;
  auto filter = [&](std::size_t l0, std::size_t l1, std::vector<KeyedIndex>& keys_out,
                    std::vector<SurfaceContact>& contacts_out, std::vector<Real>& gaps_out) {
    // The room test first, over stretches of the list: the stretch's pairs it leaves into `need`
    // (most pairs pass it, in most substeps: a well predicted branch), then the rest.
    constexpr std::size_t stretch = 256;
    std::uint16_t need[stretch];
    alignas(64) std::uint8_t beyond_room[stretch];
    LanePairs<int(stretch)> lanes[2];  // vertex-triangle, edge-edge
    std::uint16_t lane_pair[2][stretch];
    for (std::size_t l0s = l0; l0s < l1; l0s += stretch) {
      const std::size_t l1s = std::min(l1, l0s + stretch);
      // The test over the stretch into flags (a loop the compiler vectorises, the reaches
      // gathered), then the flags into `need` without a branch: an unpredictable one (a tenth
      // of the pairs, where the cloth lies on itself) costs more than the store.
      const std::size_t count = l1s - l0s;
      const Real tolerance = round_off * slack;
      for (std::size_t m = 0; m < count; ++m) {
        const std::size_t l = l0s + m;
        beyond_room[m] = Real(room[l]) - sigma_end * Real(rate[l]) >
                         (reach[list[l][0]] + reach[list[l][1]]) * (1 + round_off) + tolerance;
      }
      std::size_t needed = 0;
      for (std::size_t m = 0; m < count; ++m) {
        need[needed] = std::uint16_t(m);
        needed += !beyond_room[m];
      }
      // The boxes' tests next; the distances d(y) of the pairs they leave a lane batch at a time
      // (vertex-triangle and edge-edge apart; the order does not matter, the pairs are sorted).
      int measured[2] = {0, 0};
      for (std::size_t m = 0; m < needed; ++m) {
        const std::size_t l = l0s + need[m];
        const std::uint32_t i = list[l][0], j = list[l][1];
        if (!boxes[i].overlaps(boxes[j])) continue;
        // The motion bound, d(y) - (s_A + s_B) > D + slack, on the boxes first (margins: D + slack).
        const Real sa = scratch.box_sweep[i], sb = scratch.box_sweep[j];
        const Real grown = scratch.box_margin[i] + scratch.box_margin[j];
        if (boxes_beyond(boxes[i], boxes[j], grown, (grown + sa + sb) * (1 + round_off))) continue;
        const PairInfo q = pair_of(s, i, j);
        const auto& p = q.c.particles;
        const int kind = q.c.kind == SurfaceContactKind::vertex_triangle ? 0 : 1;
        lanes[kind].set(measured[kind], x[std::size_t(p[0])], x[std::size_t(p[1])], x[std::size_t(p[2])],
                        x[std::size_t(p[3])]);
        lane_pair[kind][measured[kind]++] = std::uint16_t(l - l0s);
      }
      for (int kind = 0; kind < 2; ++kind) lanes[kind].measure(kind == 0, measured[kind]);
      for (int kind = 0; kind < 2; ++kind)
        for (int m = 0; m < measured[kind]; ++m) {
          const std::size_t l = l0s + lane_pair[kind][m];
          const std::uint32_t i = list[l][0], j = list[l][1];
          const Real sa = scratch.box_sweep[i], sb = scratch.box_sweep[j];
          const PairInfo q = pair_of(s, i, j);
          const auto& p = q.c.particles;
          const Real d = lanes[kind].distance[m];
          const Real within = q.c.distance + slack, beyond = within * (1 + round_off);
          // Within at y: kept, whatever the bounds below say of the path (they only drop pairs
          // whose whole path stays beyond; where the cloth lies on itself, most pairs are these).
          const bool near_at_y = d <= within;
          if (!near_at_y && d - (sa + sb) > beyond) continue;  // the motion bound
          Real lipschitz = sa + sb;  // how far d moves along the path at most
          // The same bound on the sweeps less the substep's mean motion u (d moves with the particles'
          // motion relative to any common translation): a cloth falling as a whole sweeps far, but
          // its primitives hardly move against each other.
          if (relative && !near_at_y) {
            const std::size_t split = q.c.kind == SurfaceContactKind::vertex_triangle ? 1 : 2;
            Real ra = 0, rb = 0;
            for (std::size_t k = 0; k < 4; ++k) {
              const std::size_t u = std::size_t(p[k]);
              (k < split ? ra : rb) = std::max(k < split ? ra : rb, (predicted[u] - start[u] - mean_motion).norm());
            }
            if (d - (ra + rb) > beyond) continue;
            lipschitz = std::min(lipschitz, ra + rb);
          }
          // And on the pair's own relative rate over the substep, r_A + r_B + |c_A - c_B| (primitive_rate:
          // d moves by at most that along the straight paths x_n -> y), so d(x) >= d(y) - rate all
          // along: two primitives sliding together (a cloth draping as a whole, each part at its own
          // pace) are not pairs, however fast either moves against the mean.
          if (!near_at_y) {
            const Real pair_rate = scratch.substep_rate_radius[i] + scratch.substep_rate_radius[j] +
                              (scratch.substep_rate_center[i] - scratch.substep_rate_center[j]).norm();
            if (d - pair_rate > beyond) continue;
            lipschitz = std::min(lipschitz, pair_rate);
          }
          // Kept where the path comes within D + slack (D + thickness decides; the 1e-3 thickness more
          // of list_slack is comes_within's tolerance): a pure function of x_n and y.
          if (d > within && !comes_within(q.c.kind, p, start, predicted, q.c.distance + s.thickness, within,
                                          lipschitz * (1 + round_off), d))
            continue;
          keys_out.push_back({(std::uint64_t(i) << bits) | j, std::uint32_t(contacts_out.size())});
          contacts_out.push_back(q.c);
          std::array<Vec3, 4> xy, x0;
          for (std::size_t k = 0; k < 4; ++k) {
            xy[k] = x[std::size_t(p[k])];
            x0[k] = start[std::size_t(p[k])];
          }
          std::array<Real, 4> c;
          Vec3 n;
          Real gap;
          gaps_out.push_back(surface_contact_gap(q.c.kind, xy, x0, c, n, gap) ? gap : Real(0));
        }
    }
  };
  // On several threads for a long list: the list in parts, each part's pairs apart, joined in
  // the list's order (sorted below in any case: the same pairs on any thread count). Eight parts
  // a thread, taken as threads come free: the pairs that need more than the room test lie
  // together (where the cloth lies on itself), so halves of the list cost unequally.
  const int parts = list.size() >= 20000 ? 8 * std::max(1, threads) : 1;
  if (parts == 1 || threads <= 1) {
    filter(0, list.size(), keys, contacts, gaps);
  } else {
    auto& part = scratch.filter_parts;
    part.resize(std::size_t(parts));
#pragma omp parallel for num_threads(threads) schedule(dynamic, 1)
    for (int t = 0; t < parts; ++t) {
      BodyContactScratch::FilterPart& out = part[std::size_t(t)];
      out.keys.clear();
      out.contacts.clear();
      out.gaps.clear();
      filter(list.size() * std::size_t(t) / std::size_t(parts), list.size() * std::size_t(t + 1) / std::size_t(parts),
             out.keys, out.contacts, out.gaps);
    }
    for (auto& p : part) {
      if (p.keys.capacity() < p.keys.size() + p.keys.size() / 2) {  // headroom, as for the contacts below
        p.keys.reserve(2 * p.keys.size());
        p.contacts.reserve(2 * p.keys.size());
        p.gaps.reserve(2 * p.keys.size());
      }
      const auto offset = std::uint32_t(contacts.size());
      for (const KeyedIndex& k : p.keys) keys.push_back({k.key, k.index + offset});
      contacts.insert(contacts.end(), p.contacts.begin(), p.contacts.end());
      gaps.insert(gaps.end(), p.gaps.begin(), p.gaps.end());
    }
  }
  // In the order of the pairs' primitives (vertex-triangle, then edge-edge, each by its first
  // primitive, then its second): the substep's list is then a function of x_n and y alone, not
  // of the detection or the repairs it came from (so a detection may serve several steps and a
  // checkpoint still resumes bit for bit).
  if (!std::is_sorted(keys.begin(), keys.end(), [](const KeyedIndex& a, const KeyedIndex& b) { return a.key < b.key; })) {
    radix_sort(keys, scratch.key_buffer, 2 * bits);
    auto& sorted = scratch.contact_buffer;
    auto& sorted_gaps = scratch.gap_buffer;
    sorted.resize(contacts.size());
    sorted_gaps.resize(gaps.size());
    for (std::size_t k = 0; k < keys.size(); ++k) {
      sorted[k] = contacts[keys[k].index];
      sorted_gaps[k] = gaps[keys[k].index];
    }
    std::copy(sorted.begin(), sorted.end(), contacts.begin());
    std::copy(sorted_gaps.begin(), sorted_gaps.end(), gaps.begin());
  }
  if (contacts.capacity() < contacts.size() + contacts.size() / 2) contacts.reserve(2 * contacts.size());
  if (gaps.capacity() < contacts.capacity()) gaps.reserve(contacts.capacity());
  if (keys.capacity() < contacts.capacity()) keys.reserve(contacts.capacity());
  if (scratch.key_buffer.capacity() < contacts.capacity()) scratch.key_buffer.reserve(contacts.capacity());
  if (scratch.contact_buffer.capacity() < contacts.capacity()) scratch.contact_buffer.reserve(contacts.capacity());
  if (scratch.gap_buffer.capacity() < contacts.capacity()) scratch.gap_buffer.reserve(contacts.capacity());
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
