// The table between recon/src/poisson.cpp and its module osteon_recon_open3d
// (open3d_poisson.cpp, the only file of recon that includes Open3D), which poisson.cpp loads on
// first use through osteon/core/lazy_module.h. No Open3D types here: the point buffers are
// Open3D's own member types (std::vector<Eigen::Vector3d>, std::vector<Eigen::Vector3i>) and
// are swapped, never copied, across.
#pragma once

#include <Eigen/Core>

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace osteon::recon::detail {

/// One call of open3d::geometry::TriangleMesh::CreateFromPointCloudPoisson.
struct PoissonEngineCall {
  /// The engine's cloud, recentred; swapped into Open3D's PointCloud for the call and back.
  std::vector<Eigen::Vector3d>* points = nullptr;
  std::vector<Eigen::Vector3d>* normals = nullptr;
  std::size_t depth = 0;
  float scale = 1.1f;
  bool linear_fit = false;
  int threads = 1;
  /// The engine's mesh (empty when it returned none).
  std::vector<Eigen::Vector3d> vertices;
  std::vector<Eigen::Vector3i> triangles;
};

enum class PoissonEngineStatus : int {
  Ok = 0,
  OutOfMemory = 1,  ///< std::bad_alloc (rethrown as such by the caller)
  Failed = 2,       ///< another exception; its what() in *error
};

/// Bump when Open3dModuleApi or PoissonEngineCall change.
constexpr std::uint32_t kOpen3dModuleAbi = 1;

struct Open3dModuleApi {
  std::uint32_t abi;         ///< kOpen3dModuleAbi of the build that made the module
  std::uint32_t table_size;  ///< sizeof(Open3dModuleApi) there
  /// Runs the engine with Open3D's log level at Error (restored afterwards). The caller holds
  /// the process-wide state (one call at a time, heap and thread-stack settings).
  PoissonEngineStatus (*poisson)(PoissonEngineCall* call, std::string* error);
};

}  // namespace osteon::recon::detail

/// The module's one exported symbol.
extern "C" const osteon::recon::detail::Open3dModuleApi* osteon_recon_open3d_api();
