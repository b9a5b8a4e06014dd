// Pose errors against a known truth, shared by the alignment tests.
#pragma once

#include <Eigen/Geometry>

namespace osteon::test {

/// The angle [deg] of the rotation that takes b's orientation to a's (symmetric in a and b).
inline double rotation_error_deg(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return Eigen::AngleAxisd(a.linear() * b.linear().transpose()).angle() * 180.0 / 3.14159265358979323846;
}

}  // namespace osteon::test
