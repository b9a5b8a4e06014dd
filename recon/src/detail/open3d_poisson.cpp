// The module osteon_recon_open3d: Kazhdan's screened Poisson through Open3D, the only file of
// recon that includes Open3D (detail/open3d_module.h; poisson.cpp does everything around it).
#include <open3d/geometry/PointCloud.h>
#include <open3d/geometry/TriangleMesh.h>
#include <open3d/utility/Logging.h>

#include <exception>
#include <memory>
#include <new>
#include <tuple>
#include <vector>

#include "detail/open3d_module.h"

namespace osteon::recon::detail {
namespace {

// Open3D keeps its log level in a global and warns on stdout; libraries never print.
class QuietOpen3D {
 public:
  QuietOpen3D() : saved_(open3d::utility::GetVerbosityLevel()) {
    open3d::utility::SetVerbosityLevel(open3d::utility::VerbosityLevel::Error);
  }
  ~QuietOpen3D() { open3d::utility::SetVerbosityLevel(saved_); }
  QuietOpen3D(const QuietOpen3D&) = delete;
  QuietOpen3D& operator=(const QuietOpen3D&) = delete;

 private:
  open3d::utility::VerbosityLevel saved_;
};

// Lends the caller's buffers to an Open3D cloud for the call and returns them, also on a throw.
class LentCloud {
 public:
  explicit LentCloud(PoissonEngineCall& call) : call_(call) {
    cloud_.points_.swap(*call_.points);
    cloud_.normals_.swap(*call_.normals);
  }
  ~LentCloud() {
    cloud_.points_.swap(*call_.points);
    cloud_.normals_.swap(*call_.normals);
  }
  LentCloud(const LentCloud&) = delete;
  LentCloud& operator=(const LentCloud&) = delete;
  const open3d::geometry::PointCloud& cloud() const { return cloud_; }

 private:
  PoissonEngineCall& call_;
  open3d::geometry::PointCloud cloud_;
};

PoissonEngineStatus poisson(PoissonEngineCall* call, std::string* error) {
  try {
    call->vertices.clear();
    call->triangles.clear();
    std::shared_ptr<open3d::geometry::TriangleMesh> out;
    {
      const LentCloud lent(*call);
      const QuietOpen3D quiet;
      std::vector<double> densities;
      std::tie(out, densities) = open3d::geometry::TriangleMesh::CreateFromPointCloudPoisson(
          lent.cloud(), call->depth, 0.0f, call->scale, call->linear_fit, call->threads);
    }
    if (out) {
      call->vertices.swap(out->vertices_);
      call->triangles.swap(out->triangles_);
    }
    return PoissonEngineStatus::Ok;
  } catch (const std::bad_alloc&) {
    return PoissonEngineStatus::OutOfMemory;
  } catch (const std::exception& e) {
    *error = e.what();
    return PoissonEngineStatus::Failed;
  }
}

constexpr Open3dModuleApi kApi{kOpen3dModuleAbi, sizeof(Open3dModuleApi), &poisson};

}  // namespace
}  // namespace osteon::recon::detail

extern "C" __attribute__((visibility("default"))) const osteon::recon::detail::Open3dModuleApi*
osteon_recon_open3d_api() {
  return &osteon::recon::detail::kApi;
}
