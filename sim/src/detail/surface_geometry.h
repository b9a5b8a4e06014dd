// osteon::sim (private): surface moments and vertex normals the scanner needs.
#pragma once

#include <Eigen/Core>

#include "osteon/core/mesh.h"

namespace osteon::sim::detail {

/// The area-weighted moments of a triangulated surface (uniform density on the triangles, so a
/// remeshing of the same surface gives the same frame).
struct SurfaceFrame {
  double area_mm2 = 0;
  Eigen::Vector3d centroid_mm = Eigen::Vector3d::Zero();
  /// Columns: principal axes by descending variance; each oriented so that the third moment
  /// of the surface along it is >= 0, then the last one flipped if needed for det = +1
  /// (STYLE.md B8). For (near-)isotropic shapes the axes are arbitrary but deterministic.
  Eigen::Matrix3d axes = Eigen::Matrix3d::Identity();
  Eigen::Vector3d variances_mm2 = Eigen::Vector3d::Zero();  ///< descending
};

/// Exact triangle integrals: with barycentric coordinates uniform on a triangle,
/// E[x x^T] = (a a^T + b b^T + c c^T + s s^T) / 12 with s = a + b + c, and for f linear with
/// vertex values f_i, E[f^3] = (sum f_i^3 + sum_{i != j} f_i^2 f_j + f_0 f_1 f_2) / 10.
SurfaceFrame surface_frame(const TriMesh& mesh);

/// Unit vertex normals, each the sum of the unit normals of its faces weighted by the face's
/// angle at the vertex (Thuermer and Wuethrich 1998), which does not depend on how a surface
/// region is split into triangles. Zero-area faces are skipped; an unreferenced vertex gets
/// (0, 0, 0). #V×3.
Points3 angle_weighted_vertex_normals(const Points3& V, const Triangles& F);

}  // namespace osteon::sim::detail
