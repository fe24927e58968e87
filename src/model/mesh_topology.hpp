#pragma once
// Edge and hinge extraction from a triangle list (shared by cloth grids and OBJ shells).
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

}  // namespace taut
