// Surface-to-scan distance and coverage against analytic truth, the Hausdorff bound, and a
// virtual-scanner pass of the real talus.
#include "osteon/metrics/coverage.h"

#include <Eigen/Geometry>
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cmath>
#include <vector>

#include "../sim/brute_force.h"
#include "osteon/core/error.h"
#include "osteon/core/io.h"
#include "osteon/sim/analytic_shapes.h"
#include "osteon/sim/virtual_scanner.h"
#include "sampled_meshes.h"
#include "test_paths.h"

namespace osteon::metrics {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Points on the sphere of radius R on latitude rings: polar angles theta_k = k dtheta from the
// north pole down to theta_max (included), ring k holding ceil(2 pi R sin(theta_k) / spacing)
// equally spaced points (one at the pole). Every point of the spherical cap theta <= theta_max is
// within R dtheta / 2 + spacing / 2 of a grid point (half a ring step in latitude, then at most
// half a point step along the ring; arcs bound chords), the grid's covering radius.
struct SphereGrid {
  Points3 P;
  double covering_radius_mm = 0;
};
SphereGrid sphere_grid(double R, double spacing, double theta_max) {
  const int n_rings = static_cast<int>(std::ceil(theta_max * R / spacing));
  const double dtheta = theta_max / n_rings;
  std::vector<Eigen::Vector3d> pts;
  for (int k = 0; k <= n_rings; ++k) {
    const double theta = k * dtheta;
    const int n_phi = std::max(1, static_cast<int>(std::ceil(2 * kPi * R * std::sin(theta) / spacing)));
    for (int i = 0; i < n_phi; ++i) {
      const double phi = 2 * kPi * i / n_phi;
      pts.emplace_back(R * std::sin(theta) * std::cos(phi), R * std::sin(theta) * std::sin(phi), R * std::cos(theta));
    }
  }
  SphereGrid g;
  g.P.resize(static_cast<Eigen::Index>(pts.size()), 3);
  for (std::size_t i = 0; i < pts.size(); ++i) g.P.row(static_cast<Eigen::Index>(i)) = pts[i].transpose();
  g.covering_radius_mm = R * dtheta / 2 + spacing / 2;
  return g;
}

// Fraction of the sphere of radius R within distance rho of the closed upper hemisphere: a point
// at latitude -a is 2 R sin(a/2) from the nearest hemisphere point (the equator point above it),
// so the set is z >= -R sin(2 asin(rho / 2R)), a zone of area 2 pi R (R + z) (Archimedes).
double hemisphere_neighbourhood_fraction(double R, double rho) {
  if (rho <= 0) return 0.5;
  const double z = R * std::sin(2 * std::asin(std::min(1.0, rho / (2 * R))));
  return 0.5 + z / (2 * R);
}

TEST(SurfaceToScan, UpperHemisphereScanCoversHalfTheSphereAndTheBandBelowIt) {
  const double R = 10;
  const TriMesh mesh = sim::make_icosphere(R, 5);
  const double s_mesh = R * test::inscribed_relative_sagitta(mesh, R);  // chord error of the mesh
  const SphereGrid scan = sphere_grid(R, 0.05, kPi / 2);
  SurfaceToScanOptions o;
  o.sampling.sample_spacing_mm = 0.1;
  o.coverage_radii_mm = {0.5, 2.0};
  const SurfaceToScanResult res = surface_to_scan(mesh, scan.P, o);
  const double h = res.samples.max_subedge_mm;
  const double eps = test::inscribed_relative_sagitta(mesh, R);
  // Tolerance, derived. For a mesh point x with radial projection x^ on the sphere (|x - x^| <=
  // s_mesh), its distance d(x) to the scan is within s_mesh of the distance g(x^) from x^ to the
  // hemisphere, plus at most the scan's covering radius c. So x is covered (d <= r) when
  // g(x^) <= r - s_mesh - c and uncovered when g(x^) > r + s_mesh. The lattice rule gives each
  // sub-triangle's area to its corners, so it can err only on sub-triangles (diameter <= h)
  // straddling the boundary: the estimate lies between the fractions for effective radii
  // rho_lo = r - s_mesh - c - h' and rho_hi = r + s_mesh + h' (h' = h / (1 - eps) allows for the
  // radial projection's stretch). Finally mesh area and sphere area of one zone differ by the
  // projection's Jacobian R^2 h_f / |x|^3 in [1 - eps, (1 - eps)^-2]: a relative 3 eps.
  for (std::size_t k = 0; k < o.coverage_radii_mm.size(); ++k) {
    const double r = o.coverage_radii_mm[k];
    const double hp = h / (1 - eps);
    const double lo = hemisphere_neighbourhood_fraction(R, r - s_mesh - scan.covering_radius_mm - hp) * (1 - 3 * eps);
    const double hi = hemisphere_neighbourhood_fraction(R, r + s_mesh + hp) * (1 + 3 * eps);
    const Coverage& c = res.coverage[k];
    EXPECT_EQ(c.radius_mm, r);
    EXPECT_GE(c.covered_fraction, lo) << "r = " << r;
    EXPECT_LE(c.covered_fraction, hi) << "r = " << r;
    EXPECT_NEAR(c.covered_area_mm2 + c.unsupported_area_mm2, res.area_mm2, 1e-9 * res.area_mm2);
    EXPECT_NEAR(c.unsupported_area_mm2, (1 - c.covered_fraction) * res.area_mm2, 1e-9 * res.area_mm2);
    // Per face: faces wholly above the equator are fully supported, faces far below not at all.
    for (Eigen::Index f = 0; f < mesh.n_faces(); ++f) {
      double z_min = 1e9, z_max = -1e9;
      for (int c3 = 0; c3 < 3; ++c3) {
        z_min = std::min(z_min, mesh.V(mesh.F(f, c3), 2));
        z_max = std::max(z_max, mesh.V(mesh.F(f, c3), 2));
      }
      if (z_min > 0) {
        EXPECT_EQ(res.face_unsupported_fraction(f, static_cast<Eigen::Index>(k)), 0.0) << f;
      }
      if (z_max < -1.2 * r) {
        EXPECT_EQ(res.face_unsupported_fraction(f, static_cast<Eigen::Index>(k)), 1.0) << f;
      }
    }
  }
  // The radii matter as distances, not squared: 2 mm covers a band four times wider than 0.5 mm.
  EXPECT_GT(res.coverage[1].covered_fraction - res.coverage[0].covered_fraction, 0.06);
  // The farthest surface point is the south pole region, about R sqrt(2) from the equator ring.
  EXPECT_NEAR(res.max_mm, R * std::sqrt(2.0), s_mesh + scan.covering_radius_mm + res.samples.covering_radius_mm);
  EXPECT_EQ(res.max_mm, res.sample_distance_mm.maxCoeff());
  EXPECT_EQ(res.statistics.summary.max, res.max_mm);  // every sample has a positive weight here
  EXPECT_EQ(res.vertex_distance_mm.size(), mesh.n_vertices());
  EXPECT_EQ(res.face_max_distance_mm.size(), mesh.n_faces());
}

TEST(SurfaceToScan, FullDenseScanCoversEverythingExactly) {
  const double R = 10;
  const TriMesh mesh = sim::make_icosphere(R, 4);
  const double s_mesh = R * test::inscribed_relative_sagitta(mesh, R);
  const SphereGrid scan = sphere_grid(R, 0.1, kPi);
  const double bound = s_mesh + scan.covering_radius_mm;  // every mesh point is this close to the scan
  SurfaceToScanOptions o;
  o.sampling.sample_spacing_mm = 0.3;
  o.coverage_radii_mm = {bound, 0.5};
  const SurfaceToScanResult res = surface_to_scan(mesh, scan.P, o);
  for (const Coverage& c : res.coverage) {
    EXPECT_EQ(c.covered_fraction, 1.0);
    EXPECT_EQ(c.unsupported_area_mm2, 0.0);
  }
  EXPECT_LE(res.max_mm, bound);
  EXPECT_EQ(res.face_unsupported_fraction.maxCoeff(), 0.0);
  EXPECT_NEAR(res.area_mm2, test::surface_area(mesh), 1e-10 * res.area_mm2);
}

// Coverage is an area fraction, not a sample count: half of this plane is triangulated 1600 times
// finer than the other, and only the coarse half is scanned.
TEST(SurfaceToScan, CoverageIsAreaWeightedWhateverTheTriangulation) {
  const TriMesh fine = test::make_grid(0, 1, 0, 1, 40, 40);
  const TriMesh coarse = test::make_grid(1, 2, 0, 1, 1, 1);
  const TriMesh plane = test::concatenate(fine, coarse);
  const TriMesh scan_grid = test::make_grid(1, 2, 0, 1, 100, 100);  // its vertices: spacing 0.01
  SurfaceToScanOptions o;
  o.sampling.sample_spacing_mm = 0.5;
  o.coverage_radii_mm = {0.1};
  const SurfaceToScanResult res = surface_to_scan(plane, scan_grid.V, o);
  // Covered: the coarse half and the strip 0.1 mm wide of the fine half next to it (the scan's
  // 0.005 mm half-spacing in y moves that edge by < 2e-4 mm); the rule can err only on the fine
  // triangles (0.025 mm wide) straddling the strip's edge.
  const double covered_area = 1 + 0.1;
  EXPECT_NEAR(res.coverage[0].covered_fraction, covered_area / 2, (0.025 + 2e-4) / 2);
  EXPECT_NEAR(res.coverage[0].unsupported_area_mm2, 2 - covered_area, 0.025 + 2e-4);
  // A sample count would say about 13 %.
  Eigen::Index covered_samples = 0;
  for (Eigen::Index s = 0; s < res.samples.size(); ++s) covered_samples += res.sample_distance_mm[s] <= 0.1;
  EXPECT_LT(static_cast<double>(covered_samples) / static_cast<double>(res.samples.size()), 0.2);
}

// The sampled maximum is a lower bound and max + covering radius an upper bound of the true one.
TEST(SurfaceToScan, SampledMaximumBracketsTheTrueMaximum) {
  // A unit square (two triangles) scanned only at its corners: the distance to the nearest
  // corner peaks at the centre, sqrt(1/2), which lies on the diagonal edge at t = 1/2: a lattice
  // with an odd number of divisions misses it, an even one hits it.
  const TriMesh square = test::make_grid(0, 1, 0, 1, 1, 1);
  const double truth = std::sqrt(0.5);
  for (double spacing : {std::sqrt(2.0) / 3, std::sqrt(2.0) / 7, std::sqrt(2.0) / 4}) {
    SurfaceToScanOptions o;
    o.sampling.sample_spacing_mm = spacing * (1 + 1e-12);
    const SurfaceToScanResult res = surface_to_scan(square, square.V, o);
    EXPECT_LE(res.max_mm, truth);
    EXPECT_GE(res.max_upper_bound_mm, truth);
    EXPECT_EQ(res.max_upper_bound_mm, res.max_mm + res.samples.covering_radius_mm);
    if (res.samples.face_divisions[0] % 2 == 1) {
      EXPECT_LT(res.max_mm, truth - 1e-3);
    }
    if (res.samples.face_divisions[0] % 2 == 0) {
      EXPECT_NEAR(res.max_mm, truth, 1e-15);
    }
  }
}

TEST(ScanSurfaceHausdorff, IsTheLargerOfTheExactAndTheSampledSide) {
  const double R = 10;
  const TriMesh mesh = sim::make_icosphere(R, 3);
  SphereGrid scan = sphere_grid(R, 0.4, kPi / 2);  // upper hemisphere only
  // One outlier 3 mm above the north pole: it decides the scan-to-surface side.
  scan.P.conservativeResize(scan.P.rows() + 1, 3);
  scan.P.row(scan.P.rows() - 1) << 0.3, -0.2, R + 3;
  SurfaceSamplingOptions sampling;
  sampling.sample_spacing_mm = 0.5;
  const ScanSurfaceHausdorff h = scan_surface_hausdorff(scan.P, mesh, sampling);
  const double outlier = test::distance_to_mesh(scan.P.row(scan.P.rows() - 1).transpose(), mesh);
  EXPECT_NEAR(h.scan_to_surface_mm, outlier, 1e-9);
  EXPECT_EQ(h.farthest_scan_point, scan.P.rows() - 1);
  SurfaceToScanOptions o;
  o.sampling = sampling;
  const SurfaceToScanResult reverse = surface_to_scan(mesh, scan.P, o);
  EXPECT_EQ(h.surface_to_scan_mm, reverse.max_mm);
  EXPECT_GT(h.surface_to_scan_mm, 13.0);  // the southern hemisphere is far from the scan
  EXPECT_EQ(h.hausdorff_mm, std::max(h.scan_to_surface_mm, h.surface_to_scan_mm));
  EXPECT_EQ(h.hausdorff_upper_bound_mm, h.surface_to_scan_mm + reverse.samples.covering_radius_mm);
  // The combining overload agrees, and refuses distances that cannot belong to this scan.
  Eigen::VectorXd d(scan.P.rows());
  for (Eigen::Index i = 0; i < d.size(); ++i) d[i] = test::distance_to_mesh(scan.P.row(i).transpose(), mesh);
  const ScanSurfaceHausdorff again = scan_surface_hausdorff(d, reverse);
  EXPECT_NEAR(again.hausdorff_mm, h.hausdorff_mm, 1e-9);
  EXPECT_EQ(again.farthest_scan_point, h.farthest_scan_point);
  EXPECT_THROW(scan_surface_hausdorff(Eigen::VectorXd::Ones(3), reverse), InvalidInput);
  EXPECT_THROW(scan_surface_hausdorff(Points3(0, 3), mesh), InvalidInput);
}

TEST(SurfaceToScan, DeterministicForAnyThreadCountAndRefusesBadOptions) {
  const TriMesh mesh = sim::make_torus(20, 6, 40, 16);
  const SphereGrid scan = sphere_grid(24, 0.5, kPi / 2);
  SurfaceToScanOptions o;
  o.sampling.sample_spacing_mm = 0.4;
  SurfaceToScanResult one, two;
  {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, 1);
    one = surface_to_scan(mesh, scan.P, o);
  }
  {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, 2);
    two = surface_to_scan(mesh, scan.P, o);
  }
  EXPECT_TRUE((one.sample_distance_mm.array() == two.sample_distance_mm.array()).all());
  EXPECT_TRUE((one.sample_nearest_point.array() == two.sample_nearest_point.array()).all());
  EXPECT_EQ(one.coverage[0].covered_fraction, two.coverage[0].covered_fraction);
  EXPECT_EQ(one.statistics.summary.mean, two.statistics.summary.mean);
  EXPECT_EQ(one.statistics.summary.p95, two.statistics.summary.p95);

  for (const std::vector<double>& radii : {std::vector<double>{}, std::vector<double>{0.5, -1.0},
                                           std::vector<double>{std::nan("")}}) {
    SurfaceToScanOptions bad;
    bad.coverage_radii_mm = radii;
    try {
      surface_to_scan(mesh, scan.P, bad);
      ADD_FAILURE() << "accepted bad radii";
    } catch (const InvalidInput& e) {
      EXPECT_NE(std::string(e.what()).find("coverage_radii_mm"), std::string::npos) << e.what();
    }
  }
  EXPECT_THROW(surface_to_scan(mesh, Points3(0, 3), o), InvalidInput);
  EXPECT_THROW(surface_to_scan(TriMesh{}, scan.P, o), InvalidInput);
}

// One virtual-scanner pass of the talus leaves its underside unseen; two passes (turned 180
// degrees) see much more of it.
TEST(SurfaceToScan, TalusOnePassLeavesTheUndersideUnsupportedTwoPassesCoverMore) {
  const TriMesh bone = read_mesh(test::fixture_path("bones/talus_L_VHF.ply"));
  sim::ScanSimOptions sim_options;
  sim_options.seed = 11;
  sim_options.spacing_mm = 0.7;
  const sim::ScanSimResult scan = sim::simulate_scan(bone, sim_options);
  ASSERT_EQ(scan.passes.size(), 2u);
  // The bone points of each pass, moved back into the mesh frame (as registration would).
  std::vector<Points3> passes;
  for (const sim::ScanPass& pass : scan.passes) {
    std::vector<Eigen::Vector3d> pts;
    for (std::size_t i = 0; i < pass.truth.label.size(); ++i) {
      if (pass.truth.label[i] != static_cast<std::uint8_t>(sim::ScanLabel::Bone)) continue;
      pts.push_back(pass.mesh_from_pass * pass.cloud.P.row(static_cast<Eigen::Index>(i)).transpose());
    }
    Points3 P(static_cast<Eigen::Index>(pts.size()), 3);
    for (std::size_t i = 0; i < pts.size(); ++i) P.row(static_cast<Eigen::Index>(i)) = pts[i].transpose();
    passes.push_back(P);
  }
  Points3 both(passes[0].rows() + passes[1].rows(), 3);
  both << passes[0], passes[1];

  SurfaceToScanOptions o;
  o.sampling.sample_spacing_mm = 0.5;
  o.coverage_radii_mm = {1.0};
  const SurfaceToScanResult first = surface_to_scan(bone, passes[0], o);
  const SurfaceToScanResult second = surface_to_scan(bone, passes[1], o);
  const SurfaceToScanResult together = surface_to_scan(bone, both, o);
  const double c0 = first.coverage[0].covered_fraction, c1 = second.coverage[0].covered_fraction;
  const double c01 = together.coverage[0].covered_fraction;
  // Measured with seed 11: 0.730, 0.760 and 1.000 (54,963 samples).
  for (double c : {c0, c1}) {
    EXPECT_GT(c, 0.5);  // a pass sees the upper half and more
    EXPECT_LT(c, 0.85);
  }
  EXPECT_GT(c01, std::max(c0, c1) + 0.1);
  EXPECT_GT(c01, 0.95);
  // The union covers at least what either pass covers, sample by sample.
  for (Eigen::Index s = 0; s < together.samples.size(); ++s) {
    ASSERT_LE(together.sample_distance_mm[s], std::min(first.sample_distance_mm[s], second.sample_distance_mm[s]));
  }
  // What pass 1 leaves unsupported faces down on the table: the area-weighted mean of the
  // table-frame normal's z over the unsupported part of each face is negative.
  const Eigen::Matrix3d table_from_mesh = scan.passes[0].table_from_mesh.linear();
  double unsupported_nz = 0, unsupported_area = 0;
  for (Eigen::Index f = 0; f < bone.n_faces(); ++f) {
    const Eigen::Vector3d a = bone.V.row(bone.F(f, 0)), b = bone.V.row(bone.F(f, 1)), c = bone.V.row(bone.F(f, 2));
    const Eigen::Vector3d n2a = (b - a).cross(c - a);
    const double area = 0.5 * n2a.norm();
    if (!(area > 0)) continue;
    const double w = area * first.face_unsupported_fraction(f, 0);
    unsupported_nz += w * (table_from_mesh * n2a.normalized()).z();
    unsupported_area += w;
  }
  EXPECT_NEAR(unsupported_area, first.coverage[0].unsupported_area_mm2, 1e-6 * first.area_mm2);
  EXPECT_LT(unsupported_nz / unsupported_area, -0.3);  // measured: -0.80
}

}  // namespace
}  // namespace osteon::metrics
