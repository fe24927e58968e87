#pragma once
// Contact between simulated bodies (scene `contact`): self-contact of each cloth, shell, rope and
// solid surface, and contact between objects.
//
// The substep's pairs (collide stage): every pair of surface primitives (vertex-triangle, edge-
// edge; a rope's vertices and segments carry its radius) whose straight path x_n -> y comes
// within D + thickness of each other somewhere (D = thickness + radii: the contact distance;
// the extra thickness is the slack for the solve's own corrections), except those that share a
// particle, lie in the rest neighbourhood (same object and rest distance within that search
// distance: such pairs touch at rest and are the elements' business; listed once per model,
// before any distance test: BodyContactScratch::rest_neighbour), or involve no free particle.
// "Comes within" is decided by comes_within (body_contact.cpp) to a thousandth of the thickness:
// a pair is kept where a point of its path lies within D + thickness (1 + 1e-3), and always
// where one lies within D + thickness. Cheap tests drop most listed pairs first, each only where
// the path provably stays farther than that (the substep's boxes over x_n and y grown by half
// of it; d(y) - (s_A + s_B) beyond it, s = the largest |y - x_n| of a primitive's particles:
// along the straight path each closest point moves at most its primitive's s; the same on the
// sweeps less the substep's mean motion u, s' = the largest |y - x_n - u|: a cloth falling as a
// whole sweeps far, its primitives hardly against each other; d(y) - rate beyond it with the
// pair's own relative rate over the substep, r_A + r_B + |c_A - c_B| of the primitives'
// velocity balls of y - x_n (defined below): two parts of a draping cloth sliding along
// together are no pair). The kept pairs are sorted by their primitives (vertex-triangle, then
// edge-edge, each by its first primitive, then its second). So the substep's list is a function
// of x_n and y alone: whichever detection, repair or extension below the pairs were filtered
// from, it is the same list, in the same order, with the same gaps (a step does not depend on
// when the last detection ran, and a checkpoint resumes bit for bit without one).
//
// The sorted grid (sorted_grid.hpp) does not run every substep. A detection at the x_n of the
// substep it runs in gives each surface particle an anchor path P_i(sigma) = x_n,i + sigma w_i,
// w_i = y_i - x_n,i its substep's displacement and sigma the substeps since (0 at that x_n, 1
// at its y, up to K = the substeps left), and a bound b_i on how far it may stray from that
// path before the next detection. It pairs the primitives' boxes over their paths (P(0) to
// P(K), less sigma v: in the frame of the common velocity v below) grown by their radius, half the search distance and the largest b of their particles,
// and keeps the pairs the exclusions above leave and that are within reach,
//   d(P(0)) - K rate - (B_A + B_B) <= D + slack,
// B the largest b of a primitive's particles and rate the pair's relative rate, r_A + r_B +
// |c_A - c_B| with c a primitive's middle of the box of its particles' w and r its largest
// |w - c| (every particle moves by at most that relative to any c' between c_A and c_B): a common
// translation changes no distance, so d(P(sigma)) = d(P(sigma) - sigma c'), and the closest-point distance moves at most
// by each primitive's largest displacement, so d(P(sigma)) >= d(P(0)) - sigma rate (two
// primitives moving alike, a sheet sliding as a whole, keep their distance; only what they
// close on each other counts). That list is `candidates`. Every substep sigma -> sigma + 1
// then checks |x_n - T_n - P(sigma)| <= b and |y - T_y - P(sigma + 1)| <= b for every surface
// particle, T a translation common to all of them (none, or their mean departure from their
// paths, whichever leaves fewer outside; at the detection's own substep T = 0, y is on the
// path), so, x - T - P linear along the substep, the whole path x_n - T -> y - T is within b
// of P(.); where that holds, a pair missing from the list stays farther than D + slack along
// the whole path (d(x) = d(x - T) >= d(P(sigma)) - (B_A + B_B) >= d(P(0)) - K rate - (B_A +
// B_B)), so every pair whose path comes that close is in the list: the substep's pairs are the
// list filtered by the tests above (slack here and below: the thickness and comes_within's
// thousandth of it). The detection's tests read each box from one cache line (ReachBox: its
// numbers in float, rounded outward, so they drop only what the double tests would) and
// measure the candidates' distances a SIMD batch at a time (distance_lanes.hpp): the list holds
// every pair of the exact rule but those within round-off of their reach, which the thousandth
// covers.
// The argument holds particle by particle, so each particle may have its own path: where the
// check fails for a few particles, a repair at substep sigma0 gives each of them a new path
// (through its x_n - T_n at sigma0 and its y - T_y at sigma0 + 1) and bound, rebuilds its
// primitives' boxes, drops their pairs from the list and lists again those within reach,
// d(P(sigma0)) - (K - sigma0) rate - (B_A + B_B) <= D + slack (the grid queried for the
// boxes not moved since it was built, the moved ones directly); where more than repair_limit
// boxes would have moved since the detection, the substep detects anew from its x_n.
// A window ends with its step (K = the substeps left at its detection). The next step's first
// substep carries the list into a new window where the bounds leave room (extend in
// body_contact.cpp: each particle's new bound is what its old one has left after its departure
// from its path and its new path's motion against the common velocity over the new step; a
// listed pair's room shrinks by the same), repairs the few particles left without room, and
// detects anew where that would move more than repair_limit boxes. A cloth falling as a whole
// keeps one list for many steps; a cloth sliding over itself detects about once a step.
// Before its boxes, each listed pair is tested on its stored room d(P(sigma0)) + sigma0 rate -
// (D + slack) and rate (slack: the thickness and comes_within's thousandth of it): its distance
// on the substep's path is at least room - (sigma + 1) rate + D + slack - (e_A + e_B), e a
// primitive's largest departure of x - T from P along the substep (at x_n or at y), so a room
// beyond the two departures rules it out (most pairs, most substeps).
// The bound covers what the straight paths leave out over the rest of the step: gravity's
// reach and a change of velocity of prediction_room of the particle's own pace relative to the
// common velocity v (the particles' mean y - x_n where that leaves less motion in all than
// none, else 0),
//   b_i = thickness / 2 + 5/4 (k |y_i - x_n,i - v| / 4 + |g| h^2 k (k - 1) / 2),   k = substeps left in the step,
// (|g| h^2 k (k - 1) / 2: how far a free fall of k substeps departs from the straight path),
// with half the thickness as room for the solve's corrections (the same "search farther than
// the contact distance, bound the motion, re-detect when the bound is spent" as Offset
// Geometric Contact, Chen et al. 2025; Macklin et al. 2014 fix a step's contact set from the
// prediction too; the paths extrapolate the substep's velocity as Jolt's predicted bounds do).
// Measured counts: docs/benchmarks.md, contact sections.
//
// Response (every PBD/XPBD iteration, src/solvers/pbd/): each candidate is an inequality
//   C(x) = n . r(x) - D >= 0,   r = sum_k c_k x_k the closest-point difference,
// grad_k C = c_k n (n and the closest-point coefficients held over one projection), projected
// hard while violated, dlambda = -C / sum_k w_k c_k^2 (Macklin et al. 2016 eq. 18 with alpha = 0;
// Macklin et al. 2019 use the same for contacts), then position-level Coulomb friction on the
// relative tangential motion over the substep (Macklin et al. 2014, eq. 24). n is the unit
// closest direction, or, where the pair crossed since x_n (a vertex over the face's interior on
// the other side of it; an edge pair with its closest difference reversed), the start's
// direction, so a crossing pushes back the way it came.
#include <taut/model.hpp>
#include <taut/scene.hpp>
#include <taut/solver.hpp>

#include "collision/distance_kernels.hpp"
#include "collision/sorted_grid.hpp"

#include <array>
#include <cstdint>
#include <vector>

namespace taut::collision {

/// The broad phase's reusable buffers and the last detection (StepData::body_contact). Every
/// buffer grows to the largest detection and is reused: no allocation once warmed up.
struct BodyContactScratch {
  std::vector<Box> boxes;   // vertices, then edges, then triangles
  std::vector<Real> sweep;  // (particles) |y - x_n|
  std::vector<Real> box_margin;  // (boxes) how far each box is grown around its primitive's own box
  std::vector<Real> box_sweep;   // (boxes) the largest sweep of each primitive's particles
  SortedGrid grid;
  // (particles) the anchor paths P(sigma) = anchor + sigma anchor_velocity, sigma the substeps
  // since the last detection: P(0) = x_n there and the velocity w its y - x_n (a repaired
  // particle: its path through its x_n - T and y - T at its repair's substep); anchor_end =
  // P(K) - K detect_velocity (the detection boxes span P(sigma) - sigma detect_velocity: in the
  // frame of the detection's common velocity, where distances are the same)
  std::vector<Vec3> anchor, anchor_velocity, anchor_end;
  Vec3 detect_velocity = Vec3::Zero();
  std::vector<Real> bound;   // (particles) b: how far each may stray from P(sigma) before a new detection
  int detect_substeps = 0;   // K: the substeps the last detection's paths cover (its substeps left)
  std::vector<Box> detect_boxes;      // the last detection's boxes (at P, grown): the grid's
  std::vector<Real> detect_margin;    // (boxes) their growth
  // (boxes) each primitive's velocity ball on the anchor paths: the middle c of the box of its
  // particles' w and the largest |w - c| (the pair's rate is r_A + r_B + |c_A - c_B|)
  std::vector<Vec3> rate_center;
  std::vector<Real> rate_radius;
  // (boxes) what a detection's or repair's pair test reads of each box, in one cache line: the
  // box of its anchor paths (less sigma v) before the growth, its growth, its velocity ball and
  // radius, all in float rounded outward (so every test in it drops only what the double test
  // would drop), its particles and its object (bit 31: every particle pinned). Filled from the
  // fields above wherever they change (body_contact.cpp: pack_reach_box).
  struct alignas(64) ReachBox {
    float lo[3], hi[3];
    float rate_center[3];
    float rate_radius;  // with the centre's rounding
    float margin;
    float radius;
    std::uint32_t object;
    Index particles[3];  // a vertex: [0]; an edge: [0, 1]; a triangle: [0, 1, 2]
  };
  static_assert(sizeof(ReachBox) == 64);
  std::vector<ReachBox> reach_boxes;
  // box pairs of the last detection, in grid order (vertex-triangle, then edge-edge), then the
  // pairs a repair put back
  std::vector<std::array<std::uint32_t, 2>> candidates;
  // A threaded detection's pairs, part by part (each thread's cells; vertex-triangle, edge-edge)
  struct Part {
    std::vector<std::array<std::uint32_t, 2>> pairs;
    std::vector<float> rooms, rates;
    std::size_t offset = 0;  // where its pairs go in the joined list
  };
  std::vector<Part> parts;
  // A threaded substep filter's pairs, part by part (the list's stretches)
  struct FilterPart {
    std::vector<KeyedIndex> keys;
    std::vector<SurfaceContact> contacts;
    std::vector<Real> gaps;
  };
  std::vector<FilterPart> filter_parts;
  // (candidates) each pair's room d(P(sigma0)) + sigma0 rate - (D + slack) on the anchor paths,
  // rounded down, and its rate (rounded up): its room at sigma >= sigma0 is at least room - sigma rate
  std::vector<float> candidate_room, candidate_rate;
  std::vector<Real> drift;      // (particles) |y - P| this substep
  std::vector<Vec3> substep_motion;       // (particles) y - x_n this substep
  std::vector<Vec3> substep_rate_center;  // (boxes) each primitive's velocity ball over this substep
  std::vector<Real> substep_rate_radius;
  // (boxes) the largest departure of its particles from their paths this substep (extend: each
  // box's budget)
  std::vector<Real> box_reach;
  // Repairs of the last detection (a few particles past their bounds; body_contact.cpp):
  // primitive[primitive_first[u] .. primitive_first[u + 1]) are the boxes holding particle u;
  // moved (boxes) bit 0: rebuilt at a new anchor since the grid was built (listed in
  // moved_list), bit 1: in the repair under way (listed in affected); outside: the particles
  // past their bounds in this substep.
  std::vector<std::uint32_t> primitive_first, primitive;
  std::vector<std::uint8_t> moved;
  std::vector<std::uint32_t> moved_list, affected, outside;
  std::size_t repairs = 0;  // repairs run so far (diagnostics, tests)
  std::size_t extensions = 0;  // lists carried into a new window without a detection (extend)
  int window_next = 0;         // the substep of the window the next call is at (sigma)
  bool grid_stale = false;     // the boxes moved since the grid was built (an extension)
  double broad_phase_ms = 0;  // wall time of the detections and repairs so far (StepReport)
  // (the substep's contacts) each pair's gap at y (surface_contact_gap with x0 = x_n): the
  // projection skips a pair while gap(y) - (m_A + m_B) > D, m = the largest |x - y| of a
  // primitive's particles (the gap moves at most that far from its value at y).
  std::vector<Real> gap_at_prediction;
  // (the substep's contacts) their sort keys (first primitive, second) and the buffers of the sort
  std::vector<KeyedIndex> contact_keys, key_buffer;
  std::vector<SurfaceContact> contact_buffer;
  std::vector<Real> gap_buffer;
  bool detected = false;     // candidates hold a detection for this model's particles
  std::size_t detections = 0;  // detections run so far (diagnostics, tests)
  // The rest neighbourhood, in the broad phase's primitive numbering (vertices, then edges, then
  // triangles): for primitive k < vertices + edges, the triangles (of a vertex) or the later
  // edges (of an edge) of its own object that share no particle with it but lie within the
  // pair's search distance at rest, ascending, in rest_neighbour[rest_neighbour_first[k] ..
  // rest_neighbour_first[k + 1]). Built for Model::revision `rest_revision` (once per model).
  std::vector<std::uint32_t> rest_neighbour_first, rest_neighbour;
  std::uint64_t rest_revision = 0;
  bool rest_built = false;
};

/// Lists the rest neighbourhood of model's contact surface into scratch (collide_bodies does it
/// at its first call for a model).
void build_rest_neighbourhood(const Model& model, BodyContactScratch& scratch);

/// Whether box pair (i, j), i < j in the broad phase's numbering, is in the rest neighbourhood.
bool rest_neighbours(const BodyContactScratch& scratch, std::uint32_t i, std::uint32_t j);

/// Fills model.contact from the scene's `contact` block and the objects' surfaces
/// (ObjectRange::triangles / polyline; the rope radius of its material, 0 when not given).
void build_contact_surface(Model& model, const SceneDesc& scene);

/// The collide stage's contact between bodies: every pair of the substep x_n = start -> y =
/// predicted (the rules above), sorted by its primitives. `substeps_left` (this one included)
/// and the substep h size the detection's motion bound; `detect` forces a detection, otherwise
/// the last one's list is reused, repaired or carried into the next step as the bounds allow
/// (the list is the same either way). A detection's pairing runs on `threads` threads (the same
/// list on any count).
void collide_bodies(const Model& model, const std::vector<Vec3>& start, const std::vector<Vec3>& predicted,
                    BodyContactScratch& scratch, std::vector<SurfaceContact>& contacts, int substeps_left = 1,
                    Real h = 0, bool detect = true, int threads = 1);

/// Whether the candidate pair (two primitives' particles) is excluded before any distance:
/// shares a particle, or belongs to an object pairing the settings leave out.
bool excluded_pair(const Model& model, SurfaceContactKind kind, const std::array<Index, 4>& p, Index object_a,
                   Index object_b);

/// Distance between the pair's primitives at positions x (vertex-triangle or segment-segment).
inline Real pair_distance(SurfaceContactKind kind, const Vec3& x0, const Vec3& x1, const Vec3& x2, const Vec3& x3) {
  return std::sqrt(kind == SurfaceContactKind::vertex_triangle ? point_triangle_distance2(x0, x1, x2, x3)
                                                               : segment_segment_distance2(x0, x1, x2, x3));
}

/// The closest-point coefficients c of a candidate at positions x (start positions x0), its
/// push direction n and its gap along n as the projection below defines them (the distance, or,
/// where the pair crossed since x_n, the negative depth back the way it came). False where
/// there is no direction (the primitives touch, not crossed).
inline bool surface_contact_gap(SurfaceContactKind kind, const std::array<Vec3, 4>& x, const std::array<Vec3, 4>& x0,
                                std::array<Real, 4>& c, Vec3& n, Real& gap) {
  bool interior;
  if (kind == SurfaceContactKind::vertex_triangle) {
    const Vec3 b = closest_point_triangle_weights(x[0], x[1], x[2], x[3]);
    c = vertex_triangle_coefficients(b);
    interior = b[0] > 0 && b[1] > 0 && b[2] > 0;
  } else {
    const auto [s, t] = closest_segment_parameters(x[0], x[1], x[2], x[3]);
    c = edge_edge_coefficients(s, t);
    interior = s > 0 && s < 1 && t > 0 && t < 1;
  }
  Vec3 r = Vec3::Zero(), r0 = Vec3::Zero();
  for (int k = 0; k < 4; ++k) {
    r += c[std::size_t(k)] * x[std::size_t(k)];
    r0 += c[std::size_t(k)] * x0[std::size_t(k)];
  }
  // The side the pair started on: for a vertex over a face, the face normal oriented towards
  // the vertex at x_n; for an edge pair, the start's closest difference.
  Vec3 side = r0;
  if (kind == SurfaceContactKind::vertex_triangle) {
    const Vec3 n0 = (x0[2] - x0[1]).cross(x0[3] - x0[1]);
    const Vec3 nt = (x[2] - x[1]).cross(x[3] - x[1]);
    side = nt.dot(n0) >= 0 ? nt : Vec3(-nt);  // the current face normal, the start's way up
    if (n0.dot(r0) < 0) side = -side;
  }
  const Real d = r.norm();
  if (interior && side.squaredNorm() > 0 && r.dot(side) <= 0) {
    n = side.normalized();  // crossed since x_n (or touching): back the way it came
    gap = r.dot(n);
  } else if (d > 0) {
    n = r / d;
    gap = d;
  } else {
    return false;
  }
  return true;
}

/// Projects one candidate (its four particles' positions x, start positions x0 and inverse
/// masses w) as described above, with friction coefficient mu. Writes the corrections into dx
/// and adds them to x; returns false (dx zero) when the pair is separated.
inline bool project_surface_contact(SurfaceContactKind kind, Real distance, Real mu, std::array<Vec3, 4>& x,
                                    const std::array<Vec3, 4>& x0, const std::array<Real, 4>& w,
                                    std::array<Vec3, 4>& dx) {
  std::array<Real, 4> c;
  Vec3 n;
  Real gap;
  if (!surface_contact_gap(kind, x, x0, c, n, gap)) {
    dx = {Vec3::Zero(), Vec3::Zero(), Vec3::Zero(), Vec3::Zero()};
    return false;
  }
  const Real C = gap - distance;
  Real W = 0;
  for (int k = 0; k < 4; ++k) W += w[std::size_t(k)] * c[std::size_t(k)] * c[std::size_t(k)];
  if (C >= 0 || W <= 0) {
    dx = {Vec3::Zero(), Vec3::Zero(), Vec3::Zero(), Vec3::Zero()};
    return false;
  }
  const Real dlambda = -C / W;
  for (int k = 0; k < 4; ++k) dx[std::size_t(k)] = (w[std::size_t(k)] * c[std::size_t(k)] * dlambda) * n;
  // Friction: the relative motion of the two closest points over the substep, after the normal
  // correction; its tangential part is removed up to mu times the penetration (Macklin et al.
  // 2014, eq. 24, static and kinetic alike), spread with the same weights w_k c_k / W.
  if (mu > 0) {
    Vec3 u = Vec3::Zero();
    for (int k = 0; k < 4; ++k)
      u += c[std::size_t(k)] * (x[std::size_t(k)] + dx[std::size_t(k)] - x0[std::size_t(k)]);
    const Vec3 t = u - u.dot(n) * n;
    const Real tl = t.norm();
    if (tl > 0) {
      const Vec3 f = t * std::min(mu * -C / tl, Real(1));
      for (int k = 0; k < 4; ++k) dx[std::size_t(k)] -= (w[std::size_t(k)] * c[std::size_t(k)] / W) * f;
    }
  }
  for (int k = 0; k < 4; ++k) x[std::size_t(k)] += dx[std::size_t(k)];
  return true;
}

/// Pairs of the simulated bodies' surface triangles (every object's ObjectRange::triangles,
/// each object against itself and the others) that share no particle and cross (an edge of one
/// strictly through the other, distance_kernels.hpp); `taut run --check-intersections`.
std::size_t count_crossing_triangles(const Model& model, const std::vector<Vec3>& x, BodyContactScratch& scratch);

}  // namespace taut::collision
