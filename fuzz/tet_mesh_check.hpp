#pragma once
// What read_tetgen and read_gmsh promise of a mesh they return (include/taut/io.hpp): at least
// one tet, every index in range, every tet positively oriented, every vertex used.
#include <taut/io.hpp>

#include "fuzz_input.hpp"

namespace taut_fuzz {

inline void check_tet_mesh(const taut::TetMesh& m) {
  if (m.tets.empty()) violated("a mesh without tetrahedra");
  const auto n = static_cast<taut::Index>(m.vertices.size());
  std::vector<bool> used(m.vertices.size(), false);
  for (const auto& t : m.tets) {
    for (taut::Index v : t) {
      if (v < 0 || v >= n) violated("tetrahedron index out of range");
      used[static_cast<std::size_t>(v)] = true;
    }
    const taut::Vec3& x0 = m.vertices[t[0]];
    const double six_volume =
        (m.vertices[t[1]] - x0).dot((m.vertices[t[2]] - x0).cross(m.vertices[t[3]] - x0));
    if (!(six_volume > 0)) violated("a tetrahedron that is not positively oriented");
  }
  for (bool u : used)
    if (!u) violated("a vertex no tetrahedron uses");
}

}  // namespace taut_fuzz
