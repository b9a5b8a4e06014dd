#include "osteon/metrics/curvature.h"

#include "measure_support.h"
#include "test_paths.h"

#include "osteon/core/io.h"
#include "osteon/metrics/mass_properties.h"
#include "osteon/sim/analytic_shapes.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

namespace osteon::metrics {
namespace {

constexpr double kPi = 3.14159265358979323846;

std::string scientific(double x) {
  char text[32];
  std::snprintf(text, sizeof text, "%.3e", x);
  return text;
}

double median(std::vector<double> x) {
  std::sort(x.begin(), x.end());
  const std::size_t n = x.size();
  return n % 2 ? x[n / 2] : 0.5 * (x[n / 2 - 1] + x[n / 2]);
}

// Issue 3 acceptance: on an icosphere of radius 10 mm with about 40k vertices, H within 1% of
// 0.1/mm at every vertex (the 12 valence-5 vertices included).
TEST(Curvature, IcosphereMeanCurvatureWithinOnePercentAtEveryVertex) {
  const double r = 10;
  const TriMesh mesh = sim::make_icosphere(r, 6);
  ASSERT_EQ(mesh.V.rows(), 40962);
  const CurvatureResult c = vertex_curvature(mesh);
  ASSERT_EQ(c.n_defined, mesh.V.rows());
  double worst_h = 0, worst_k = 0;
  for (Eigen::Index i = 0; i < mesh.V.rows(); ++i) {
    worst_h = std::max(worst_h, std::abs(c.mean_curvature_per_mm[i] * r - 1));
    worst_k = std::max(worst_k, std::abs(c.gaussian_curvature_per_mm2[i] * r * r - 1));
    EXPECT_GE(c.k1_per_mm[i], c.k2_per_mm[i]);
    EXPECT_LT((c.normal.row(i) - mesh.V.row(i) / r).norm(), 1e-3) << i;  // outward, radial
  }
  RecordProperty("worst_relative_H_error", scientific(worst_h));
  RecordProperty("worst_relative_K_error", scientific(worst_k));
  EXPECT_LT(worst_h, 0.01);
  // Far better than the acceptance bound, for a reason: with Voronoi areas and every vertex on a
  // sphere, K_i . x_i / r = 2/r exactly ((x_i - x_j) . x_i = |x_i - x_j|^2 / 2), so the only
  // error left is the tilt of the angle-weighted normal (measured 4.7e-7).
  EXPECT_LT(worst_h, 1e-5);
  EXPECT_LT(worst_k, 0.02);
  EXPECT_NEAR(c.mean_curvature_per_mm_summary.median, 1 / r, 1e-4 / r);
  EXPECT_NEAR(c.gaussian_curvature_per_mm2_summary.median, 1 / (r * r), 1e-3 / (r * r));
  EXPECT_NEAR(c.k1_per_mm_summary.median, 1 / r, 0.01 / r);
  EXPECT_NEAR(c.k2_per_mm_summary.median, 1 / r, 0.01 / r);
  // The mixed areas partition the surface; Gauss–Bonnet holds to rounding (chi = 2).
  EXPECT_NEAR(c.defined_area_mm2, surface_area_mm2(mesh), 1e-10 * surface_area_mm2(mesh));
  EXPECT_NEAR(c.total_gaussian_curvature, 4 * kPi, 1e-9);
  EXPECT_NEAR(c.mean_curvature_per_mm_summary.total_weight, c.defined_area_mm2, 1e-9 * c.defined_area_mm2);
  EXPECT_TRUE(c.diagnostics.empty());
}

// Pointwise H converges at O(h^2) on the icosphere: the worst error falls by about 4 per level.
TEST(Curvature, IcosphereMeanCurvatureConvergesQuadratically) {
  std::vector<double> worst;
  for (int level = 2; level <= 5; ++level) {
    const CurvatureResult c = vertex_curvature(sim::make_icosphere(10, level));
    worst.push_back((c.mean_curvature_per_mm.array() * 10 - 1).abs().maxCoeff());
  }
  for (std::size_t i = 0; i + 1 < worst.size(); ++i) {
    EXPECT_GT(worst[i] / worst[i + 1], 3.0) << "level " << i + 2;
    EXPECT_LT(worst[i] / worst[i + 1], 5.0) << "level " << i + 2;
  }
}

// Issue 3 acceptance: on a torus, K within 5% of the closed form at the median vertex and of the
// right sign everywhere except on the two circles where K = 0 (top and bottom of the tube).
TEST(Curvature, TorusGaussianCurvatureMedianWithinFivePercentAndSignsRight) {
  const double R = 20, r = 8;
  const sim::Torus torus(R, r);
  const TriMesh mesh = sim::make_torus(R, r, 192, 96);
  const CurvatureResult c = vertex_curvature(mesh);
  ASSERT_EQ(c.n_defined, mesh.V.rows());
  std::vector<double> k_error, h_error, direction_alignment;
  std::int64_t wrong_sign = 0, on_circles = 0;
  for (Eigen::Index i = 0; i < mesh.V.rows(); ++i) {
    const Eigen::Vector3d p = mesh.V.row(i).transpose();
    const sim::SurfaceCurvature truth = torus.curvature(p);
    const double rho = std::hypot(p.x(), p.y());
    const double cos_v = (rho - R) / r;
    const double K = c.gaussian_curvature_per_mm2[i];
    if (std::abs(cos_v) < 1e-9) {
      ++on_circles;  // K = 0 exactly: no sign, no relative error
      continue;
    }
    if ((K > 0) != (truth.gaussian_per_mm2 > 0)) ++wrong_sign;
    k_error.push_back(std::abs(K - truth.gaussian_per_mm2) / std::abs(truth.gaussian_per_mm2));
    h_error.push_back(std::abs(c.mean_curvature_per_mm[i] - truth.mean_per_mm) / truth.mean_per_mm);
    // k1 = 1/r runs around the tube: along the meridian tangent (-sin v cos u, -sin v sin u, cos v).
    const double u = std::atan2(p.y(), p.x()), sin_v = p.z() / r;
    const Eigen::Vector3d meridian(-sin_v * std::cos(u), -sin_v * std::sin(u), cos_v);
    direction_alignment.push_back(std::abs(meridian.dot(c.direction1.row(i).transpose())));
  }
  EXPECT_EQ(on_circles, 2 * 192);
  EXPECT_EQ(wrong_sign, 0);
  const double median_k_error = median(k_error);
  RecordProperty("median_relative_K_error", scientific(median_k_error));
  EXPECT_LT(median_k_error, 0.05);
  EXPECT_LT(median(h_error), 0.01);
  EXPECT_GT(median(direction_alignment), 0.999);
  EXPECT_GT(*std::min_element(direction_alignment.begin(), direction_alignment.end()), 0.99);
  EXPECT_NEAR(c.total_gaussian_curvature, 0, 1e-9);  // chi = 0
  EXPECT_NEAR(c.total_mean_curvature_mm, 2 * kPi * kPi * R, 0.01 * 2 * kPi * kPi * R);
}

// The cylinder part of a capsule is a polyhedral prism. Its stars develop flat, so the angle
// defect vanishes; and the cotangent operator is exact there: the diagonals of the rectangles
// face right angles (weight 0), the ring edges get 2h/c (h band height, c = 2r sin(pi/N) chord),
// the mixed area is c h, so |K_i| = 4r sin^2(pi/N) / c^2 = 1/r and H = 1/(2r) to rounding at
// any resolution. k2 = 0 runs along the axis.
TEST(Curvature, CapsuleCylinderIsFlatInKAndExactInH) {
  const double r = 6, L = 25;
  for (int n = 16; n <= 128; n *= 2) {
    const TriMesh mesh = sim::make_capsule(r, L, n);
    const CurvatureResult c = vertex_curvature(mesh);
    int n_cylinder = 0;
    for (Eigen::Index i = 0; i < mesh.V.rows(); ++i) {
      if (std::abs(mesh.V(i, 2)) >= L / 2 - 1e-9) continue;  // caps and the seam rings
      ++n_cylinder;
      EXPECT_NEAR(c.gaussian_curvature_per_mm2[i], 0, 1e-12 / (r * r)) << i;
      EXPECT_NEAR(c.mean_curvature_per_mm[i] * 2 * r, 1, 1e-12) << i;
      EXPECT_NEAR(c.k1_per_mm[i] * r, 1, 1e-6) << i;  // sqrt of a rounding-level H^2 - K
      EXPECT_NEAR(c.k2_per_mm[i] * r, 0, 1e-6) << i;
      // The tensor fit sees the one-way diagonals of the cells: within 1 degree of the axis.
      EXPECT_GT(std::abs(c.direction2(i, 2)), std::cos(kPi / 180)) << i;
    }
    ASSERT_GT(n_cylinder, 2 * n);
  }
}

TEST(Curvature, EllipsoidMatchesClosedFormAtTheMedianVertex) {
  const sim::Ellipsoid ellipsoid(12, 9, 6);
  const TriMesh mesh = sim::make_ellipsoid(12, 9, 6, 5);
  const CurvatureResult c = vertex_curvature(mesh);
  std::vector<double> h_error, k_error, k1_error, k2_error;
  for (Eigen::Index i = 0; i < mesh.V.rows(); ++i) {
    const sim::SurfaceCurvature truth = ellipsoid.curvature(mesh.V.row(i).transpose());
    h_error.push_back(std::abs(c.mean_curvature_per_mm[i] / truth.mean_per_mm - 1));
    k_error.push_back(std::abs(c.gaussian_curvature_per_mm2[i] / truth.gaussian_per_mm2 - 1));
    k1_error.push_back(std::abs(c.k1_per_mm[i] / truth.k1_per_mm - 1));
    k2_error.push_back(std::abs(c.k2_per_mm[i] / truth.k2_per_mm - 1));
  }
  // Measured: medians 0.03-0.07 %, worst 3.6-5 % (near the umbilics, where k1 - k2 is small).
  EXPECT_LT(median(h_error), 0.002);
  EXPECT_LT(median(k_error), 0.003);
  EXPECT_LT(median(k1_error), 0.003);
  EXPECT_LT(median(k2_error), 0.003);
  EXPECT_NEAR(c.total_gaussian_curvature, 4 * kPi, 1e-9);
}

TEST(Curvature, ScalesAsOneOverLengthAndIsRigidInvariant) {
  const TriMesh mesh = sim::make_ellipsoid(9, 7, 4, 3);
  const CurvatureResult c0 = vertex_curvature(mesh);
  const double s = 3;
  const CurvatureResult cs = vertex_curvature(test::scaled(mesh, s));
  EXPECT_LT((cs.mean_curvature_per_mm * s - c0.mean_curvature_per_mm).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((cs.gaussian_curvature_per_mm2 * s * s - c0.gaussian_curvature_per_mm2).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((cs.mixed_area_mm2 / (s * s) - c0.mixed_area_mm2).cwiseAbs().maxCoeff(), 1e-12);

  const Eigen::Matrix3d R = test::generic_rotation();
  const CurvatureResult cr = vertex_curvature(test::transformed(mesh, R, Eigen::Vector3d(1000, 500, -800)));
  EXPECT_LT((cr.mean_curvature_per_mm - c0.mean_curvature_per_mm).cwiseAbs().maxCoeff(), 1e-8);
  EXPECT_LT((cr.gaussian_curvature_per_mm2 - c0.gaussian_curvature_per_mm2).cwiseAbs().maxCoeff(), 1e-8);
  EXPECT_LT((cr.k1_per_mm - c0.k1_per_mm).cwiseAbs().maxCoeff(), 1e-6);
  for (Eigen::Index i = 0; i < mesh.V.rows(); ++i) {
    // Directions are lines: compare up to sign. Skip near-umbilic vertices, where they are arbitrary.
    if (c0.k1_per_mm[i] - c0.k2_per_mm[i] < 0.02 * c0.k1_per_mm[i]) continue;
    const Eigen::Vector3d d0 = R * c0.direction1.row(i).transpose();
    EXPECT_GT(std::abs(d0.dot(cr.direction1.row(i).transpose())), 1 - 1e-6) << i;
  }
}

TEST(Curvature, FlippedFacesNegateMeanCurvatureOnly) {
  const TriMesh mesh = sim::make_icosphere(5, 3);
  const CurvatureResult a = vertex_curvature(mesh), b = vertex_curvature(test::flipped(mesh));
  EXPECT_LT((a.mean_curvature_per_mm + b.mean_curvature_per_mm).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((a.gaussian_curvature_per_mm2 - b.gaussian_curvature_per_mm2).cwiseAbs().maxCoeff(), 1e-12);
}

// Boundary vertices have no curvature: NaN, flagged, counted, left out of the summaries.
TEST(Curvature, BoundaryVerticesAreUndefinedAndFlagged) {
  const TriMesh sphere = sim::make_icosphere(10, 3);
  const TriMesh open = test::without_faces(sphere, {0, 1, 2, 3});
  const CurvatureResult c = vertex_curvature(open);
  EXPECT_GT(c.n_boundary, 0);
  std::int64_t nan_count = 0;
  for (Eigen::Index i = 0; i < open.V.rows(); ++i) {
    const bool undefined = std::isnan(c.mean_curvature_per_mm[i]);
    nan_count += undefined ? 1 : 0;
    EXPECT_EQ(undefined, c.status[static_cast<std::size_t>(i)] != CurvatureStatus::Interior) << i;
    EXPECT_EQ(std::isnan(c.gaussian_curvature_per_mm2[i]), undefined);
  }
  EXPECT_EQ(nan_count, c.n_boundary + c.n_isolated);
  EXPECT_EQ(c.n_defined + c.n_boundary + c.n_isolated, open.V.rows());
  EXPECT_EQ(c.mean_curvature_per_mm_summary.count, c.n_defined);
  ASSERT_FALSE(c.diagnostics.empty());
  EXPECT_EQ(c.diagnostics[0].code, "curvature.undefined_vertices");
  EXPECT_LT(std::abs(c.mean_curvature_per_mm_summary.median * 10 - 1), 0.01);
  // Mixed areas still cover the whole surface, boundary vertices included.
  EXPECT_NEAR(c.mixed_area_mm2.sum(), surface_area_mm2(open), 1e-10 * surface_area_mm2(open));
}

TEST(Curvature, RealBoneSatisfiesGaussBonnetAndIsThreadCountIndependent) {
  const TriMesh tibia = read_mesh(test::fixture_path("bones/tibia_L_VHF.ply"));
  CurvatureResult one, two;
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 1);
    one = vertex_curvature(tibia);
  }
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 2);
    two = vertex_curvature(tibia);
  }
  ASSERT_EQ(one.n_defined, tibia.V.rows());
  EXPECT_NEAR(one.total_gaussian_curvature, 4 * kPi, 1e-9);  // genus 0
  EXPECT_NEAR(one.defined_area_mm2, surface_area_mm2(tibia), 1e-9 * surface_area_mm2(tibia));
  for (Eigen::Index i = 0; i < tibia.V.rows(); ++i) {
    ASSERT_EQ(one.mean_curvature_per_mm[i], two.mean_curvature_per_mm[i]) << i;
    ASSERT_EQ(one.gaussian_curvature_per_mm2[i], two.gaussian_curvature_per_mm2[i]) << i;
    ASSERT_EQ(one.direction1.row(i), two.direction1.row(i)) << i;
  }
  EXPECT_EQ(one.mean_curvature_per_mm_summary.median, two.mean_curvature_per_mm_summary.median);
  // A long bone is convex on average: positive median mean curvature, of the order of 1/(shaft radius).
  EXPECT_GT(one.mean_curvature_per_mm_summary.median, 0.02);
  EXPECT_LT(one.mean_curvature_per_mm_summary.median, 0.5);
}

TEST(Curvature, AthensFemurNonManifoldVerticesAreFlagged) {
  OSTEON_REQUIRE_SHARED_DATA(path, "bones/femur_L_athens.ply");
  const TriMesh femur = read_mesh(path);
  const CurvatureResult c = vertex_curvature(femur);
  // Two non-manifold edges, each the hinge of a fin made of two back-to-back copies of one
  // triangle: the hinge ends (on an edge with 4 faces) and the fin tips (a 2-face fold) are
  // non-manifold, 2 x 3 vertices; everything else is defined.
  EXPECT_EQ(c.n_non_manifold, 6);
  EXPECT_EQ(c.n_boundary, 0);
  EXPECT_EQ(c.n_defined + c.n_non_manifold + c.n_degenerate + c.n_inconsistent, femur.V.rows());
}

}  // namespace
}  // namespace osteon::metrics
