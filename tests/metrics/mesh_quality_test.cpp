#include "osteon/metrics/mesh_quality.h"

#include "measure_support.h"
#include "test_paths.h"

#include "osteon/core/error.h"
#include "osteon/core/io.h"
#include "osteon/sim/analytic_shapes.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numeric>
#include <string>

namespace osteon::metrics {
namespace {

TriMesh triangle(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  TriMesh m;
  m.V.resize(3, 3);
  m.V.row(0) = a.transpose();
  m.V.row(1) = b.transpose();
  m.V.row(2) = c.transpose();
  m.F.resize(1, 3);
  m.F << 0, 1, 2;
  return m;
}

MeshQuality quality_without_intersections(const TriMesh& mesh) {
  MeshQualityOptions options;
  options.check_self_intersections = false;
  return mesh_quality(mesh, options);
}

TEST(MeshQuality, EquilateralAndRightTrianglesHaveTheirTextbookValues) {
  const MeshQuality eq = quality_without_intersections(
      triangle({0, 0, 0}, {2, 0, 0}, {1, std::sqrt(3.0), 0}));
  EXPECT_NEAR(eq.angles_deg.min, 60, 1e-12);
  EXPECT_NEAR(eq.angles_deg.max, 60, 1e-12);
  EXPECT_NEAR(eq.radius_ratio.max, 1, 1e-12);
  EXPECT_NEAR(eq.edge_altitude_ratio.max, 2 / std::sqrt(3.0), 1e-12);
  EXPECT_EQ(eq.angle_histogram.counts[6], 3);  // [60, 70) with 18 bins of 10 deg
  EXPECT_EQ(eq.n_slivers, 0);

  // Legs 1: R = sqrt(2)/2, r = (2 - sqrt(2))/2, so R/(2r) = (1 + sqrt(2))/2; longest edge
  // sqrt(2) over the altitude onto it sqrt(2)/2 = 2.
  const MeshQuality right = quality_without_intersections(triangle({0, 0, 0}, {1, 0, 0}, {0, 1, 0}));
  EXPECT_NEAR(right.radius_ratio.max, (1 + std::sqrt(2.0)) / 2, 1e-12);
  EXPECT_NEAR(right.edge_altitude_ratio.max, 2, 1e-12);
  EXPECT_NEAR(right.min_angle_deg.max, 45, 1e-12);
  EXPECT_NEAR(right.max_angle_deg.max, 90, 1e-12);
  EXPECT_EQ(right.angle_histogram.counts[4] + right.angle_histogram.counts[9], 3);  // 45, 45 | 90 -> [90,100)
}

TEST(MeshQuality, NeedlesCapsAndZeroAreaFacesAreSlivers) {
  TriMesh m;
  m.V.resize(12, 3);
  m.V << 0, 0, 0, 10, 0, 0, 10, 0.5, 0,   // needle: smallest angle atan(0.05) = 2.9 deg
      0, 0, 1, 10, 0, 1, 5, 0.2, 1,        // cap: largest angle 175 deg
      0, 0, 2, 1, 0, 2, 2, 0, 2,           // collinear: zero area
      0, 0, 3, 1, 0, 3, 0.5, 0.8, 3;       // fine
  m.F.resize(4, 3);
  m.F << 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11;
  const MeshQuality q = quality_without_intersections(m);
  EXPECT_EQ(q.n_faces_measured, 4);
  EXPECT_EQ(q.n_needles, 3);  // the cap and the collinear face have tiny angles too
  EXPECT_EQ(q.n_caps, 2);     // the collinear face has a 180 deg angle
  EXPECT_EQ(q.n_zero_area_faces, 1);
  EXPECT_EQ(q.n_slivers, 3);
  EXPECT_EQ(q.radius_ratio.count, 3);  // the zero-area face has no finite ratio
  EXPECT_NEAR(q.angles_deg.max, 180, 1e-9);
  EXPECT_EQ(std::accumulate(q.angle_histogram.counts.begin(), q.angle_histogram.counts.end(), std::int64_t{0}), 12);
  ASSERT_FALSE(q.diagnostics.empty());
}

TEST(MeshQuality, EdgeLengthsCountEachEdgeOnceAndTopologyIsCore) {
  const MeshQuality q = quality_without_intersections(test::make_box(1, 1, 1));
  EXPECT_EQ(q.edge_length_mm.count, 18);  // 12 box edges + 6 face diagonals
  EXPECT_NEAR(q.edge_length_mm.min, 1, 1e-15);
  EXPECT_NEAR(q.edge_length_mm.max, std::sqrt(2.0), 1e-15);
  EXPECT_EQ(q.topology.n_edges, 18);
  EXPECT_TRUE(q.topology.is_closed);
  EXPECT_EQ(q.topology.genus, 0);
  EXPECT_NEAR(q.angles_deg.median, 45, 1e-12);
}

TEST(MeshQuality, IcosphereIsWellShaped) {
  const MeshQuality q = mesh_quality(sim::make_icosphere(10, 4));
  EXPECT_GT(q.min_angle_deg.min, 50);
  EXPECT_LT(q.radius_ratio.max, 1.1);
  EXPECT_EQ(q.n_slivers, 0);
  ASSERT_TRUE(q.self_intersections_checked);
  EXPECT_EQ(q.self_intersections.n_intersecting_pairs, 0);
  EXPECT_TRUE(q.diagnostics.empty());
}

TEST(MeshQuality, BadOptionsThrowNamingTheOption) {
  MeshQualityOptions options;
  options.sliver_min_angle_deg = 70;
  try {
    mesh_quality(test::make_box(1, 1, 1), options);
    FAIL();
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("sliver_min_angle_deg must be in (0, 60), got 70"), std::string::npos);
  }
  options = {};
  options.angle_histogram_bins = 0;
  EXPECT_THROW(mesh_quality(test::make_box(1, 1, 1), options), InvalidInput);
  SelfIntersectionOptions si;
  si.max_listed_pairs = -1;
  EXPECT_THROW(self_intersections(test::make_box(1, 1, 1), si), InvalidInput);
}

TEST(SelfIntersections, InterpenetratingIcospheresIntersectCleanOnesDoNot) {
  const TriMesh a = sim::make_icosphere(10, 3);
  EXPECT_EQ(self_intersections(a).n_intersecting_pairs, 0);
  // Two disjoint spheres: still clean.
  const TriMesh apart = test::merged(a, test::transformed(a, Eigen::Matrix3d::Identity(), Eigen::Vector3d(25, 0, 0)));
  EXPECT_EQ(self_intersections(apart).n_intersecting_pairs, 0);
  // Overlapping by 5 mm: the faces near the intersection circle of the two spheres cross.
  const TriMesh b = test::transformed(a, test::generic_rotation(), Eigen::Vector3d(15, 0, 0));
  SelfIntersectionOptions options;
  options.max_listed_pairs = 10;
  const SelfIntersections s = self_intersections(test::merged(a, b), options);
  EXPECT_GT(s.n_intersecting_pairs, 20);
  EXPECT_EQ(s.pairs.size(), 10u);
  const auto n_a = static_cast<std::int32_t>(a.F.rows());
  for (const auto& p : s.pairs) {
    EXPECT_LT(p[0], n_a);  // one face of each sphere, in (f, g) order
    EXPECT_GE(p[1], n_a);
  }
  EXPECT_TRUE(std::is_sorted(s.pairs.begin(), s.pairs.end()));
  EXPECT_LE(s.n_faces_involved, 2 * s.n_intersecting_pairs);
  EXPECT_GT(s.n_faces_involved, 20);
}

// Non-manifold and inconsistently oriented meshes can be tested too: a back-to-back copy of one
// face overlaps it (one pair) and merely touches its neighbours (no pair).
TEST(SelfIntersections, BackToBackDuplicateIsOnePairAndFlippedFacesAreFine) {
  TriMesh mesh = sim::make_icosphere(10, 2);
  const auto n_f = static_cast<std::int32_t>(mesh.F.rows());
  mesh.F.conservativeResize(n_f + 1, 3);
  mesh.F.row(n_f) << mesh.F(7, 0), mesh.F(7, 2), mesh.F(7, 1);
  const SelfIntersections s = self_intersections(mesh);
  EXPECT_EQ(s.n_intersecting_pairs, 1);
  ASSERT_EQ(s.pairs.size(), 1u);
  EXPECT_EQ(s.pairs[0][0], 7);
  EXPECT_EQ(s.pairs[0][1], n_f);

  TriMesh inconsistent = sim::make_icosphere(10, 2);
  for (Eigen::Index f = 0; f < inconsistent.F.rows(); f += 3) std::swap(inconsistent.F(f, 1), inconsistent.F(f, 2));
  EXPECT_EQ(self_intersections(inconsistent).n_intersecting_pairs, 0);

  TriMesh with_degenerate = sim::make_icosphere(10, 2);
  with_degenerate.F.conservativeResize(with_degenerate.F.rows() + 1, 3);
  with_degenerate.F.row(with_degenerate.F.rows() - 1) << 1, 1, 2;
  const SelfIntersections d = self_intersections(with_degenerate);
  EXPECT_EQ(d.n_intersecting_pairs, 0);
  EXPECT_EQ(d.n_degenerate_faces_skipped, 1);
}

TEST(SelfIntersections, BundledVhfBonesHaveNone) {
  for (const char* bone : {"tibia_L_VHF.ply", "fibula_L_VHF.ply", "talus_L_VHF.ply", "patella_L_VHF.ply"}) {
    const SelfIntersections s = self_intersections(read_mesh(test::fixture_path(std::string("bones/") + bone)));
    EXPECT_EQ(s.n_intersecting_pairs, 0) << bone;
    EXPECT_EQ(s.n_degenerate_faces_skipped, 0) << bone;
  }
}

TEST(SelfIntersections, AthensFemurDuplicatesOverlap) {
  OSTEON_REQUIRE_SHARED_DATA(path, "bones/femur_L_athens.ply");
  const TriMesh femur = read_mesh(path);
  const MeshQuality q = mesh_quality(femur);
  EXPECT_EQ(q.topology.n_non_manifold_edges, 2);
  EXPECT_EQ(q.topology.n_duplicate_faces, 2);
  // Each back-to-back pair of copies overlaps itself, and nothing else intersects: exactly the
  // two duplicate pairs (faces 1266/1309 on vertices 494, 612, 732 and 1796/1904 on 885, 922, 946).
  EXPECT_EQ(q.self_intersections.n_intersecting_pairs, 2);
  EXPECT_EQ(q.self_intersections.n_faces_involved, 4);
  ASSERT_EQ(q.self_intersections.pairs.size(), 2u);
  EXPECT_EQ(q.self_intersections.pairs[0], (std::array<std::int32_t, 2>{1266, 1309}));
  EXPECT_EQ(q.self_intersections.pairs[1], (std::array<std::int32_t, 2>{1796, 1904}));
}

}  // namespace
}  // namespace osteon::metrics
