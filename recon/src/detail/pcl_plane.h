// The PCL bridge of osteon_recon: declarations on osteon types only (no PCL include here; PCL
// runs in the module osteon_recon_pcl, detail/pcl_module.h).
#pragma once

#include <Eigen/Core>

#include <cstdint>

#include "osteon/core/mesh.h"

namespace osteon::recon::detail {

struct RansacPlane {
  bool found = false;
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  ///< unit
  double offset_mm = 0;                               ///< normal · x = offset_mm
  int iterations = 0;
  std::int64_t n_inliers = 0;  ///< among P, within threshold_mm
};

/// The plane with the most points of P within threshold_mm, by PCL's RandomSampleConsensus on
/// a SampleConsensusModelPlane whose sample generator is seeded from `seed` (PCL seeds it with
/// 12345 or the time otherwise). P should be recentred (PCL works in float). Single-threaded,
/// deterministic.
RansacPlane ransac_plane(const Points3& P, double threshold_mm, int max_iterations, double probability,
                         std::uint64_t seed);

}  // namespace osteon::recon::detail
