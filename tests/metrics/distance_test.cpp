// point_to_surface: per-point values, selections, cut-off, signs and diagnostics.
#include "osteon/metrics/distance.h"

#include "osteon/core/error.h"
#include "osteon/core/rng.h"
#include "osteon/sim/analytic_shapes.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

namespace osteon::metrics {
namespace {

bool has_diagnostic(const PointToSurfaceResult& r, const std::string& code) {
  return std::any_of(r.diagnostics.begin(), r.diagnostics.end(), [&](const Diagnostic& d) { return d.code == code; });
}

const Diagnostic* find_diagnostic(const PointToSurfaceResult& r, const std::string& code) {
  for (const Diagnostic& d : r.diagnostics) {
    if (d.code == code) return &d;
  }
  return nullptr;
}

// Points around the sphere of radius 10: radial noise of 0.05 mm, plus a few far ones.
Points3 sphere_scan(int n, std::uint64_t seed) {
  Points3 P(n, 3);
  for (int i = 0; i < n; ++i) {
    Rng rng = rng_for(seed, static_cast<std::uint64_t>(i));
    const Eigen::Vector3d dir = Eigen::Vector3d(rng.normal(), rng.normal(), rng.normal()).normalized();
    const double radius = (i % 100 == 0) ? 10.0 + rng.uniform(2, 5) : 10.0 + 0.05 * rng.normal();
    P.row(i) = radius * dir;
  }
  return P;
}

TriMesh plane_grid(int n, double spacing_mm) {
  TriMesh mesh;
  mesh.V.resize((n + 1) * (n + 1), 3);
  for (int j = 0; j <= n; ++j) {
    for (int i = 0; i <= n; ++i) mesh.V.row(j * (n + 1) + i) << i * spacing_mm, j * spacing_mm, 0;
  }
  mesh.F.resize(2 * n * n, 3);
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) {
      const int v = j * (n + 1) + i;
      mesh.F.row(2 * (j * n + i)) << v, v + 1, v + n + 2;
      mesh.F.row(2 * (j * n + i) + 1) << v, v + n + 2, v + n + 1;
    }
  }
  return mesh;
}

TEST(PointToSurface, FlatGridOffsetGivesExactDistance) {
  const TriMesh grid = plane_grid(20, 0.5);
  Rng rng(1);
  Points3 P(500, 3);
  Eigen::VectorXd offset(500);
  for (int i = 0; i < 500; ++i) {
    offset[i] = rng.uniform(-2, 2);
    P.row(i) << rng.uniform(0, 10), rng.uniform(0, 10), offset[i];
  }
  PointToSurfaceOptions options;
  options.sign = SignMode::Always;  // the grid is open: signs only where the closest point is inside
  const PointToSurfaceResult r = point_to_surface(P, grid, options);
  EXPECT_FALSE(r.mesh_closed);
  for (int i = 0; i < 500; ++i) {
    EXPECT_NEAR(r.distance_mm[i], std::abs(offset[i]), 1e-15 * (1 + std::abs(offset[i]))) << i;
    if (r.sign_status[static_cast<std::size_t>(i)] == SignStatus::Defined) {
      EXPECT_EQ(r.signed_distance_mm[i] > 0, offset[i] > 0) << i;
    }
  }
}

TEST(PointToSurface, ClosedMeshStatisticsAreThoseOfTheDistances) {
  const TriMesh mesh = sim::make_icosphere(10, 5);
  const Points3 P = sphere_scan(20000, 2);
  const PointToSurfaceResult r = point_to_surface(P, mesh);
  EXPECT_TRUE(r.mesh_closed);
  ASSERT_TRUE(r.signed_computed);
  EXPECT_EQ(r.n_sign_undefined, 0);
  EXPECT_EQ(r.distance_mm.size(), P.rows());
  EXPECT_EQ(r.face.size(), P.rows());
  EXPECT_EQ(r.barycentric.rows(), P.rows());
  EXPECT_EQ(r.closest_mm.rows(), 0);  // not requested
  // The summary is distance_statistics of exactly these values (one definition, statistics.h).
  const DistanceStatistics expected = distance_statistics(r.distance_mm, &r.signed_distance_mm);
  EXPECT_EQ(r.statistics.summary.count, 20000);
  EXPECT_EQ(r.statistics.summary.mean, expected.summary.mean);
  EXPECT_EQ(r.statistics.summary.p95, expected.summary.p95);
  EXPECT_EQ(r.statistics.summary.max, expected.summary.max);
  ASSERT_TRUE(r.statistics.mean_signed_mm.has_value());
  EXPECT_EQ(*r.statistics.mean_signed_mm, *expected.mean_signed_mm);
  EXPECT_EQ(r.statistics.n_signed, 20000);
  // Far points (1%) are outside: the bias is positive and about 3.5 mm * 1% plus the mesh's
  // inward chord error (the icosphere lies inside the sphere by up to ~0.005 mm here).
  EXPECT_GT(*r.statistics.mean_signed_mm, 0.02);
  EXPECT_LT(*r.statistics.mean_signed_mm, 0.06);
  EXPECT_TRUE(r.diagnostics.empty());

  // A prebuilt index gives identical results.
  const SurfaceIndex index(mesh);
  const PointToSurfaceResult again = point_to_surface(P, index);
  EXPECT_EQ(again.distance_mm, r.distance_mm);
  EXPECT_EQ(again.face, r.face);
  EXPECT_EQ(again.timings.index_build_s, 0);
}

TEST(PointToSurface, InwardOrientedMeshKeepsPositiveOutside) {
  // Every face flipped: the faces point into the sphere. Signs are taken relative to the
  // enclosed volume, so they equal the outward mesh's, with a diagnostic.
  const TriMesh outward = sim::make_icosphere(10, 4);
  TriMesh inward = outward;
  inward.F.col(1).swap(inward.F.col(2));
  const Points3 P = sphere_scan(5000, 4);
  const PointToSurfaceResult a = point_to_surface(P, outward);
  const PointToSurfaceResult b = point_to_surface(P, inward);
  EXPECT_FALSE(SurfaceIndex(outward).is_inward());
  EXPECT_TRUE(SurfaceIndex(inward).is_inward());
  ASSERT_TRUE(b.signed_computed);
  // Equal up to rounding: the flipped corner order changes the internal vertex numbering, and
  // with it the canonical order of each triangle's arithmetic.
  ASSERT_EQ(b.signed_distance_mm.size(), P.rows());
  for (Eigen::Index i = 0; i < P.rows(); ++i) {
    EXPECT_NEAR(b.distance_mm[i], a.distance_mm[i], 1e-12) << i;
    EXPECT_NEAR(b.signed_distance_mm[i], a.signed_distance_mm[i], 1e-12) << i;
  }
  EXPECT_EQ(b.n_sign_undefined, 0);
  EXPECT_GT(*b.statistics.mean_signed_mm, 0.02);  // the far points are outside
  EXPECT_FALSE(has_diagnostic(a, "distance.inward_orientation"));
  const Diagnostic* d = find_diagnostic(b, "distance.inward_orientation");
  ASSERT_NE(d, nullptr);
  EXPECT_NE(d->message.find("point into"), std::string::npos);
  // An open mesh has no enclosed volume: never "inward".
  EXPECT_FALSE(SurfaceIndex(plane_grid(4, 1.0)).is_inward());
}

TEST(PointToSurface, CutOffIsReportedNotSilent) {
  const Points3 P = sphere_scan(10000, 3);
  PointToSurfaceOptions options;
  options.statistics.max_distance_mm = 1.0;
  const PointToSurfaceResult r = point_to_surface(P, sim::make_icosphere(10, 4), options);
  EXPECT_EQ(r.statistics.n_excluded, 100);  // the 1% pushed 2-5 mm out
  EXPECT_EQ(r.statistics.summary.count, 9900);
  EXPECT_LE(r.statistics.summary.max, 1.0);
  ASSERT_TRUE(has_diagnostic(r, "distance.cut_off"));
  EXPECT_NE(find_diagnostic(r, "distance.cut_off")->message.find("100 points"), std::string::npos);
}

TEST(PointToSurface, PointAndFaceSelections) {
  const TriMesh mesh = sim::make_icosphere(10, 3);
  const Points3 P = sphere_scan(5000, 4);
  const PointToSurfaceResult all = point_to_surface(P, mesh);

  PointToSurfaceOptions options;
  options.points.restrict_to = std::vector<std::int64_t>{};
  for (std::int64_t i = 0; i < 3000; ++i) options.points.restrict_to->push_back(i);
  options.points.exclude = {0, 1, 2, 2};  // repeats are fine
  // Exclude the faces of the northern cap (a "damaged region").
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
    const double z = (mesh.V(mesh.F(f, 0), 2) + mesh.V(mesh.F(f, 1), 2) + mesh.V(mesh.F(f, 2), 2)) / 3;
    if (z > 7) options.faces.exclude.push_back(f);
  }
  const PointToSurfaceResult r = point_to_surface(P, mesh, options);
  EXPECT_EQ(r.n_deselected_points, 5000 - 2997);
  std::int64_t by_face = 0, kept = 0;
  Eigen::VectorXd kept_values(5000);
  for (std::int64_t i = 0; i < 5000; ++i) {
    // Per-point values do not depend on the selection: the surface is not cut.
    ASSERT_EQ(r.distance_mm[i], all.distance_mm[i]);
    ASSERT_EQ(r.face[i], all.face[i]);
    const bool selected_point = i >= 3 && i < 3000;
    const bool face_excluded = std::find(options.faces.exclude.begin(), options.faces.exclude.end(), r.face[i]) !=
                               options.faces.exclude.end();
    if (selected_point && face_excluded) ++by_face;
    const bool included = selected_point && !face_excluded;
    ASSERT_EQ(r.included[static_cast<std::size_t>(i)], included) << i;
    if (included) kept_values[kept++] = r.distance_mm[i];
  }
  EXPECT_GT(by_face, 50);
  EXPECT_EQ(r.n_deselected_by_face, by_face);
  EXPECT_EQ(r.statistics.summary.count, kept);
  const ValueSummary expected = summarize(kept_values.head(kept));
  EXPECT_EQ(r.statistics.summary.mean, expected.mean);
  EXPECT_EQ(r.statistics.summary.median, expected.median);
  EXPECT_TRUE(has_diagnostic(r, "distance.deselected"));

  PointToSurfaceOptions bad;
  bad.faces.exclude = {mesh.F.rows()};
  try {
    (void)point_to_surface(P, mesh, bad);
    FAIL() << "out-of-range face accepted";
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("faces.exclude"), std::string::npos) << e.what();
  }
  PointToSurfaceOptions bad_point;
  bad_point.points.restrict_to = std::vector<std::int64_t>{-1};
  EXPECT_THROW((void)point_to_surface(P, mesh, bad_point), InvalidInput);
}

TriMesh hemisphere() {
  const TriMesh sphere = sim::make_icosphere(10, 3);
  TriMesh cap;
  cap.V = sphere.V;
  std::vector<Eigen::Index> keep;
  for (Eigen::Index f = 0; f < sphere.F.rows(); ++f) {
    if (sphere.V(sphere.F(f, 0), 2) + sphere.V(sphere.F(f, 1), 2) + sphere.V(sphere.F(f, 2), 2) > 0) keep.push_back(f);
  }
  cap.F.resize(static_cast<Eigen::Index>(keep.size()), 3);
  for (std::size_t i = 0; i < keep.size(); ++i) cap.F.row(static_cast<Eigen::Index>(i)) = sphere.F.row(keep[i]);
  return cap;
}

TEST(PointToSurface, OpenMeshDiagnosedAndSignUndefinedWhereItIs) {
  const TriMesh cap = hemisphere();
  const Points3 P = sphere_scan(4000, 5);
  const PointToSurfaceResult unsigned_only = point_to_surface(P, cap);
  EXPECT_FALSE(unsigned_only.mesh_closed);
  EXPECT_FALSE(unsigned_only.signed_computed);
  EXPECT_EQ(unsigned_only.signed_distance_mm.size(), 0);
  EXPECT_FALSE(unsigned_only.statistics.mean_signed_mm.has_value());
  EXPECT_TRUE(has_diagnostic(unsigned_only, "distance.open_mesh"));

  PointToSurfaceOptions options;
  options.sign = SignMode::Always;
  const PointToSurfaceResult r = point_to_surface(P, cap, options);
  ASSERT_TRUE(r.signed_computed);
  // The truth for the sign is the closed polyhedron the cap was cut from, not the round sphere:
  // at this resolution the chords sag 0.07 mm inside the sphere, more than the scan noise.
  const PointToSurfaceResult closed = point_to_surface(P, sim::make_icosphere(10, 3));
  ASSERT_TRUE(closed.signed_computed);
  std::int64_t nan_count = 0, southern = 0;
  for (Eigen::Index i = 0; i < P.rows(); ++i) {
    const bool nan = std::isnan(r.signed_distance_mm[i]);
    nan_count += nan;
    EXPECT_EQ(nan, r.sign_status[static_cast<std::size_t>(i)] != SignStatus::Defined);
    // Points well below the rim are closest to the boundary: their sign is undefined.
    if (P(i, 2) < -3) {
      ++southern;
      EXPECT_TRUE(nan) << i;
    }
    // Points over the cap interior, away from the rim, have a sign.
    if (P(i, 2) > 5 && !nan) {
      EXPECT_EQ(r.signed_distance_mm[i] > 0, closed.signed_distance_mm[i] > 0) << i;
      EXPECT_NEAR(r.signed_distance_mm[i], closed.signed_distance_mm[i], 1e-12) << i;
    }
  }
  EXPECT_GT(southern, 1000);
  EXPECT_EQ(r.n_sign_undefined, nan_count);
  EXPECT_EQ(r.statistics.n_signed, P.rows() - nan_count);  // NaN signs left out of the bias only
  EXPECT_EQ(r.statistics.summary.count, P.rows());
  const Diagnostic* d = find_diagnostic(r, "distance.sign_undefined.boundary");
  ASSERT_NE(d, nullptr);
  EXPECT_NE(d->message.find("sign undefined for " + std::to_string(nan_count) + " of 4000"), std::string::npos)
      << d->message;
}

TEST(PointToSurface, BadInputIsInvalidInput) {
  const TriMesh mesh = sim::make_icosphere(10, 1);
  Points3 P = Points3::Zero(3, 3);
  P(1, 2) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW((void)point_to_surface(P, mesh), InvalidInput);
  EXPECT_THROW((void)point_to_surface(Points3::Zero(3, 3), TriMesh{}), InvalidInput);
  // No points: empty statistics, not an error.
  const PointToSurfaceResult none = point_to_surface(Points3(0, 3), mesh);
  EXPECT_EQ(none.statistics.summary.count, 0);
}

}  // namespace
}  // namespace osteon::metrics
