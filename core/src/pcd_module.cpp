// The module osteon_core_pcd: PCD files read and written by PCL, the only file of core that
// includes PCL headers. pcd_bridge.cpp checks every file before it gets here and converts the
// cloud to osteon types; this file only moves buffers between PcdCloud and pcl::PCLPointCloud2.
// Built as a MODULE library and dlopen'ed on first use (detail/pcd_module.h, lazy_module.h).
#include "detail/pcd_module.h"

#include <pcl/PCLPointCloud2.h>
#include <pcl/console/print.h>
#include <pcl/io/pcd_io.h>

#include <exception>
#include <fstream>
#include <mutex>
#include <utility>

namespace osteon::detail {
namespace {

// Named values of two enums: compared as integers.
constexpr bool same(int pcl_value, PcdDatatype ours) { return pcl_value == static_cast<int>(ours); }
static_assert(same(pcl::PCLPointField::INT8, kPcdInt8) && same(pcl::PCLPointField::UINT8, kPcdUint8) &&
              same(pcl::PCLPointField::INT16, kPcdInt16) && same(pcl::PCLPointField::UINT16, kPcdUint16) &&
              same(pcl::PCLPointField::INT32, kPcdInt32) && same(pcl::PCLPointField::UINT32, kPcdUint32) &&
              same(pcl::PCLPointField::FLOAT32, kPcdFloat32) && same(pcl::PCLPointField::FLOAT64, kPcdFloat64) &&
              same(pcl::PCLPointField::INT64, kPcdInt64) && same(pcl::PCLPointField::UINT64, kPcdUint64),
              "PcdDatatype must mirror pcl::PCLPointField::PointFieldTypes");

void silence_pcl() {
  // PCL reports through its own console; libraries never print, and every failure is turned
  // into a FileError by pcd_bridge.cpp anyway.
  static std::once_flag once;
  std::call_once(once, [] { pcl::console::setVerbosityLevel(pcl::console::L_ALWAYS); });
}

int read(const char* path, PcdCloud* out, std::string* error) {
  try {
    silence_pcl();
    pcl::PCLPointCloud2 cloud;
    Eigen::Vector4f origin;
    Eigen::Quaternionf orientation;
    int version = 0;
    const int result = pcl::PCDReader().read(path, cloud, origin, orientation, version);
    out->fields.clear();
    for (const pcl::PCLPointField& f : cloud.fields) out->fields.push_back({f.name, f.offset, f.datatype, f.count});
    out->width = cloud.width;
    out->height = cloud.height;
    out->point_step = cloud.point_step;
    out->row_step = cloud.row_step;
    out->is_bigendian = cloud.is_bigendian;
    out->is_dense = cloud.is_dense;
    out->data = std::move(cloud.data);
    return result;
  } catch (const std::exception& e) {
    *error = e.what();
    return kPcdThrew;
  }
}

int write(const char* path, PcdCloud* in, PcdWriteKind kind, std::string* error) {
  try {
    pcl::PCLPointCloud2 cloud;
    for (const PcdField& f : in->fields) {
      pcl::PCLPointField field;
      field.name = f.name;
      field.offset = f.offset;
      field.datatype = f.datatype;
      field.count = f.count;
      cloud.fields.push_back(field);
    }
    cloud.width = in->width;
    cloud.height = in->height;
    cloud.is_dense = in->is_dense;
    cloud.is_bigendian = in->is_bigendian;
    cloud.point_step = in->point_step;
    cloud.row_step = in->row_step;
    cloud.data = std::move(in->data);
    silence_pcl();
    switch (kind) {
      case PcdWriteKind::HeaderOnly: {
        std::ofstream out(path, std::ios::binary | std::ios::trunc);
        out << pcl::PCDWriter().generateHeaderASCII(cloud, Eigen::Vector4f::Zero(), Eigen::Quaternionf::Identity())
            << "DATA ascii\n";
        return out.good() ? 0 : -1;
      }
      case PcdWriteKind::Ascii:
        return pcl::PCDWriter().writeASCII(path, cloud, Eigen::Vector4f::Zero(), Eigen::Quaternionf::Identity(), 17);
      case PcdWriteKind::Binary:
        return pcl::io::savePCDFile(path, cloud, Eigen::Vector4f::Zero(), Eigen::Quaternionf::Identity(), true);
    }
    *error = "unknown write kind " + std::to_string(static_cast<int>(kind));
    return kPcdThrew;
  } catch (const std::exception& e) {
    *error = e.what();
    return kPcdThrew;
  }
}

constexpr PcdModuleApi kApi{kPcdModuleAbi, sizeof(PcdModuleApi), &read, &write};

}  // namespace
}  // namespace osteon::detail

extern "C" __attribute__((visibility("default"))) const osteon::detail::PcdModuleApi* osteon_core_pcd_api() {
  return &osteon::detail::kApi;
}
