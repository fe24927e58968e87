#pragma once
// Edge and hinge extraction from a triangle list (shared by cloth grids and OBJ shells), and the
// seams of unwelded exports joined (shells, collider meshes, surfaces to tetrahedralise).
#include <taut/types.hpp>

#include <array>
#include <string>
#include <vector>

namespace taut {

struct TriangleMesh;

struct SurfaceTopology {
  std::vector<std::array<Index, 2>> edges;    // unique, each once
  std::vector<Real> edge_area;                // sum over incident triangles of area / 3
  std::vector<std::array<Index, 4>> hinges;   // (a, b, c, d): triangles (a, b, c), (b, a, d)
  std::vector<Real> hinge_area;               // area of both triangles
};

/// Unique edges and interior hinges (edges with exactly two triangles; non-manifold edges get
/// no hinge). `position` gives the areas.
SurfaceTopology surface_topology(const std::vector<std::array<Index, 3>>& triangles,
                                 const std::vector<Vec3>& position);

Real triangle_area(const Vec3& a, const Vec3& b, const Vec3& c);

/// The vertex each vertex becomes where an unwelded export split a surface (STL conversions and
/// non-indexed exports give every face its own corners; glTF/FBX conversions split the surface
/// along its UV seams): each open edge (in one triangle) that lies corner on corner on exactly
/// one other open edge, at exactly the same positions in every one of `frames` (a surface's
/// vertices; a deforming mesh's in each of its files), is joined with it, each class of joined
/// corners to its lowest-numbered vertex. A point where two pieces only touch, an edge where
/// three or more open edges meet, and a surface closed as read are left as they are; so is the
/// whole surface where joining would give an edge more than two triangles or two triangles the
/// same corners (copies lying on each other). The identity where nothing is joined.
std::vector<Index> seam_joins(const std::vector<std::array<Index, 3>>& triangles,
                              const std::vector<const std::vector<Vec3>*>& frames);

/// A surface with its zero-area triangles re-triangulated away (without_zero_area).
struct ZeroAreaRepair {
  std::vector<std::array<Index, 3>> triangles;  // every one with area
  std::vector<Index> source;   // each triangle's triangle in the input (a split face's, for both halves)
  std::vector<Index> to;       // the vertex each vertex became (a collapsed corner its partner)
  Index unrepaired = -1;       // an input triangle left with zero area, or -1
  std::string why;             // why it could not be re-triangulated away
  Index collapsed = 0, split = 0, dropped = 0;
};

/// A triangle has zero area when |(b - a) x (c - a)| <= kZeroArea L^2 (L its longest edge): its
/// corners are collinear or coincide to rounding (a scene's scale and rotation leave that much
/// of an exported zero).
inline constexpr Real kZeroArea = 1e-12;

/// Zero-area triangles, common in exports (the pole of a revolved or Bezier surface: the Utah
/// teapot's lid and spout; collinear corners of a fan-triangulated polygon), add no surface:
/// their points lie on their longest edge. Each is taken away without changing the surface the
/// others make. A needle (two corners within 1e-6 L of each other, in every one of `frames`) has
/// that edge collapsed into its lower-numbered corner, where that keeps the surface a surface
/// (the link condition: the corners' common neighbours are the triangles' third corners). A cap
/// (a corner on the opposite edge) is removed and each face across that edge split at that
/// corner, so that the corner joins the face it lay on (a closed surface stays closed, and the
/// corner's angle-weighted normal sees the face beyond); with no face across, the cap is dropped.
/// A triangle with a repeated corner (two seams joined into one) is dropped. A face with zero
/// area in the first frame but not in every frame, a split that would give an edge a third
/// triangle, and a collapse against the link condition are left: `unrepaired` names the first.
ZeroAreaRepair without_zero_area(const std::vector<std::array<Index, 3>>& triangles,
                                 const std::vector<const std::vector<Vec3>*>& frames);

/// A read surface's zero-area faces re-triangulated away (without_zero_area; `frames` its
/// positions, as there), its triangle lines kept with the faces they came from. A face that
/// cannot be is an InputError at `file:line`.
void retriangulate_zero_area(TriangleMesh& mesh, const std::vector<const std::vector<Vec3>*>& frames,
                             const std::string& file);

/// The triangles with every corner replaced by to[corner] (seam_joins).
std::vector<std::array<Index, 3>> joined(std::vector<std::array<Index, 3>> triangles, const std::vector<Index>& to);

}  // namespace taut
