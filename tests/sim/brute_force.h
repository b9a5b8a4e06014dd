// Brute-force geometry for the sim tests: independent of the code under test (no Embree, no
// shared helpers), slow and simple on purpose.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>
#include <utility>

#include "osteon/core/mesh.h"

namespace osteon::test {

inline Eigen::Vector3d vertex(const TriMesh& mesh, Eigen::Index face, int corner) {
  return mesh.V.row(mesh.F(face, corner)).transpose();
}

/// Closest point on triangle abc to p (Ericson, Real-Time Collision Detection, 5.1.5: the
/// seven Voronoi regions).
inline Eigen::Vector3d closest_on_triangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                           const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return a;
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + d1 / (d1 - d3) * ab;
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + d2 / (d2 - d6) * ac;
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) return b + (d4 - d3) / ((d4 - d3) + (d5 - d6)) * (c - b);
  const double denom = 1 / (va + vb + vc);
  return a + ab * (vb * denom) + ac * (vc * denom);
}

inline double distance_to_triangle(const Eigen::Vector3d& p, const TriMesh& mesh, Eigen::Index face) {
  return (p - closest_on_triangle(p, vertex(mesh, face, 0), vertex(mesh, face, 1), vertex(mesh, face, 2)))
      .norm();
}

/// Unsigned distance from p to the mesh surface, over every triangle.
inline double distance_to_mesh(const Eigen::Vector3d& p, const TriMesh& mesh) {
  double best = std::numeric_limits<double>::infinity();
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) best = std::min(best, distance_to_triangle(p, mesh, f));
  return best;
}

/// Does the segment from `from` to `to` cross triangle abc at least `inside_mm` inside its
/// edges, before its last `end_margin` fraction? The margins make the answer robust: the scanner
/// traces float geometry, so a crossing within float rounding (~1e-5 mm) of an edge or of the
/// end point is not counted; the test can then only miss an occlusion, never invent one.
inline bool segment_crosses_triangle(const Eigen::Vector3d& from, const Eigen::Vector3d& to,
                                     const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                     const Eigen::Vector3d& c, double end_margin, double inside_mm = 1e-4) {
  const Eigen::Vector3d d = to - from;
  const Eigen::Vector3d e1 = b - a, e2 = c - a;
  const Eigen::Vector3d pvec = d.cross(e2);
  const double det = e1.dot(pvec);
  if (std::abs(det) < 1e-300) return false;
  const double inv = 1 / det;
  const Eigen::Vector3d tvec = from - a;
  const double u = tvec.dot(pvec) * inv;
  const Eigen::Vector3d qvec = tvec.cross(e1);
  const double v = d.dot(qvec) * inv;
  const double s = e2.dot(qvec) * inv;
  if (!(s > 1e-9 && s < 1 - end_margin)) return false;
  // Barycentric weight times the altitude onto the opposite edge = distance to that edge.
  const double twice_area = e1.cross(e2).norm();
  const double w = 1 - u - v;
  return w * twice_area / (c - b).norm() > inside_mm && u * twice_area / e2.norm() > inside_mm &&
         v * twice_area / e1.norm() > inside_mm;
}

/// Signed volume by the divergence theorem, recentred on the vertex mean (positive: outward faces).
inline double signed_volume(const TriMesh& mesh) {
  const Eigen::Vector3d o = mesh.V.colwise().mean().transpose();
  double volume = 0;
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
    volume += (vertex(mesh, f, 0) - o).dot((vertex(mesh, f, 1) - o).cross(vertex(mesh, f, 2) - o)) / 6;
  }
  return volume;
}

inline double surface_area(const TriMesh& mesh) {
  double area = 0;
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
    area +=
        0.5 * (vertex(mesh, f, 1) - vertex(mesh, f, 0)).cross(vertex(mesh, f, 2) - vertex(mesh, f, 0)).norm();
  }
  return area;
}

/// Closed and consistently oriented, checked on directed edges: each appears exactly once and
/// its reverse appears too (a second, independent check beside osteon::mesh_topology).
inline bool directed_edges_pair_up(const TriMesh& mesh) {
  std::map<std::pair<std::int32_t, std::int32_t>, int> count;
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
    for (int k = 0; k < 3; ++k) ++count[{mesh.F(f, k), mesh.F(f, (k + 1) % 3)}];
  }
  for (const auto& [edge, n] : count) {
    if (n != 1) return false;
    const auto reverse = count.find({edge.second, edge.first});
    if (reverse == count.end() || reverse->second != 1) return false;
  }
  return true;
}

}  // namespace osteon::test
