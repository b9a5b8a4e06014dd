// Region masks (selection.h) in every metric of the metrics layer, against closed forms and
// against brute force on the submesh of the selected faces (docs/metrics.md, "Region masks").
#include "osteon/metrics/coverage.h"
#include "osteon/metrics/curvature.h"
#include "osteon/metrics/distance.h"
#include "osteon/metrics/mass_properties.h"
#include "osteon/metrics/mesh_deviation.h"
#include "osteon/metrics/mesh_quality.h"
#include "osteon/metrics/selection.h"
#include "osteon/metrics/surface_sampling.h"

#include "sampled_meshes.h"

#include "osteon/core/error.h"
#include "osteon/sim/analytic_shapes.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <string>
#include <vector>

namespace osteon::metrics {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Faces whose centroid satisfies `inside`.
std::vector<std::int64_t> faces_where(const TriMesh& m, const std::function<bool(const Eigen::Vector3d&)>& inside) {
  std::vector<std::int64_t> out;
  for (Eigen::Index f = 0; f < m.n_faces(); ++f) {
    const Eigen::Vector3d c = (m.V.row(m.F(f, 0)) + m.V.row(m.F(f, 1)) + m.V.row(m.F(f, 2))).transpose() / 3;
    if (inside(c)) out.push_back(f);
  }
  return out;
}

// The submesh of `faces` (ascending), vertices compacted in their original order, so that the
// lattice of every face and the "lower-index end" of every edge stay what they were.
TriMesh submesh(const TriMesh& m, const std::vector<std::int64_t>& faces) {
  std::vector<int> used(static_cast<std::size_t>(m.V.rows()), 0);
  for (const std::int64_t f : faces) {
    for (int k = 0; k < 3; ++k) used[static_cast<std::size_t>(m.F(f, k))] = 1;
  }
  std::vector<int> index(used.size(), -1);
  int n = 0;
  for (std::size_t v = 0; v < used.size(); ++v) {
    if (used[v]) index[v] = n++;
  }
  TriMesh out;
  out.V.resize(n, 3);
  for (std::size_t v = 0; v < used.size(); ++v) {
    if (used[v]) out.V.row(index[v]) = m.V.row(static_cast<Eigen::Index>(v));
  }
  out.F.resize(static_cast<Eigen::Index>(faces.size()), 3);
  for (std::size_t i = 0; i < faces.size(); ++i) {
    for (int k = 0; k < 3; ++k) out.F(static_cast<Eigen::Index>(i), k) = index[static_cast<std::size_t>(m.F(faces[i], k))];
  }
  return out;
}

IndexSelection only(const std::vector<std::int64_t>& faces) { return IndexSelection{faces, {}}; }

void expect_same_summary(const ValueSummary& a, const ValueSummary& b, double tol) {
  EXPECT_EQ(a.count, b.count);
  EXPECT_NEAR(a.total_weight, b.total_weight, tol * std::max(1.0, b.total_weight));
  EXPECT_NEAR(a.mean, b.mean, tol);
  EXPECT_NEAR(a.rms, b.rms, tol);
  EXPECT_NEAR(a.sd, b.sd, tol);
  EXPECT_NEAR(a.min, b.min, tol);
  EXPECT_NEAR(a.max, b.max, tol);
  EXPECT_NEAR(a.median, b.median, tol);
  EXPECT_NEAR(a.p95, b.p95, tol);
  EXPECT_NEAR(a.p99, b.p99, tol);
}

std::string message_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const InvalidInput& e) {
    return e.what();
  }
  return "(no InvalidInput thrown)";
}

// A spherical cap z > z0 of an icosphere: its area is the sum of the triangle areas inside, and
// close to Archimedes' 2 pi R h; the region and its complement add up to the whole.
TEST(RegionMasks, CapAreaMatchesFacesAndArchimedes) {
  const double r = 10, z0 = 4;
  const TriMesh sphere = sim::make_icosphere(r, 5);
  const std::vector<std::int64_t> cap = faces_where(sphere, [&](const Eigen::Vector3d& c) { return c.z() > z0; });
  double brute = 0;
  for (const std::int64_t f : cap) {
    const Eigen::Vector3d a = sphere.V.row(sphere.F(f, 0)), b = sphere.V.row(sphere.F(f, 1)), c = sphere.V.row(sphere.F(f, 2));
    brute += 0.5 * (b - a).cross(c - a).norm();
  }
  const double area = surface_area_mm2(sphere, only(cap));
  EXPECT_NEAR(area, brute, 1e-12 * brute);
  // The faces' edge is ragged by at most one edge length along the cap's rim (circumference
  // 2 pi sqrt(r^2 - z0^2)); the inscribed faces are smaller than the sphere by O(h^2).
  const double rim = 2 * kPi * std::sqrt(r * r - z0 * z0);
  EXPECT_NEAR(area, 2 * kPi * r * (r - z0), rim * test::longest_edge(sphere));
  EXPECT_NEAR(area, 2 * kPi * r * (r - z0), 0.02 * 2 * kPi * r * (r - z0));
  const double rest = surface_area_mm2(sphere, IndexSelection{std::nullopt, cap});
  EXPECT_NEAR(area + rest, surface_area_mm2(sphere), 1e-9);
  // Listed twice, counted once.
  std::vector<std::int64_t> twice = cap;
  twice.insert(twice.end(), cap.begin(), cap.end());
  EXPECT_NEAR(surface_area_mm2(sphere, only(twice)), area, 1e-12 * area);
  EXPECT_EQ(surface_area_mm2(sphere, only({})), 0.0);
}

TEST(RegionMasks, MassPropertiesRefusesAFaceSubset) {
  const TriMesh sphere = sim::make_icosphere(10, 2);
  MassPropertiesOptions options;
  options.faces = only({0, 1, 2});
  const std::string what = message_of([&] { mass_properties(sphere, options); });
  EXPECT_NE(what.find("MassPropertiesOptions::faces"), std::string::npos) << what;
  EXPECT_NE(what.find("surface_area_mm2(mesh, faces)"), std::string::npos) << what;
}

// Sampling a region of the mesh = sampling the submesh of its faces: same nodes, same weights.
TEST(RegionMasks, SampleSubsetEqualsTheSubmeshSampling) {
  const TriMesh sphere = sim::make_icosphere(10, 3);
  const std::vector<std::int64_t> cap = faces_where(sphere, [](const Eigen::Vector3d& c) { return c.z() > 3; });
  SurfaceSamplingOptions sampling;
  sampling.sample_spacing_mm = 0.6;
  const SurfaceSamples all = sample_surface(sphere, sampling);
  const SampleSubset subset = sample_subset(all, only(cap), "test");
  const SurfaceSamples own = sample_surface(submesh(sphere, cap), sampling);
  EXPECT_EQ(subset.n_selected, own.size());
  EXPECT_EQ(subset.n_faces, static_cast<std::int64_t>(cap.size()));
  EXPECT_NEAR(subset.area_mm2, own.area_mm2, 1e-9);
  EXPECT_NEAR(subset.area_mm2, surface_area_mm2(sphere, only(cap)), 1e-9);
  // Same multiset of (position, weight): compare sorted weights and the weighted centroid.
  std::vector<double> w_subset, w_own;
  Eigen::Vector3d c_subset = Eigen::Vector3d::Zero(), c_own = Eigen::Vector3d::Zero();
  for (Eigen::Index s = 0; s < all.size(); ++s) {
    if (!subset.selected[static_cast<std::size_t>(s)]) continue;
    w_subset.push_back(subset.weight_mm2[s]);
    c_subset += subset.weight_mm2[s] * all.P.row(s).transpose();
  }
  for (Eigen::Index s = 0; s < own.size(); ++s) {
    w_own.push_back(own.weight_mm2[s]);
    c_own += own.weight_mm2[s] * own.P.row(s).transpose();
  }
  std::sort(w_subset.begin(), w_subset.end());
  std::sort(w_own.begin(), w_own.end());
  ASSERT_EQ(w_subset.size(), w_own.size());
  for (std::size_t i = 0; i < w_own.size(); ++i) EXPECT_NEAR(w_subset[i], w_own[i], 1e-12);
  EXPECT_LT((c_subset - c_own).norm(), 1e-9);
}

// Deviation of a region of the reference `a`, a -> b, equals the deviation of the submesh of its
// faces sampled alone; b -> a counts the samples of b whose closest face of a is in the region.
TEST(RegionMasks, DeviationOfARegionEqualsTheSubmeshBruteForce) {
  const TriMesh a = sim::make_icosphere(10, 3);
  const TriMesh b = sim::make_ellipsoid(10.4, 10.1, 9.7, 3);
  const std::vector<std::int64_t> cap = faces_where(a, [](const Eigen::Vector3d& c) { return c.z() > 2 && c.x() > -3; });
  MeshDeviationOptions options;
  options.sampling.sample_spacing_mm = 0.6;
  options.signed_distance = true;
  options.a_faces = only(cap);
  const MeshDeviationResult masked = mesh_deviation(a, b, options);

  MeshDeviationOptions plain = options;
  plain.a_faces = {};
  const SurfaceIndex b_index(b);
  const SurfaceDeviation sub = surface_deviation(submesh(a, cap), b_index, plain);
  expect_same_summary(masked.a_to_b.statistics.summary, sub.statistics.summary, 1e-9);
  ASSERT_TRUE(masked.a_to_b.statistics.mean_signed_mm && sub.statistics.mean_signed_mm);
  EXPECT_NEAR(*masked.a_to_b.statistics.mean_signed_mm, *sub.statistics.mean_signed_mm, 1e-9);
  EXPECT_NEAR(masked.a_to_b.max_mm, sub.max_mm, 1e-12);
  EXPECT_NEAR(masked.a_to_b.area_mm2, sub.area_mm2, 1e-9);
  EXPECT_EQ(masked.a_to_b.n_included, sub.samples.size());

  // b -> a by hand: every sample of b, kept when its closest face of a is in the cap.
  const SurfaceIndex a_index(a);
  const SurfaceDeviation full = surface_deviation(b, a_index, plain);
  std::vector<bool> in_cap(static_cast<std::size_t>(a.n_faces()), false);
  for (const std::int64_t f : cap) in_cap[static_cast<std::size_t>(f)] = true;
  double sw = 0, swd = 0, swd2 = 0, max_d = 0;
  std::int64_t n = 0;
  for (Eigen::Index s = 0; s < full.samples.size(); ++s) {
    if (!in_cap[static_cast<std::size_t>(full.closest_face[s])]) continue;
    const double w = full.samples.weight_mm2[s], d = full.distance_mm[s];
    sw += w;
    swd += w * d;
    swd2 += w * d * d;
    max_d = std::max(max_d, d);
    ++n;
  }
  EXPECT_EQ(masked.b_to_a.n_included, n);
  EXPECT_NEAR(masked.b_to_a.statistics.summary.total_weight, sw, 1e-9);
  EXPECT_NEAR(masked.b_to_a.statistics.summary.mean, swd / sw, 1e-12);
  EXPECT_NEAR(masked.b_to_a.statistics.summary.rms, std::sqrt(swd2 / sw), 1e-12);
  EXPECT_NEAR(masked.b_to_a.max_mm, max_d, 1e-15);
  EXPECT_NEAR(masked.hausdorff_mm, std::max(sub.max_mm, max_d), 1e-12);
  // The region is a part of the surface: its area is the cap's, not the sphere's.
  EXPECT_LT(masked.a_to_b.area_mm2, 0.5 * full.area_mm2);
}

TEST(RegionMasks, CoverageOfARegionEqualsTheSubmeshBruteForce) {
  const TriMesh surface = sim::make_icosphere(10, 3);
  // A scan of the upper half only: the vertices of a finer sphere with z > 0.
  const TriMesh fine = sim::make_icosphere(10, 5);
  std::vector<int> rows;
  for (Eigen::Index v = 0; v < fine.V.rows(); ++v) {
    if (fine.V(v, 2) > 0) rows.push_back(static_cast<int>(v));
  }
  Points3 scan(static_cast<Eigen::Index>(rows.size()), 3);
  for (std::size_t i = 0; i < rows.size(); ++i) scan.row(static_cast<Eigen::Index>(i)) = fine.V.row(rows[i]);
  SurfaceToScanOptions options;
  options.sampling.sample_spacing_mm = 0.6;
  options.coverage_radii_mm = {0.5, 1.0};
  const std::vector<std::int64_t> top = faces_where(surface, [](const Eigen::Vector3d& c) { return c.z() > 3; });
  const std::vector<std::int64_t> bottom = faces_where(surface, [](const Eigen::Vector3d& c) { return c.z() < -3; });
  options.faces = only(top);
  const SurfaceToScanResult on_top = surface_to_scan(surface, scan, options);
  options.faces = only(bottom);
  const SurfaceToScanResult on_bottom = surface_to_scan(surface, scan, options);
  EXPECT_NEAR(on_top.coverage[0].covered_fraction, 1.0, 1e-12);
  EXPECT_NEAR(on_bottom.coverage[1].covered_fraction, 0.0, 1e-12);
  // Every scan point has z > 0, so a sample at height z < 0 is at least -z from all of them.
  double highest = -1e300;
  for (const std::int64_t f : bottom) {
    for (int k = 0; k < 3; ++k) highest = std::max(highest, surface.V(surface.F(f, k), 2));
  }
  ASSERT_LT(highest, 0);
  EXPECT_GE(on_bottom.statistics.summary.min, -highest - 1e-9);

  options.faces = {};
  const SurfaceToScanResult sub = surface_to_scan(submesh(surface, top), scan, options);
  expect_same_summary(on_top.statistics.summary, sub.statistics.summary, 1e-9);
  EXPECT_NEAR(on_top.max_mm, sub.max_mm, 1e-12);
  EXPECT_NEAR(on_top.area_mm2, sub.area_mm2, 1e-9);
  EXPECT_NEAR(on_top.coverage[0].covered_area_mm2, sub.coverage[0].covered_area_mm2, 1e-9);
  EXPECT_EQ(on_top.n_included, sub.samples.size());
  ASSERT_GE(on_top.farthest_sample, 0);
  EXPECT_TRUE(on_top.included[static_cast<std::size_t>(on_top.farthest_sample)]);
  EXPECT_EQ(on_top.sample_distance_mm[on_top.farthest_sample], on_top.max_mm);
}

// H = 1/r and K = 1/r^2 over a cap; the region's mixed-area pieces partition its area.
TEST(RegionMasks, CurvatureSummariesOverASphereCap) {
  const double r = 10;
  const TriMesh sphere = sim::make_icosphere(r, 5);
  const std::vector<std::int64_t> cap = faces_where(sphere, [](const Eigen::Vector3d& c) { return c.z() > 5; });
  CurvatureOptions options;
  options.faces = only(cap);
  const CurvatureResult c = vertex_curvature(sphere, options);
  const double area = surface_area_mm2(sphere, only(cap));
  EXPECT_NEAR(c.defined_area_mm2, area, 1e-9 * area);
  EXPECT_NEAR(c.mean_curvature_per_mm_summary.mean, 1 / r, 1e-4 / r);
  EXPECT_NEAR(c.mean_curvature_per_mm_summary.median, 1 / r, 1e-4 / r);
  EXPECT_NEAR(c.total_mean_curvature_mm, area / r, 1e-3 * area / r);
  EXPECT_NEAR(c.total_gaussian_curvature, area / (r * r), 0.02 * area / (r * r));
  EXPECT_LT(c.n_selected_vertices, sphere.V.rows() / 2);
  EXPECT_EQ(c.n_selected_defined, c.n_selected_vertices);
  // Region + complement = whole (the weights split each vertex's mixed area exactly).
  options.faces = IndexSelection{std::nullopt, cap};
  const CurvatureResult rest = vertex_curvature(sphere, options);
  const CurvatureResult whole = vertex_curvature(sphere);
  EXPECT_NEAR(c.total_mean_curvature_mm + rest.total_mean_curvature_mm, whole.total_mean_curvature_mm, 1e-9);
  EXPECT_NEAR(c.defined_area_mm2 + rest.defined_area_mm2, whole.defined_area_mm2, 1e-9);
  EXPECT_NEAR(whole.total_gaussian_curvature, 4 * kPi, 1e-9);
}

TEST(RegionMasks, MeshQualityOfARegionEqualsTheSubmesh) {
  const TriMesh sphere = sim::make_ellipsoid(12, 8, 5, 3);
  const std::vector<std::int64_t> cap = faces_where(sphere, [](const Eigen::Vector3d& c) { return c.x() > 4; });
  MeshQualityOptions options;
  options.faces = only(cap);
  const MeshQuality q = mesh_quality(sphere, options);
  options.faces = {};
  const MeshQuality sub = mesh_quality(submesh(sphere, cap), options);
  EXPECT_EQ(q.n_faces_selected, static_cast<std::int64_t>(cap.size()));
  EXPECT_EQ(q.n_faces_measured, sub.n_faces_measured);
  EXPECT_EQ(q.n_slivers, sub.n_slivers);
  expect_same_summary(q.min_angle_deg, sub.min_angle_deg, 1e-12);
  expect_same_summary(q.radius_ratio, sub.radius_ratio, 1e-12);
  expect_same_summary(q.edge_length_mm, sub.edge_length_mm, 1e-12);
  EXPECT_EQ(q.angle_histogram.counts, sub.angle_histogram.counts);
  EXPECT_EQ(q.topology.n_boundary_edges, 0);  // the whole mesh's topology: still closed

  // Two overlapping spheres and a third apart: a region on the third has no intersections.
  TriMesh s1 = sim::make_icosphere(5, 2), s2 = sim::make_icosphere(5, 2), s3 = sim::make_icosphere(5, 2);
  s2.V.col(0).array() += 4;
  s3.V.col(0).array() += 40;
  const TriMesh three = test::concatenate(test::concatenate(s1, s2), s3);
  MeshQualityOptions si;
  const MeshQuality all = mesh_quality(three, si);
  ASSERT_GT(all.self_intersections.n_intersecting_pairs, 0);
  std::vector<std::int64_t> third, first;
  for (Eigen::Index f = 0; f < s1.n_faces(); ++f) {
    first.push_back(f);
    third.push_back(f + 2 * s1.n_faces());
  }
  si.faces = only(third);
  EXPECT_EQ(mesh_quality(three, si).self_intersections.n_intersecting_pairs, 0);
  si.faces = only(first);
  si.self_intersection.max_listed_pairs = 3;
  const MeshQuality on_first = mesh_quality(three, si);
  EXPECT_EQ(on_first.self_intersections.n_intersecting_pairs, all.self_intersections.n_intersecting_pairs);
  EXPECT_EQ(on_first.self_intersections.pairs.size(), 3u);
}

TEST(RegionMasks, OutOfRangeIndicesNameTheOption) {
  const TriMesh sphere = sim::make_icosphere(10, 1);
  const std::int64_t n_f = sphere.n_faces();
  const IndexSelection bad = only({0, n_f});
  const Points3 points = sphere.V;
  auto expect_names = [](const std::string& what, const std::string& option) {
    EXPECT_NE(what.find(option), std::string::npos) << what;
    EXPECT_NE(what.find("outside [0, "), std::string::npos) << what;
  };
  expect_names(message_of([&] { surface_area_mm2(sphere, bad); }), "surface_area_mm2: faces.restrict_to");
  expect_names(message_of([&] {
                 CurvatureOptions o;
                 o.faces = IndexSelection{std::nullopt, {-1}};
                 vertex_curvature(sphere, o);
               }),
               "CurvatureOptions::faces.exclude");
  expect_names(message_of([&] {
                 MeshQualityOptions o;
                 o.faces = bad;
                 mesh_quality(sphere, o);
               }),
               "MeshQualityOptions::faces.restrict_to");
  expect_names(message_of([&] {
                 SurfaceToScanOptions o;
                 o.faces = bad;
                 surface_to_scan(sphere, points, o);
               }),
               "SurfaceToScanOptions::faces.restrict_to");
  expect_names(message_of([&] {
                 MeshDeviationOptions o;
                 o.b_faces = bad;
                 mesh_deviation(sphere, sphere, o);
               }),
               "MeshDeviationOptions::b_faces.restrict_to");
  expect_names(message_of([&] {
                 PointToSurfaceOptions o;
                 o.faces = bad;
                 point_to_surface(points, sphere, o);
               }),
               "PointToSurfaceOptions::faces.restrict_to");
}

// An empty selection is an empty result that says so, never a number made of nothing.
TEST(RegionMasks, EmptySelectionsSaySo) {
  const TriMesh sphere = sim::make_icosphere(10, 2);
  const IndexSelection none = only({});
  auto has = [](const Diagnostics& d, const std::string& code) {
    for (const Diagnostic& x : d) {
      if (x.code == code) return true;
    }
    return false;
  };
  MeshDeviationOptions dev;
  dev.sampling.sample_spacing_mm = 1;
  dev.a_faces = none;
  const MeshDeviationResult d = mesh_deviation(sphere, sphere, dev);
  EXPECT_EQ(d.a_to_b.statistics.summary.count, 0);
  EXPECT_TRUE(std::isnan(d.a_to_b.max_mm));
  EXPECT_EQ(d.b_to_a.n_included, 0);  // nothing of b is closest to an empty region of a
  EXPECT_TRUE(has(d.diagnostics, "deviation.empty_selection"));
  EXPECT_TRUE(std::isnan(d.hausdorff_mm));

  SurfaceToScanOptions cov;
  cov.sampling.sample_spacing_mm = 1;
  cov.faces = none;
  const SurfaceToScanResult c = surface_to_scan(sphere, Points3(sphere.V), cov);
  EXPECT_EQ(c.statistics.summary.count, 0);
  EXPECT_TRUE(std::isnan(c.coverage[0].covered_fraction));
  EXPECT_TRUE(std::isnan(c.max_mm));
  EXPECT_TRUE(has(c.diagnostics, "coverage.empty_selection"));

  CurvatureOptions curv;
  curv.faces = none;
  const CurvatureResult k = vertex_curvature(sphere, curv);
  EXPECT_EQ(k.mean_curvature_per_mm_summary.count, 0);
  EXPECT_TRUE(has(k.diagnostics, "curvature.empty_selection"));

  MeshQualityOptions qo;
  qo.faces = none;
  const MeshQuality q = mesh_quality(sphere, qo);
  EXPECT_EQ(q.min_angle_deg.count, 0);
  EXPECT_TRUE(has(q.diagnostics, "quality.empty_selection"));

  PointToSurfaceOptions po;
  po.faces = none;
  const PointToSurfaceResult p = point_to_surface(Points3(sphere.V), sphere, po);
  EXPECT_EQ(p.statistics.summary.count, 0);
  EXPECT_EQ(p.n_deselected_by_face, sphere.V.rows());
}

}  // namespace
}  // namespace osteon::metrics
