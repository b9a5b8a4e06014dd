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

PointCloud select_points(const PointCloud& cloud, const std::vector<std::int64_t>& rows) {
  const auto m = static_cast<Eigen::Index>(rows.size());
  PointCloud out;
  out.P.resize(m, 3);
  if (cloud.has_normals()) out.N.resize(m, 3);
  if (cloud.has_colors()) out.C.resize(m, 3);
  for (const ScalarField& field : cloud.scalars) out.scalars.push_back({field.name, Eigen::VectorXd(m)});
  for (Eigen::Index k = 0; k < m; ++k) {
    const auto i = static_cast<Eigen::Index>(rows[static_cast<std::size_t>(k)]);
    out.P.row(k) = cloud.P.row(i);
    if (cloud.has_normals()) out.N.row(k) = cloud.N.row(i);
    if (cloud.has_colors()) out.C.row(k) = cloud.C.row(i);
    for (std::size_t f = 0; f < cloud.scalars.size(); ++f) out.scalars[f].values[k] = cloud.scalars[f].values[i];
  }
  return out;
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
