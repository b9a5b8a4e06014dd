// Mesh edits for the measurement tests (mass properties, curvature, quality): boxes, rigid
// motions, face flips, merges. Simple on purpose, independent of the code under test.
#pragma once

#include "osteon/core/io.h"
#include "osteon/core/mesh.h"

#include <Eigen/Geometry>

#include <cmath>
#include <vector>

namespace osteon::test {

/// Axis-aligned box [centre ± (a,b,c)/2] as 12 triangles, counter-clockwise from outside.
inline TriMesh make_box(double a, double b, double c, const Eigen::Vector3d& centre = Eigen::Vector3d::Zero()) {
  TriMesh m;
  m.V.resize(8, 3);
  for (int i = 0; i < 8; ++i) {
    m.V.row(i) << centre.x() + ((i & 1) ? 0.5 : -0.5) * a, centre.y() + ((i & 2) ? 0.5 : -0.5) * b,
        centre.z() + ((i & 4) ? 0.5 : -0.5) * c;
  }
  m.F.resize(12, 3);
  // Each quad (p0 p1 p2 p3) counter-clockwise seen from outside, split along p0-p2.
  const int quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (int q = 0; q < 6; ++q) {
    m.F.row(2 * q) << quads[q][0], quads[q][1], quads[q][2];
    m.F.row(2 * q + 1) << quads[q][0], quads[q][2], quads[q][3];
  }
  return m;
}

/// x -> R x + t for every vertex (and normal).
inline TriMesh transformed(const TriMesh& mesh, const Eigen::Matrix3d& R, const Eigen::Vector3d& t) {
  TriMesh out = mesh;
  for (Eigen::Index i = 0; i < out.V.rows(); ++i) out.V.row(i) = (R * mesh.V.row(i).transpose() + t).transpose();
  if (out.has_normals()) {
    for (Eigen::Index i = 0; i < out.N.rows(); ++i) out.N.row(i) = (R * mesh.N.row(i).transpose()).transpose();
  }
  return out;
}

inline TriMesh scaled(const TriMesh& mesh, double s) {
  TriMesh out = mesh;
  out.V *= s;
  return out;
}

/// Every face reversed (b and c swapped): normals point the other way.
inline TriMesh flipped(const TriMesh& mesh) {
  TriMesh out = mesh;
  out.F.col(1).swap(out.F.col(2));
  return out;
}

/// One mesh holding both (vertices of b renumbered after a's).
inline TriMesh merged(const TriMesh& a, const TriMesh& b) {
  TriMesh out;
  out.V.resize(a.V.rows() + b.V.rows(), 3);
  out.V << a.V, b.V;
  out.F.resize(a.F.rows() + b.F.rows(), 3);
  out.F << a.F, (b.F.array() + static_cast<std::int32_t>(a.V.rows())).matrix();
  return out;
}

/// The mesh without the listed faces (vertices kept).
inline TriMesh without_faces(const TriMesh& mesh, const std::vector<Eigen::Index>& drop) {
  TriMesh out;
  out.V = mesh.V;
  std::vector<bool> keep(static_cast<std::size_t>(mesh.F.rows()), true);
  for (Eigen::Index f : drop) keep[static_cast<std::size_t>(f)] = false;
  out.F.resize(mesh.F.rows() - static_cast<Eigen::Index>(drop.size()), 3);
  Eigen::Index row = 0;
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
    if (keep[static_cast<std::size_t>(f)]) out.F.row(row++) = mesh.F.row(f);
  }
  return out;
}

/// A fixed, generic rotation (no axis-aligned symmetry), for invariance tests.
inline Eigen::Matrix3d generic_rotation() {
  return (Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()) *
          Eigen::AngleAxisd(-1.9, Eigen::Vector3d(-2, 0.5, 1).normalized()))
      .toRotationMatrix();
}

inline double relative_error(double value, double truth) { return std::abs(value - truth) / std::abs(truth); }

}  // namespace osteon::test
