#pragma once
// Edge and hinge extraction from a triangle list (shared by cloth grids and OBJ shells), and the
// seams of unwelded exports joined (shells, collider meshes, surfaces to tetrahedralise).
#include <taut/types.hpp>

#include <array>
#include <vector>

namespace taut {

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

/// The triangles with every corner replaced by to[corner] (seam_joins).
std::vector<std::array<Index, 3>> joined(std::vector<std::array<Index, 3>> triangles, const std::vector<Index>& to);

}  // namespace taut
