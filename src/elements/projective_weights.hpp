#pragma once
// The weights of the elements in projective dynamics' system matrix S = M/h^2 + sum w A^T A
// (Bouaziz et al. 2014, eq. 13; src/solvers/projective/projective_system.hpp), read by the
// element table's projective_system / projective_rhs traits.
#include <taut/types.hpp>

namespace taut {

/// Tetrahedron (and membrane) weight w = (tet_mu mu + tet_lambda lambda) V: 2 mu V for the
/// deviatoric part |F - R|^2 and 3 lambda V for the volumetric part of the corotated energy.
/// Volume constraints (C = det F - 1) enter with weight 1/alpha only where `volume` is set
/// (quasi-newton's initial Hessian); dihedral bending never enters S.
struct ProjectiveWeights {
  Real tet_mu = 2, tet_lambda = 3;
  bool volume = false;
};

}  // namespace taut
