#pragma once
#include <Eigen/Core>
#include <Eigen/Geometry>

namespace jamix {
/// Positions, velocities, forces: Eigen's fixed 3-vector (no alignment
/// requirements, inlines to plain arithmetic at -O2).
using Vec3 = Eigen::Vector3d;
}  // namespace jamix
