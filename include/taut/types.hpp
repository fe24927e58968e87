#pragma once
// Basic numeric types shared by the whole library.
#include <Eigen/Core>
#include <Eigen/Geometry>  // cross products
#include <cstdint>

namespace taut {

using Real = double;
using Vec3 = Eigen::Matrix<Real, 3, 1>;
using Mat3 = Eigen::Matrix<Real, 3, 3>;
using Index = std::int32_t;

/// Hyperelastic material of a tetrahedral solid (src/elements/tet.hpp).
enum class SolidMaterial { stvk, neo_hookean, corotated };

}  // namespace taut
