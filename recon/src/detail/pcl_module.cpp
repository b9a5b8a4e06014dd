// The entry point of the module osteon_recon_pcl (detail/pcl_module.h).
#include "detail/pcl_module.h"

namespace {
constexpr osteon::recon::detail::PclModuleApi kApi{osteon::recon::detail::kPclModuleAbi,
                                                   sizeof(osteon::recon::detail::PclModuleApi),
                                                   &osteon::recon::pcl_module::fpfh_features,
                                                   &osteon::recon::pcl_module::ransac_plane};
}  // namespace

extern "C" __attribute__((visibility("default"))) const osteon::recon::detail::PclModuleApi* osteon_recon_pcl_api() {
  return &kApi;
}
