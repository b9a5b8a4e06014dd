#include "detail/surface_geometry.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

namespace osteon::sim::detail {
namespace {

Eigen::Vector3d row3(const Points3& P, Eigen::Index i) {
  return P.row(i).transpose();
}

// Angle at the corner between edges to p and q, robust for small and obtuse angles.
double corner_angle(const Eigen::Vector3d& p, const Eigen::Vector3d& q) {
  return std::atan2(p.cross(q).norm(), p.dot(q));
}

}  // namespace

SurfaceFrame surface_frame(const TriMesh& mesh) {
  SurfaceFrame frame;
  if (mesh.F.rows() == 0 || mesh.V.rows() == 0) return frame;
  // Recentre on the vertex mean first: second moments about a far origin cancel badly.
  const Eigen::Vector3d origin = mesh.V.colwise().mean().transpose();
  double area = 0;
  Eigen::Vector3d first = Eigen::Vector3d::Zero();
  Eigen::Matrix3d second = Eigen::Matrix3d::Zero();
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
    const Eigen::Vector3d a = row3(mesh.V, mesh.F(f, 0)) - origin, b = row3(mesh.V, mesh.F(f, 1)) - origin,
                          c = row3(mesh.V, mesh.F(f, 2)) - origin;
    const double A = 0.5 * (b - a).cross(c - a).norm();
    const Eigen::Vector3d s = a + b + c;
    area += A;
    first += A * s / 3;
    second += (A / 12) * (a * a.transpose() + b * b.transpose() + c * c.transpose() + s * s.transpose());
  }
  frame.area_mm2 = area;
  if (!(area > 0)) return frame;
  const Eigen::Vector3d mean = first / area;
  frame.centroid_mm = origin + mean;
  const Eigen::Matrix3d covariance = second / area - mean * mean.transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(covariance);
  // Eigen returns ascending eigenvalues: reverse to descending.
  for (int k = 0; k < 3; ++k) {
    frame.axes.col(k) = solver.eigenvectors().col(2 - k);
    frame.variances_mm2[k] = solver.eigenvalues()[2 - k];
  }
  for (int k = 0; k < 3; ++k) {
    const Eigen::Vector3d axis = frame.axes.col(k);
    double third = 0;
    for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
      const Eigen::Vector3d a = row3(mesh.V, mesh.F(f, 0)) - frame.centroid_mm,
                            b = row3(mesh.V, mesh.F(f, 1)) - frame.centroid_mm,
                            c = row3(mesh.V, mesh.F(f, 2)) - frame.centroid_mm;
      const double A = 0.5 * (b - a).cross(c - a).norm();
      const double f0 = axis.dot(a), f1 = axis.dot(b), f2 = axis.dot(c);
      third += A / 10 *
               (f0 * f0 * f0 + f1 * f1 * f1 + f2 * f2 * f2 + f0 * f0 * (f1 + f2) + f1 * f1 * (f0 + f2) +
                f2 * f2 * (f0 + f1) + f0 * f1 * f2);
    }
    if (third < 0) frame.axes.col(k) = -axis;
  }
  if (frame.axes.determinant() < 0) frame.axes.col(2) = -frame.axes.col(2);
  return frame;
}

Points3 angle_weighted_vertex_normals(const Points3& V, const Triangles& F) {
  Points3 N = Points3::Zero(V.rows(), 3);
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    const Eigen::Vector3d p[3] = {row3(V, F(f, 0)), row3(V, F(f, 1)), row3(V, F(f, 2))};
    const Eigen::Vector3d cross = (p[1] - p[0]).cross(p[2] - p[0]);
    const double norm = cross.norm();
    if (!(norm > 0)) continue;
    const Eigen::Vector3d n = cross / norm;
    for (int k = 0; k < 3; ++k) {
      const double angle = corner_angle(p[(k + 1) % 3] - p[k], p[(k + 2) % 3] - p[k]);
      N.row(F(f, k)) += angle * n.transpose();
    }
  }
  for (Eigen::Index v = 0; v < N.rows(); ++v) {
    const double norm = N.row(v).norm();
    if (norm > 0) N.row(v) /= norm;
  }
  return N;
}

}  // namespace osteon::sim::detail
