#pragma once
// Triangle-mesh colliders: closest point on a triangle (Ericson 2005, "Real-Time Collision
// Detection", sec. 5.1.5), an axis-aligned bounding-volume hierarchy over the triangles, and the
// inside test by the angle-weighted pseudonormal of the closest feature (Baerentzen & Aanaes
// 2005, "Signed distance computation using the angle weighted pseudonormal", theorem 1): for a
// closed, consistently oriented surface, x is outside exactly when (x - c) . n_feature >= 0,
// c the closest point and n_feature the pseudonormal of the vertex, edge or face it lies on.
// Everything is double precision.
#include <taut/model.hpp>
#include <taut/types.hpp>

#include <array>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

namespace taut {

struct ColliderMesh {
  std::vector<Vec3> vertices;                    // in the collider's defined pose
  std::vector<std::array<Index, 3>> triangles;   // outward (counter-clockwise) when closed
  std::vector<Vec3> face_normal;                 // (triangles) unit
  std::vector<Vec3> vertex_normal;               // (vertices) angle-weighted pseudonormal, unit
  std::vector<std::array<Vec3, 3>> edge_normal;  // (triangles) edges 01, 12, 20: sum of the faces' normals
  // Unique edges: edge_index[t][e] for each triangle's edge, and each edge's triangles
  // edge_faces[edge_face_begin[k], edge_face_begin[k + 1]) (to recompute the edge pseudonormals).
  std::vector<std::array<Index, 3>> edge_index;
  std::vector<Index> edge_face_begin, edge_faces;
  bool closed = false;  // every edge in exactly two triangles, traversed in opposite directions
  // The hierarchy, depth first: an inner node's left child is the next node, its right child
  // `right`; a leaf holds triangles order[first, first + count).
  struct Node {
    Vec3 lo, hi;
    Index first = 0, count = 0, right = 0;
  };
  std::vector<Node> nodes;
  std::vector<Index> order;
};

/// A deforming mesh collider's surface during one substep (the collide stage's): `mesh` at the
/// substep's end, refitted in place, and its vertices at the start.
struct DeformedMesh {
  const ColliderMesh* source = nullptr;  // the model's mesh this was made from
  ColliderMesh mesh;
  std::vector<Vec3> start_vertices;
};

namespace collision {

enum class TriangleFeature : std::uint8_t { vertex0, vertex1, vertex2, edge01, edge12, edge20, face };

struct TrianglePoint {
  Vec3 point;
  TriangleFeature feature;
};

/// The point of triangle (a, b, c) closest to p and the feature it lies on (Ericson 5.1.5).
TrianglePoint closest_point_on_triangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c);

struct MeshPoint {
  Real distance_squared = std::numeric_limits<Real>::infinity();
  Index triangle = -1;  // -1: no triangle closer than the bound
  Vec3 point = Vec3::Zero();
  Vec3 pseudonormal = Vec3::UnitY();  // of the closest feature (not normalised for edges)
};

/// The closest surface point to x among triangles closer than sqrt(max_distance_squared); of
/// equally near triangles the lowest-numbered (so in every search here: the same answer
/// whatever the search's bound, hint or nearby triangles).
MeshPoint nearest_point(const ColliderMesh& mesh, const Vec3& x,
                        Real max_distance_squared = std::numeric_limits<Real>::infinity());

/// A contact's triangles near its y (Contact::nearby_first): every triangle within |d(y)| + 2
/// `reach` of `center` = y, so the nearest triangle to any x within `reach` of y is among them.
struct NearbyTriangles {
  const Index* triangles = nullptr;
  std::uint32_t count = 0;
  Vec3 center = Vec3::Zero();
  Real reach = 0;
  /// Whether x is within reach of the centre (the list then holds x's nearest triangle).
  bool covers(const Vec3& x) const { return count > 0 && (x - center).squaredNorm() <= reach * reach; }
};

/// The closest surface point to x among `near`'s triangles closer than sqrt(max_distance_squared)
/// (the lowest-numbered on a tie).
MeshPoint nearest_among(const ColliderMesh& mesh, const Vec3& x, const NearbyTriangles& near,
                        Real max_distance_squared = std::numeric_limits<Real>::infinity());

/// Appends to `out`, in the hierarchy's order, every triangle whose closest point lies within
/// `radius` of x (inclusive).
void nearby_triangles(const ColliderMesh& mesh, const Vec3& x, Real radius, std::vector<Index>& out);

/// The radius of a contact's nearby triangles (Contact::nearby_first) around x at distance d
/// from the mesh: d + `extra` (2 rho), with room for the distances' round-off.
inline Real nearby_radius(Real d, Real extra, const Vec3& x) {
  return (d + extra) * (1 + Real(1e-9)) + Real(1e-12) * x.cwiseAbs().maxCoeff();
}

/// A search that also gathers the triangles within nearby_radius(d, extra, x) of x, d its
/// nearest distance (mesh_signed_distance's `gather`): appended to `out` in the search's order,
/// and `gathered` set, where the search ran and they were few enough to keep on its stack (else
/// nothing is appended: nearby_triangles then lists them).
struct NearbyGather {
  Real extra = 0;
  std::vector<Index>* out = nullptr;
  bool gathered = false;
};

/// nearest_point, gathering as above into `gather` (the same nearest point: the boxes it opens
/// beyond nearest_point's hold no strictly nearer triangle).
MeshPoint nearest_point(const ColliderMesh& mesh, const Vec3& x, Real max_distance_squared, NearbyGather& gather);

/// Whether the triangles form a closed, consistently oriented surface: every directed edge once,
/// and its reverse once.
bool closed_surface(const std::vector<std::array<Index, 3>>& triangles);

/// Builds the hierarchy and pseudonormals of a surface (vertices already in the defined pose).
/// A closed surface whose enclosed volume is negative is turned outward. Throws InputError
/// naming `where`:line for a zero-area triangle (`triangle_line`, when given, holds the lines).
ColliderMesh make_collider_mesh(std::vector<Vec3> vertices, std::vector<std::array<Index, 3>> triangles,
                                const std::string& where, const std::vector<int>& triangle_line = {});

/// After the vertices moved (same topology): recomputes the face, edge and vertex pseudonormals
/// and refits the hierarchy's boxes bottom up (the tree itself is kept). Allocates nothing.
void refit(ColliderMesh& mesh);

/// Distance from x to the mesh's bounding box (0 inside it): a lower bound on its distance to
/// the surface, and, outside the box, on its signed distance.
Real bounding_box_distance(const ColliderMesh& mesh, const Vec3& x);

/// Barycentric coordinates of p (in the plane of triangle a, b, c), Ericson 2005, sec. 3.4; for
/// a triangle with no area, those of the point of its edges nearest p.
Vec3 barycentric(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c);

/// Distance from x to the mesh, signed for a closed mesh (negative inside, at any depth); for an
/// open mesh, positive on the side `side` lies on (where the particle came from; none: x's own
/// side). Only distances below `reach` need be exact: beyond it, infinity may be returned.
/// `normal` is the outward unit direction that moves x out (d > 0: away from the surface).
/// `hint`: a triangle near x (a previous query's; -1 none). Its distance bounds the search (the
/// nearest triangle is no farther), so the same point is found sooner; set to the triangle found.
/// `near`: where it covers x, the search runs over its triangles alone (the same nearest point).
/// `gather`: the search also gathers the triangles near x (NearbyGather; not with `near`).
Real mesh_signed_distance(const ColliderMesh& mesh, const Vec3& x, const Vec3* side, Real reach, Vec3& normal,
                          Index* hint = nullptr, const NearbyTriangles* near = nullptr,
                          NearbyGather* gather = nullptr);

/// The search bound nearest_point takes from a hinted triangle (mesh_signed_distance): just
/// above its squared distance from x (so that the triangle itself passes the strict test), at
/// most `bound`.
Real hinted_bound(const ColliderMesh& mesh, const Vec3& x, const Index* hint, Real bound);

}  // namespace collision
}  // namespace taut
