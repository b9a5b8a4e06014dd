// osteon: the plain-Eigen geometry types that cross every module boundary.
//
// Millimetres everywhere. Row-major #n×3 matrices keep each point contiguous, which is the
// layout nanoflann, Embree and PCL want. No topology cache: see topology.h.
#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace osteon {

using Points3 = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;          // #n×3 [mm]
using Triangles = Eigen::Matrix<std::int32_t, Eigen::Dynamic, 3, Eigen::RowMajor>;  // #F×3, 0-based
using Colors = Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 3, Eigen::RowMajor>;     // #n×3 RGB 0..255

/// One named value per vertex (or point, or face), e.g. "confidence", "scan_pass", "distance_mm".
/// Values are stored as double whatever the file type was; the name should carry the unit.
struct ScalarField {
  std::string name;
  Eigen::VectorXd values;
};
using ScalarFields = std::vector<ScalarField>;

/// The field called `name`, or nullptr.
const ScalarField* find_scalar(const ScalarFields& fields, std::string_view name);

/// A triangle mesh. Faces are counter-clockwise seen from outside, so that
/// (v1-v0)×(v2-v0) points outward on a consistently oriented closed surface.
struct TriMesh {
  Points3 V;                   ///< #V×3 vertex positions [mm]
  Triangles F;                 ///< #F×3 indices into V
  Points3 N;                   ///< empty, or #V×3 unit vertex normals
  Colors C;                    ///< empty, or #V×3 vertex colours
  ScalarFields scalars;        ///< per-vertex fields, each of length #V
  ScalarFields face_scalars;   ///< per-face fields, each of length #F

  Eigen::Index n_vertices() const { return V.rows(); }
  Eigen::Index n_faces() const { return F.rows(); }
  bool has_normals() const { return N.rows() > 0; }
  bool has_colors() const { return C.rows() > 0; }
};

/// A point set, e.g. one scan pass.
struct PointCloud {
  Points3 P;             ///< #P×3 positions [mm]
  Points3 N;             ///< empty, or #P×3 unit normals
  Colors C;              ///< empty, or #P×3 colours
  ScalarFields scalars;  ///< per-point fields, each of length #P

  Eigen::Index n_points() const { return P.rows(); }
  bool has_normals() const { return N.rows() > 0; }
  bool has_colors() const { return C.rows() > 0; }
};

/// The vertices of a mesh as a point set (normals, colours and vertex fields kept).
PointCloud vertices_as_point_cloud(const TriMesh& mesh);
/// A point set as a mesh without faces (for writers that take meshes).
TriMesh point_cloud_as_mesh(const PointCloud& cloud);
/// The points at `rows` (indices into `cloud`, in the order given; repeats allowed), with their
/// normals, colours and every scalar field. Rows must be in [0, n_points).
PointCloud select_points(const PointCloud& cloud, const std::vector<std::int64_t>& rows);

/// Axis-aligned bounding box of the rows of P; empty (min > max) when P has no rows.
struct BoundingBox {
  Eigen::Vector3d min_mm{1, 1, 1};
  Eigen::Vector3d max_mm{-1, -1, -1};

  bool is_empty() const { return (min_mm.array() > max_mm.array()).any(); }
  Eigen::Vector3d extent_mm() const;  ///< max - min, zeros when empty
  double diagonal_mm() const;         ///< |max - min|, 0 when empty
};
BoundingBox bounding_box(const Eigen::Ref<const Points3>& P);

}  // namespace osteon
