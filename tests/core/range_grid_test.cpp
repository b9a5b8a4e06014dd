// Range-image triangulation: block patterns, diagonals, edge limits, orientation and normals,
// and the real Stanford bunny scan against the Stanford reference surface.
#include "osteon/core/range_grid.h"

#include "osteon/core/error.h"
#include "osteon/core/io.h"
#include "test_paths.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <set>
#include <vector>

namespace osteon {
namespace {

// A n_cols x n_rows grid with one vertex per cell at (col, row, height(col, row)) * spacing.
struct GridScan {
  Points3 V;
  RangeGrid grid;
};

template <typename Height>
GridScan planar_grid(int n_cols, int n_rows, Height height, double spacing_mm = 1.0) {
  GridScan scan;
  scan.V.resize(n_cols * n_rows, 3);
  scan.grid.n_cols = n_cols;
  scan.grid.n_rows = n_rows;
  for (int r = 0; r < n_rows; ++r) {
    for (int c = 0; c < n_cols; ++c) {
      const int i = r * n_cols + c;
      scan.V.row(i) << c * spacing_mm, r * spacing_mm, height(c, r);
      scan.grid.vertex_of_cell.push_back(i);
    }
  }
  return scan;
}

Eigen::Vector3d face_normal(const TriMesh& mesh, Eigen::Index f) {
  const Eigen::Vector3d a = mesh.V.row(mesh.F(f, 0)).transpose();
  const Eigen::Vector3d b = mesh.V.row(mesh.F(f, 1)).transpose();
  const Eigen::Vector3d c = mesh.V.row(mesh.F(f, 2)).transpose();
  return (b - a).cross(c - a);
}

TEST(RangeGrid, FullGridGivesTwoTrianglesPerBlockFacingTheScanner) {
  const GridScan scan = planar_grid(4, 3, [](int, int) { return 0.0; });
  for (const Eigen::Vector3d& toward : {Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(0, 0, -3)}) {
    RangeGridMeshOptions options;
    options.toward_scanner = toward;
    const TriMesh mesh = triangulate_range_grid(scan.V, scan.grid, options);
    EXPECT_EQ(mesh.F.rows(), 2 * 3 * 2);
    EXPECT_EQ(mesh.V, scan.V);
    for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
      EXPECT_GT(face_normal(mesh, f).dot(toward), 0.0) << "face " << f;
      EXPECT_NEAR(face_normal(mesh, f).norm(), 1.0, 1e-12);  // unit squares split in halves
    }
    for (Eigen::Index v = 0; v < mesh.N.rows(); ++v) {
      EXPECT_NEAR((mesh.N.row(v).transpose() - toward.normalized()).norm(), 0.0, 1e-12) << "vertex " << v;
    }
  }
}

TEST(RangeGrid, SplitsAlongTheShorterDiagonal) {
  // One 2x2 block whose b-d diagonal is much shorter than a-e: cells (0,0)=a, (0,1)=b, (1,0)=d, (1,1)=e.
  Points3 V(4, 3);
  V << 0, 0, 0,  // a
      1, 0.2, 0,  // b
      0.2, 1, 0,  // d
      2, 2, 0;    // e
  RangeGrid grid{2, 2, {0, 1, 2, 3}};
  RangeGridMeshOptions options;
  options.max_edge_mm = 10.0;
  TriMesh mesh = triangulate_range_grid(V, grid, options);
  ASSERT_EQ(mesh.F.rows(), 2);
  auto has_edge = [&](int p, int q) {
    for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
      std::set<int> corners{mesh.F(f, 0), mesh.F(f, 1), mesh.F(f, 2)};
      if (corners.count(p) && corners.count(q)) return true;
    }
    return false;
  };
  EXPECT_TRUE(has_edge(1, 2));   // b-d: length 1.13
  EXPECT_FALSE(has_edge(0, 3));  // a-e: length 2.83
  // Mirror the block: now a-e is the shorter one.
  V.row(3) << 0.7, 0.7, 0;
  mesh = triangulate_range_grid(V, grid, options);
  ASSERT_EQ(mesh.F.rows(), 2);
  EXPECT_TRUE(has_edge(0, 3));
  EXPECT_FALSE(has_edge(1, 2));
}

TEST(RangeGrid, ThreeFilledCellsGiveOneTriangleAndLoneVerticesFaceTheScanner) {
  GridScan scan = planar_grid(3, 2, [](int, int) { return 0.0; });
  // Cells: row 0 = 0 1 2, row 1 = 3 4 5. Empty cell 4: block (0,0) keeps 0,1,3 and block (0,1)
  // keeps 1,2,5; empty cell 2 too: the second block has two cells and gives nothing.
  scan.grid.vertex_of_cell[4] = -1;
  scan.grid.vertex_of_cell[2] = -1;
  RangeGridMeshOptions options;
  options.toward_scanner = {0, 0, 2};
  const TriMesh mesh = triangulate_range_grid(scan.V, scan.grid, options);
  ASSERT_EQ(mesh.F.rows(), 1);
  std::set<int> corners{mesh.F(0, 0), mesh.F(0, 1), mesh.F(0, 2)};
  EXPECT_EQ(corners, (std::set<int>{0, 1, 3}));
  // Vertices 2, 4 and 5 are in no triangle: kept, with the (unit) scanner direction.
  EXPECT_EQ(mesh.V.rows(), 6);
  for (int v : {2, 4, 5}) EXPECT_EQ(mesh.N.row(v), Eigen::RowVector3d(0, 0, 1)) << v;
}

TEST(RangeGrid, LongEdgesAcrossDepthJumpsAreNotJoined) {
  // A 5x5 plane with one cell pushed 50 mm away from the scanner: a silhouette.
  GridScan scan = planar_grid(5, 5, [](int c, int r) { return (c == 2 && r == 2) ? -50.0 : 0.0; });
  const TriMesh mesh = triangulate_range_grid(scan.V, scan.grid);
  const int jumped = 2 * 5 + 2;
  // Each of the 4 blocks around the cell is split along the diagonal that avoids it (the other
  // one is ~50 mm long) and loses the one triangle that touches it...
  EXPECT_EQ(mesh.F.rows(), 2 * 16 - 4);
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
    for (int k = 0; k < 3; ++k) EXPECT_NE(mesh.F(f, k), jumped);
  }
  // ...unless the limit is raised explicitly.
  RangeGridMeshOptions options;
  options.max_edge_mm = 100.0;
  EXPECT_EQ(triangulate_range_grid(scan.V, scan.grid, options).F.rows(), 2 * 16);
  // The default limit follows the sampling: the same scan in metres drops the same triangles
  // (the faces themselves may differ: flat blocks tie between their diagonals, and rounding
  // in metres breaks the ties differently).
  const Points3 metres = scan.V / 1000.0;
  const TriMesh in_metres = triangulate_range_grid(metres, scan.grid);
  EXPECT_EQ(in_metres.F.rows(), mesh.F.rows());
  EXPECT_FALSE((in_metres.F.array() == jumped).any());
}

TEST(RangeGrid, VertexNormalsAreAreaWeighted) {
  // A roof: vertex 1 (top middle) is shared by a big tilted triangle and a small flat one.
  Points3 V(6, 3);
  V << 0, 0, 0,  //
      1, 0, 0,    //
      2, 0, 0,    //
      0, 1, 1,    // row 1: cell (1,0) raised, cell (1,1) empty
      9, 9, 9,    // unused
      2, 1, 0;
  RangeGrid grid{3, 2, {0, 1, 2, 3, -1, 5}};
  RangeGridMeshOptions options;
  options.max_edge_mm = 10.0;
  const TriMesh mesh = triangulate_range_grid(V, grid, options);
  ASSERT_EQ(mesh.F.rows(), 2);
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (Eigen::Index f = 0; f < 2; ++f) sum += face_normal(mesh, f);  // both triangles contain vertex 1
  for (Eigen::Index f = 0; f < 2; ++f) {
    ASSERT_TRUE(mesh.F(f, 0) == 1 || mesh.F(f, 1) == 1 || mesh.F(f, 2) == 1);
  }
  EXPECT_NEAR((mesh.N.row(1).transpose() - sum.normalized()).norm(), 0.0, 1e-12);
  // Not the plain average of unit normals, which would differ here.
  const Eigen::Vector3d average =
      (face_normal(mesh, 0).normalized() + face_normal(mesh, 1).normalized()).normalized();
  EXPECT_GT((mesh.N.row(1).transpose() - average).norm(), 1e-3);
  EXPECT_EQ(mesh.N.row(4), Eigen::RowVector3d(0, 0, 1));
}

TEST(RangeGrid, RejectsInconsistentInput) {
  const GridScan scan = planar_grid(2, 2, [](int, int) { return 0.0; });
  RangeGrid bad = scan.grid;
  bad.vertex_of_cell[3] = 4;
  EXPECT_THROW(triangulate_range_grid(scan.V, bad), InvalidInput);
  bad = scan.grid;
  bad.vertex_of_cell.pop_back();
  EXPECT_THROW(triangulate_range_grid(scan.V, bad), InvalidInput);
  RangeGridMeshOptions options;
  options.toward_scanner = Eigen::Vector3d::Zero();
  EXPECT_THROW(triangulate_range_grid(scan.V, scan.grid, options), InvalidInput);
  options = {};
  options.max_edge_mm = -1;
  EXPECT_THROW(triangulate_range_grid(scan.V, scan.grid, options), InvalidInput);
  Points3 nan_vertices = scan.V;
  nan_vertices(0, 0) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(triangulate_range_grid(nan_vertices, scan.grid), InvalidInput);
  // Empty grids are fine: nothing to join.
  EXPECT_EQ(triangulate_range_grid(Points3(0, 3), RangeGrid{}).F.rows(), 0);
}

// Area-weighted vertex normals of a mesh (for the reference surface).
Points3 vertex_normals(const TriMesh& mesh) {
  Points3 N = Points3::Zero(mesh.V.rows(), 3);
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
    const Eigen::RowVector3d n = face_normal(mesh, f).transpose();
    for (int k = 0; k < 3; ++k) N.row(mesh.F(f, k)) += n;
  }
  N.rowwise().normalize();
  return N;
}

// The claim in range_grid.h ("the scanner lies toward +z") checked on real data: bun000 has the
// identity pose in bun.conf, so its normals must agree with the outward normals of the
// Stanford reference surface at the same places.
TEST(RangeGrid, BunnyScanNormalsAgreeWithTheReferenceSurface) {
  OSTEON_REQUIRE_SHARED_DATA(scan_path, "scans/stanford_bunny/bun000.ply");
  OSTEON_REQUIRE_SHARED_DATA(reference_path, "scans/stanford_bunny/bun_zipper.ply");
  const GeometryData scan = read_geometry(scan_path);  // metres, as in the file
  ASSERT_TRUE(scan.range_grid);
  const TriMesh mesh = triangulate_range_grid(scan.mesh.V, *scan.range_grid);
  // About two triangles per point on a well-filled range image.
  EXPECT_GT(mesh.F.rows(), 70000);
  EXPECT_LT(mesh.F.rows(), 2 * scan.mesh.V.rows());

  const TriMesh reference = read_mesh(reference_path);
  // The reference is outward-oriented: its signed volume is positive (it has 5 small holes,
  // which barely change the sum).
  double volume = 0;
  for (Eigen::Index f = 0; f < reference.F.rows(); ++f) {
    const Eigen::Vector3d a = reference.V.row(reference.F(f, 0)).transpose();
    const Eigen::Vector3d b = reference.V.row(reference.F(f, 1)).transpose();
    const Eigen::Vector3d c = reference.V.row(reference.F(f, 2)).transpose();
    volume += a.dot(b.cross(c)) / 6.0;
  }
  ASSERT_GT(volume, 0.0);
  const Points3 reference_normals = vertex_normals(reference);

  // Every 10th scan vertex against its nearest reference vertex (brute force: 4k x 36k).
  int compared = 0, agreeing = 0;
  for (Eigen::Index i = 0; i < mesh.V.rows(); i += 10) {
    Eigen::Index nearest = 0;
    const double d_sq = (reference.V.rowwise() - mesh.V.row(i)).rowwise().squaredNorm().minCoeff(&nearest);
    if (d_sq > 1e-6) continue;  // farther than 1 mm: not the same place
    ++compared;
    if (mesh.N.row(i).dot(reference_normals.row(nearest)) > 0) ++agreeing;
  }
  ASSERT_GT(compared, 3000);
  // Measured: 3885 of 3985 (97.5%) agree; the rest are at creases and silhouettes, where the
  // nearest reference vertex can lie on the other side of a thin part (the ears). With the
  // opposite scanner direction every normal flips, and 2.5% would agree.
  EXPECT_GT(static_cast<double>(agreeing) / compared, 0.9) << agreeing << " of " << compared;
  RecordProperty("normals_agreeing", std::to_string(agreeing) + " of " + std::to_string(compared));
}

}  // namespace
}  // namespace osteon
