#include "osteon/core/mesh.h"

namespace osteon {

const ScalarField* find_scalar(const ScalarFields& fields, std::string_view name) {
  for (const ScalarField& field : fields) {
    if (field.name == name) return &field;
  }
  return nullptr;
}

PointCloud vertices_as_point_cloud(const TriMesh& mesh) {
  PointCloud cloud;
  cloud.P = mesh.V;
  cloud.N = mesh.N;
  cloud.C = mesh.C;
  cloud.scalars = mesh.scalars;
  return cloud;
}

TriMesh point_cloud_as_mesh(const PointCloud& cloud) {
  TriMesh mesh;
  mesh.V = cloud.P;
  mesh.N = cloud.N;
  mesh.C = cloud.C;
  mesh.scalars = cloud.scalars;
  return mesh;
}

Eigen::Vector3d BoundingBox::extent_mm() const {
  if (is_empty()) return Eigen::Vector3d::Zero();
  return max_mm - min_mm;
}

double BoundingBox::diagonal_mm() const { return extent_mm().norm(); }

BoundingBox bounding_box(const Eigen::Ref<const Points3>& P) {
  BoundingBox box;
  if (P.rows() == 0) return box;
  box.min_mm = P.colwise().minCoeff().transpose();
  box.max_mm = P.colwise().maxCoeff().transpose();
  return box;
}

}  // namespace osteon
