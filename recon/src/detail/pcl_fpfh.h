// The PCL features bridge of osteon_recon: FPFH descriptors on osteon types (no PCL include here;
// PCL runs in the module osteon_recon_pcl, detail/pcl_module.h).
#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <vector>

#include "osteon/core/mesh.h"

namespace osteon::recon::detail {

/// FPFH histograms (Rusu, Blodow & Beetz 2009; 3 x 11 bins, each block summing to 100).
struct FpfhFeatures {
  Eigen::Matrix<float, Eigen::Dynamic, 33, Eigen::RowMajor> H;  ///< #P×33
  std::vector<std::uint8_t> valid;  ///< 1 when the histogram is finite and has enough support
};

/// FPFH of every row of P (#P×3, recentred: PCL works in float) with unit normals N (#P×3),
/// support radius radius_mm, by PCL's precompiled FPFHEstimation<PointXYZ, Normal,
/// FPFHSignature33> (serial, its own k-d tree with sorted radius results: deterministic).
/// A point with fewer than min_neighbours other points within the radius is marked invalid.
FpfhFeatures fpfh_features(const Points3& P, const Points3& N, double radius_mm, int min_neighbours);

}  // namespace osteon::recon::detail
