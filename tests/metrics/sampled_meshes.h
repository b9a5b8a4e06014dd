// Small generated meshes for the sampling, coverage and mesh-deviation tests.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <limits>

#include "osteon/core/mesh.h"

namespace osteon::test {

/// The flat grid z = 0 over [x0, x1] × [y0, y1] with nx × ny cells, each split along its
/// diagonal; faces counter-clockwise seen from +z. Every vertex coordinate is x0 + i (x1 - x0)/nx.
inline TriMesh make_grid(double x0, double x1, double y0, double y1, int nx, int ny) {
  TriMesh m;
  m.V.resize((nx + 1) * (ny + 1), 3);
  for (int j = 0; j <= ny; ++j) {
    for (int i = 0; i <= nx; ++i) {
      m.V.row(j * (nx + 1) + i) << x0 + (x1 - x0) * i / nx, y0 + (y1 - y0) * j / ny, 0.0;
    }
  }
  m.F.resize(2 * nx * ny, 3);
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) {
      const int a = j * (nx + 1) + i, b = a + 1, c = a + nx + 1, d = c + 1;
      m.F.row(2 * (j * nx + i)) << a, b, d;
      m.F.row(2 * (j * nx + i) + 1) << a, d, c;
    }
  }
  return m;
}

/// Concatenation of two meshes (b's indices shifted).
inline TriMesh concatenate(const TriMesh& a, const TriMesh& b) {
  TriMesh m;
  m.V.resize(a.V.rows() + b.V.rows(), 3);
  m.V << a.V, b.V;
  m.F.resize(a.F.rows() + b.F.rows(), 3);
  m.F << a.F, (b.F.array() + static_cast<std::int32_t>(a.V.rows())).matrix();
  return m;
}

/// Relative chord error of an inscribed mesh of a sphere of radius r centred at the origin:
/// 1 - (smallest distance from the origin to a face's plane) / r. Every point of the mesh lies
/// between radii r (1 - eps) and r.
inline double inscribed_relative_sagitta(const TriMesh& m, double r) {
  double h_min = std::numeric_limits<double>::infinity();
  for (Eigen::Index f = 0; f < m.n_faces(); ++f) {
    const Eigen::Vector3d a = m.V.row(m.F(f, 0)), b = m.V.row(m.F(f, 1)), c = m.V.row(m.F(f, 2));
    const Eigen::Vector3d n = (b - a).cross(c - a).normalized();
    h_min = std::min(h_min, std::abs(n.dot(a)));
  }
  return 1 - h_min / r;
}

/// Longest edge of a mesh [mm].
inline double longest_edge(const TriMesh& m) {
  double longest = 0;
  for (Eigen::Index f = 0; f < m.n_faces(); ++f) {
    for (int k = 0; k < 3; ++k) longest = std::max(longest, (m.V.row(m.F(f, k)) - m.V.row(m.F(f, (k + 1) % 3))).norm());
  }
  return longest;
}

}  // namespace osteon::test
