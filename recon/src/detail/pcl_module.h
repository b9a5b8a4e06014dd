// The table between osteon_recon and its module osteon_recon_pcl (PCL's features and sample
// consensus: pcl_fpfh.cpp, pcl_plane.cpp, pcl_module.cpp), which pcl_bridge.cpp loads on first
// use through osteon/core/lazy_module.h. Only osteon and Eigen types cross.
#pragma once

#include <cstdint>

#include "detail/pcl_fpfh.h"
#include "detail/pcl_plane.h"

namespace osteon::recon::detail {

/// Bump when PclModuleApi or the structs it passes change.
constexpr std::uint32_t kPclModuleAbi = 1;

struct PclModuleApi {
  std::uint32_t abi;         ///< kPclModuleAbi of the build that made the module
  std::uint32_t table_size;  ///< sizeof(PclModuleApi) there
  FpfhFeatures (*fpfh_features)(const Points3& P, const Points3& N, double radius_mm, int min_neighbours);
  RansacPlane (*ransac_plane)(const Points3& P, double threshold_mm, int max_iterations, double probability,
                              std::uint64_t seed);
};

}  // namespace osteon::recon::detail

namespace osteon::recon::pcl_module {

// Inside the module: the implementations behind detail::fpfh_features and detail::ransac_plane
// (whose contracts pcl_fpfh.h and pcl_plane.h document).
detail::FpfhFeatures fpfh_features(const Points3& P, const Points3& N, double radius_mm, int min_neighbours);
detail::RansacPlane ransac_plane(const Points3& P, double threshold_mm, int max_iterations, double probability,
                                 std::uint64_t seed);

}  // namespace osteon::recon::pcl_module

/// The module's one exported symbol.
extern "C" const osteon::recon::detail::PclModuleApi* osteon_recon_pcl_api();
