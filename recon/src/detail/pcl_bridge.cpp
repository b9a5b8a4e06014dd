// osteon_recon's side of its PCL module: detail::fpfh_features and detail::ransac_plane call
// into osteon_recon_pcl, loaded on the first call (PCL's features, search and sample consensus
// libraries cost every process 0.09 s at start-up when linked; docs/core.md "Modules loaded on
// first use").
#include "detail/pcl_module.h"
#include "osteon/core/error.h"
#include "osteon/core/lazy_module.h"

#include <string>

#ifndef OSTEON_RECON_PCL_MODULE
#define OSTEON_RECON_PCL_MODULE ""
#endif

namespace osteon::recon::detail {
namespace {

const PclModuleApi& pcl_module() {
  static const LazyModule module("osteon_recon_pcl.so", OSTEON_RECON_PCL_MODULE, "osteon_recon_pcl_api",
                                 "FPFH features and RANSAC planes (PCL)");
  return module.table<PclModuleApi>(kPclModuleAbi);
}

}  // namespace

FpfhFeatures fpfh_features(const Points3& P, const Points3& N, double radius_mm, int min_neighbours) {
  return pcl_module().fpfh_features(P, N, radius_mm, min_neighbours);
}

RansacPlane ransac_plane(const Points3& P, double threshold_mm, int max_iterations, double probability,
                         std::uint64_t seed) {
  return pcl_module().ransac_plane(P, threshold_mm, max_iterations, probability, seed);
}

}  // namespace osteon::recon::detail
