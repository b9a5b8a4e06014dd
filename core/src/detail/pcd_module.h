// The table between core's PCD bridge (pcd_bridge.cpp) and the module osteon_core_pcd
// (pcd_module.cpp, the only file of core that includes PCL), which pcd_bridge.cpp loads on
// first use through osteon/core/lazy_module.h. No PCL types here: PcdCloud mirrors
// pcl::PCLPointCloud2 (its buffers are moved, never copied, across).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace osteon::detail {

/// pcl::PCLPointField::PointFieldTypes (the module checks the values against PCL's).
enum PcdDatatype : std::uint8_t {
  kPcdInt8 = 1,
  kPcdUint8 = 2,
  kPcdInt16 = 3,
  kPcdUint16 = 4,
  kPcdInt32 = 5,
  kPcdUint32 = 6,
  kPcdFloat32 = 7,
  kPcdFloat64 = 8,
  kPcdInt64 = 9,
  kPcdUint64 = 10,
};

struct PcdField {
  std::string name;
  std::uint32_t offset = 0;
  std::uint8_t datatype = 0;  ///< a PcdDatatype
  std::uint32_t count = 1;
};

/// pcl::PCLPointCloud2 without its header (PCL reads the header's fields from nowhere in a PCD).
struct PcdCloud {
  std::vector<PcdField> fields;
  std::uint32_t width = 0, height = 0, point_step = 0, row_step = 0;
  std::uint8_t is_bigendian = 0, is_dense = 0;
  std::vector<std::uint8_t> data;
};

enum class PcdWriteKind : int {
  HeaderOnly = 0,        ///< PCL's ASCII header and "DATA ascii" (PCL refuses to write 0 points)
  Ascii = 1,             ///< PCDWriter::writeASCII with 17 significant digits
  Binary = 2,            ///< pcl::io::savePCDFile(binary)
};

/// PCL's result code, or kPcdThrew with *error set to the exception's what().
constexpr int kPcdThrew = -1000000;

/// Bump when PcdModuleApi, PcdCloud or PcdField change.
constexpr std::uint32_t kPcdModuleAbi = 1;

struct PcdModuleApi {
  std::uint32_t abi;         ///< kPcdModuleAbi of the build that made the module
  std::uint32_t table_size;  ///< sizeof(PcdModuleApi) there
  /// pcl::PCDReader().read(path, cloud2, origin, orientation, version), the cloud moved into *out.
  int (*read)(const char* path, PcdCloud* out, std::string* error);
  /// Writes *cloud (its data moved into PCL's cloud, so *cloud is left empty) to path.
  int (*write)(const char* path, PcdCloud* cloud, PcdWriteKind kind, std::string* error);
};

}  // namespace osteon::detail

/// The module's one exported symbol.
extern "C" const osteon::detail::PcdModuleApi* osteon_core_pcd_api();
