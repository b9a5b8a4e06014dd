#include "osteon/core/validate.h"

#include "osteon/core/error.h"

#include <string>

namespace osteon {
namespace {

template <typename Matrix>
void require_finite_rows(const Matrix& M, const std::string& what, const char* name) {
  for (Eigen::Index i = 0; i < M.rows(); ++i) {
    if (!M.row(i).allFinite()) {
      throw InvalidInput(what + ": " + name + " row " + std::to_string(i) +
                         " is not finite (NaN or Inf)");
    }
  }
}

void require_rows(Eigen::Index actual, Eigen::Index expected, const std::string& what,
                  const std::string& name, const char* per) {
  if (actual != expected) {
    throw InvalidInput(what + ": " + name + " has " + std::to_string(actual) + " rows, expected " +
                       std::to_string(expected) + " (one per " + per + ")");
  }
}

void require_fields(const ScalarFields& fields, Eigen::Index expected, const std::string& what,
                    const char* per) {
  for (const ScalarField& field : fields) {
    require_rows(field.values.size(), expected, what, "scalar field '" + field.name + "'", per);
  }
}

}  // namespace

void validate(const TriMesh& mesh, const std::string& what) {
  const Eigen::Index n_v = mesh.V.rows();
  require_finite_rows(mesh.V, what, "vertex");
  if (mesh.has_normals()) {
    require_rows(mesh.N.rows(), n_v, what, "normals", "vertex");
    require_finite_rows(mesh.N, what, "normal");
  }
  if (mesh.has_colors()) require_rows(mesh.C.rows(), n_v, what, "colours", "vertex");
  require_fields(mesh.scalars, n_v, what, "vertex");
  require_fields(mesh.face_scalars, mesh.F.rows(), what, "face");
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
    for (int k = 0; k < 3; ++k) {
      const std::int64_t index = mesh.F(f, k);
      if (index < 0 || index >= n_v) {
        throw InvalidInput(what + ": face " + std::to_string(f) + " refers to vertex " +
                           std::to_string(index) + ", outside [0, " + std::to_string(n_v) + ")");
      }
    }
  }
}

void validate(const PointCloud& cloud, const std::string& what) {
  const Eigen::Index n_p = cloud.P.rows();
  require_finite_rows(cloud.P, what, "point");
  if (cloud.has_normals()) {
    require_rows(cloud.N.rows(), n_p, what, "normals", "point");
    require_finite_rows(cloud.N, what, "normal");
  }
  if (cloud.has_colors()) require_rows(cloud.C.rows(), n_p, what, "colours", "point");
  require_fields(cloud.scalars, n_p, what, "point");
}

}  // namespace osteon
