// Range-image triangulation (see range_grid.h for the contract).
//
// Choices, and why:
// - Vertices that end up in no triangle are kept (with the toward_scanner direction as their
//   normal), so the output's vertex i is still the file's vertex i: the range grid, scalar
//   fields read beside it and any landmark picked on the raw scan keep indexing the same
//   points. Callers that want only meshed points can drop unreferenced vertices themselves.
// - The default edge limit is relative (4 x the median horizontal neighbour spacing), so it
//   works in any unit (the Stanford scans are in metres) and for any scanner resolution.
// - Degenerate (zero-area) triangles have no orientation and are not emitted.
#include "osteon/core/range_grid.h"

#include "osteon/core/error.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <array>
#include <cmath>
#include <string>
#include <vector>

namespace osteon {
namespace {

void check_inputs(const Points3& vertices, const RangeGrid& grid, const RangeGridMeshOptions& options) {
  if (grid.n_cols < 0 || grid.n_rows < 0) {
    throw InvalidInput("triangulate_range_grid: negative grid size " + std::to_string(grid.n_cols) + " x " +
                       std::to_string(grid.n_rows));
  }
  const auto cells = static_cast<std::size_t>(grid.n_cols) * static_cast<std::size_t>(grid.n_rows);
  if (grid.vertex_of_cell.size() != cells) {
    throw InvalidInput("triangulate_range_grid: the grid has " + std::to_string(grid.vertex_of_cell.size()) +
                       " cells, expected n_cols*n_rows = " + std::to_string(cells));
  }
  for (std::size_t i = 0; i < cells; ++i) {
    const std::int32_t v = grid.vertex_of_cell[i];
    if (v < -1 || v >= vertices.rows()) {
      throw InvalidInput("triangulate_range_grid: cell " + std::to_string(i) + " refers to vertex " +
                         std::to_string(v) + ", outside [0, " + std::to_string(vertices.rows()) + ") (-1 = empty)");
    }
    if (v >= 0 && !vertices.row(v).allFinite()) {
      throw InvalidInput("triangulate_range_grid: vertex " + std::to_string(v) + " is not finite");
    }
  }
  if (!options.toward_scanner.allFinite() || options.toward_scanner.squaredNorm() == 0.0) {
    throw InvalidInput("triangulate_range_grid: toward_scanner must be a finite non-zero direction");
  }
  if (options.max_edge_mm && !(*options.max_edge_mm > 0.0 && std::isfinite(*options.max_edge_mm))) {
    throw InvalidInput("triangulate_range_grid: max_edge_mm must be a finite length > 0, got " +
                       std::to_string(*options.max_edge_mm));
  }
}

// Median distance between filled neighbours along rows (columns if no row has two), 0 if none.
double median_neighbour_spacing(const Points3& vertices, const RangeGrid& grid) {
  std::vector<double> distances;
  auto cell = [&](std::int32_t r, std::int32_t c) {
    return grid.vertex_of_cell[static_cast<std::size_t>(r) * static_cast<std::size_t>(grid.n_cols) +
                               static_cast<std::size_t>(c)];
  };
  for (int pass = 0; pass < 2 && distances.empty(); ++pass) {
    const std::int32_t dr = pass == 0 ? 0 : 1;
    const std::int32_t dc = pass == 0 ? 1 : 0;
    for (std::int32_t r = 0; r + dr < grid.n_rows; ++r) {
      for (std::int32_t c = 0; c + dc < grid.n_cols; ++c) {
        const std::int32_t a = cell(r, c);
        const std::int32_t b = cell(r + dr, c + dc);
        if (a >= 0 && b >= 0) distances.push_back((vertices.row(a) - vertices.row(b)).norm());
      }
    }
  }
  if (distances.empty()) return 0.0;
  const auto middle = distances.begin() + static_cast<std::ptrdiff_t>(distances.size() / 2);
  std::nth_element(distances.begin(), middle, distances.end());
  return *middle;
}

}  // namespace

TriMesh triangulate_range_grid(const Points3& vertices, const RangeGrid& grid,
                               const RangeGridMeshOptions& options) {
  check_inputs(vertices, grid, options);
  const Eigen::Vector3d toward = options.toward_scanner.normalized();
  const double max_edge_mm =
      options.max_edge_mm ? *options.max_edge_mm : 4.0 * median_neighbour_spacing(vertices, grid);
  const double max_edge_sq = max_edge_mm * max_edge_mm;

  auto cell = [&](std::int32_t r, std::int32_t c) {
    return grid.vertex_of_cell[static_cast<std::size_t>(r) * static_cast<std::size_t>(grid.n_cols) +
                               static_cast<std::size_t>(c)];
  };
  auto distance_sq = [&](std::int32_t a, std::int32_t b) { return (vertices.row(a) - vertices.row(b)).squaredNorm(); };

  std::vector<std::array<std::int32_t, 3>> triangles;
  auto try_triangle = [&](std::int32_t a, std::int32_t b, std::int32_t c) {
    // A long edge bridges a depth discontinuity (silhouette against background or a
    // self-occlusion): joining across it would invent surface the scanner never saw.
    if (distance_sq(a, b) > max_edge_sq || distance_sq(b, c) > max_edge_sq || distance_sq(c, a) > max_edge_sq) {
      return;
    }
    const Eigen::Vector3d pa = vertices.row(a).transpose();
    const Eigen::Vector3d n = (vertices.row(b).transpose() - pa).cross(vertices.row(c).transpose() - pa);
    if (n.squaredNorm() == 0.0) return;
    if (n.dot(toward) < 0.0) std::swap(b, c);
    triangles.push_back({a, b, c});
  };

  for (std::int32_t r = 0; r + 1 < grid.n_rows; ++r) {
    for (std::int32_t c = 0; c + 1 < grid.n_cols; ++c) {
      // a b
      // d e   (row r on top, row r+1 below)
      const std::int32_t a = cell(r, c), b = cell(r, c + 1), d = cell(r + 1, c), e = cell(r + 1, c + 1);
      const int filled = (a >= 0) + (b >= 0) + (d >= 0) + (e >= 0);
      if (filled == 4) {
        // The shorter diagonal gives the better-shaped pair (and follows the surface at creases).
        if (distance_sq(a, e) <= distance_sq(b, d)) {
          try_triangle(a, b, e);
          try_triangle(a, e, d);
        } else {
          try_triangle(a, b, d);
          try_triangle(b, e, d);
        }
      } else if (filled == 3) {
        if (a < 0) try_triangle(b, e, d);
        if (b < 0) try_triangle(a, e, d);
        if (d < 0) try_triangle(a, b, e);
        if (e < 0) try_triangle(a, b, d);
      }
    }
  }

  TriMesh mesh;
  mesh.V = vertices;
  mesh.F.resize(static_cast<Eigen::Index>(triangles.size()), 3);
  // Area-weighted normals: the cross product's length is twice the triangle's area.
  Points3 normal_sum = Points3::Zero(vertices.rows(), 3);
  for (std::size_t t = 0; t < triangles.size(); ++t) {
    const auto& [a, b, c] = triangles[t];
    mesh.F.row(static_cast<Eigen::Index>(t)) << a, b, c;
    const Eigen::Vector3d pa = vertices.row(a).transpose();
    const Eigen::RowVector3d n =
        (vertices.row(b).transpose() - pa).cross(vertices.row(c).transpose() - pa).transpose();
    normal_sum.row(a) += n;
    normal_sum.row(b) += n;
    normal_sum.row(c) += n;
  }
  mesh.N.resize(vertices.rows(), 3);
  for (Eigen::Index v = 0; v < vertices.rows(); ++v) {
    const double length = normal_sum.row(v).norm();
    // Every summed normal faces the scanner, so the sum is zero only for unmeshed vertices.
    mesh.N.row(v) = length > 0.0 ? Eigen::RowVector3d(normal_sum.row(v) / length) : toward.transpose();
  }
  return mesh;
}

}  // namespace osteon
