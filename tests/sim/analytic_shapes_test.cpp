#include "osteon/sim/analytic_shapes.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "brute_force.h"
#include "osteon/core/error.h"
#include "osteon/core/rng.h"
#include "osteon/core/topology.h"

namespace osteon::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;

struct ShapeCase {
  std::string name;
  std::shared_ptr<const AnalyticShape> shape;
  TriMesh mesh;
  double scale_mm;  // size, for relative tolerances
  std::int64_t genus;
};

std::vector<ShapeCase> shape_cases() {
  return {
      {"sphere", std::make_shared<Sphere>(12.5), make_icosphere(12.5, 4), 12.5, 0},
      {"oblate", std::make_shared<Ellipsoid>(20, 20, 7), make_spheroid(20, 7, 4), 20, 0},
      {"prolate", std::make_shared<Ellipsoid>(6, 6, 30), make_spheroid(6, 30, 4), 30, 0},
      {"triaxial", std::make_shared<Ellipsoid>(30, 12, 5), make_ellipsoid(30, 12, 5, 4), 30, 0},
      {"torus", std::make_shared<Torus>(25, 8), make_torus(25, 8, 96, 32), 33, 1},
      {"capsule", std::make_shared<Capsule>(9, 40), make_capsule(9, 40, 48), 29, 0},
      {"capsule_L0", std::make_shared<Capsule>(9, 0), make_capsule(9, 0, 64), 9, 0},
  };
}

TEST(AnalyticMeshes, VerticesLieOnTheSurface) {
  for (const ShapeCase& c : shape_cases()) {
    double worst = 0;
    for (Eigen::Index v = 0; v < c.mesh.V.rows(); ++v) {
      worst = std::max(worst, std::abs(c.shape->signed_distance_mm(c.mesh.V.row(v).transpose())));
    }
    EXPECT_LE(worst, 1e-12 * c.scale_mm) << c.name;
  }
}

TEST(AnalyticMeshes, ClosedManifoldOutwardWithExpectedGenus) {
  for (const ShapeCase& c : shape_cases()) {
    EXPECT_TRUE(test::directed_edges_pair_up(c.mesh)) << c.name;
    const MeshTopology t = mesh_topology(c.mesh);
    EXPECT_TRUE(t.is_closed) << c.name;
    EXPECT_TRUE(t.is_manifold) << c.name;
    EXPECT_TRUE(t.is_oriented) << c.name;
    EXPECT_EQ(t.n_components, 1) << c.name;
    EXPECT_EQ(t.n_degenerate_faces, 0) << c.name;
    EXPECT_EQ(t.n_isolated_vertices, 0) << c.name;
    EXPECT_EQ(t.euler_characteristic, 2 - 2 * c.genus) << c.name;
    // Outward: the divergence-theorem volume is positive and close to the closed form.
    const double volume = test::signed_volume(c.mesh);
    EXPECT_GT(volume, 0) << c.name;
    EXPECT_NEAR(volume / c.shape->volume_mm3(), 1.0, 0.01) << c.name;
    EXPECT_NEAR(test::surface_area(c.mesh) / c.shape->area_mm2(), 1.0, 0.01) << c.name;
    // Each face normal points away from the enclosed volume: the shape's outward normal at the
    // face centroid agrees in sign.
    int inward = 0;
    for (Eigen::Index f = 0; f < c.mesh.F.rows(); ++f) {
      const Eigen::Vector3d a = test::vertex(c.mesh, f, 0), b = test::vertex(c.mesh, f, 1),
                            d = test::vertex(c.mesh, f, 2);
      inward += (b - a).cross(d - a).dot(c.shape->normal((a + b + d) / 3)) <= 0;
    }
    EXPECT_EQ(inward, 0) << c.name;
  }
}

TEST(Icosphere, CountsFollowTheSubdivisionFormula) {
  for (int level = 0; level <= 5; ++level) {
    const TriMesh mesh = make_icosphere(1.0, level);
    const auto p = static_cast<Eigen::Index>(std::pow(4, level));
    EXPECT_EQ(mesh.n_vertices(), 10 * p + 2);
    EXPECT_EQ(mesh.n_faces(), 20 * p);
  }
}

// Vertices on the sphere make the mesh an inscribed polyhedron: area and volume are too small by
// O(h^2), and halving h (one level) divides the error by about 4 (STYLE.md B9).
TEST(Icosphere, AreaAndVolumeConvergeQuadraticallyFromBelow) {
  const double r = 10;
  const Sphere sphere(r);
  std::vector<double> area_error, volume_error;
  for (int level = 1; level <= 6; ++level) {
    const TriMesh mesh = make_icosphere(r, level);
    area_error.push_back(sphere.area_mm2() - test::surface_area(mesh));
    volume_error.push_back(sphere.volume_mm3() - test::signed_volume(mesh));
    EXPECT_GT(area_error.back(), 0) << "level " << level;
    EXPECT_GT(volume_error.back(), 0) << "level " << level;
  }
  for (std::size_t i = 1; i + 1 < area_error.size(); ++i) {
    const double area_ratio = area_error[i] / area_error[i + 1];
    const double volume_ratio = volume_error[i] / volume_error[i + 1];
    EXPECT_GE(area_ratio, 3.5) << "levels " << i + 1 << "/" << i + 2;
    EXPECT_LE(area_ratio, 4.5) << "levels " << i + 1 << "/" << i + 2;
    EXPECT_GE(volume_ratio, 3.5) << "levels " << i + 1 << "/" << i + 2;
    EXPECT_LE(volume_ratio, 4.5) << "levels " << i + 1 << "/" << i + 2;
  }
}

TEST(Torus, AreaAndVolumeConvergeQuadratically) {
  const Torus torus(20, 7);
  std::vector<double> area_error, volume_error;
  for (int n = 12; n <= 192; n *= 2) {
    const TriMesh mesh = make_torus(20, 7, 2 * n, n);
    area_error.push_back(torus.area_mm2() - test::surface_area(mesh));
    volume_error.push_back(torus.volume_mm3() - test::signed_volume(mesh));
  }
  for (std::size_t i = 0; i + 1 < area_error.size(); ++i) {
    EXPECT_GT(area_error[i], 0);
    EXPECT_NEAR(area_error[i] / area_error[i + 1], 4.0, 0.5) << "step " << i;
    EXPECT_NEAR(volume_error[i] / volume_error[i + 1], 4.0, 0.5) << "step " << i;
  }
}

TEST(Capsule, AreaAndVolumeConvergeQuadratically) {
  const Capsule capsule(6, 25);
  std::vector<double> area_error, volume_error;
  for (int n = 16; n <= 256; n *= 2) {
    const TriMesh mesh = make_capsule(6, 25, n);
    area_error.push_back(capsule.area_mm2() - test::surface_area(mesh));
    volume_error.push_back(capsule.volume_mm3() - test::signed_volume(mesh));
  }
  for (std::size_t i = 0; i + 1 < area_error.size(); ++i) {
    EXPECT_GT(area_error[i], 0);
    EXPECT_GT(volume_error[i], 0);
    EXPECT_NEAR(area_error[i] / area_error[i + 1], 4.0, 0.5) << "step " << i;
    EXPECT_NEAR(volume_error[i] / volume_error[i + 1], 4.0, 0.5) << "step " << i;
  }
}

TEST(Ellipsoid, LegendreAreaMatchesSpheroidClosedForms) {
  // Oblate and prolate, in every axis order: the elliptic-integral form must reproduce B9.
  for (const auto& [a, c] :
       std::vector<std::pair<double, double>>{{10, 3}, {10, 9.99}, {3, 10}, {1, 50}, {7, 7}}) {
    const double expected = area_of_spheroid(a, c);
    EXPECT_NEAR(Ellipsoid(a, a, c).area_mm2() / expected, 1.0, 1e-12) << a << " " << c;
    EXPECT_NEAR(Ellipsoid(c, a, a).area_mm2() / expected, 1.0, 1e-12) << a << " " << c;
    EXPECT_NEAR(Ellipsoid(a, c, a).area_mm2() / expected, 1.0, 1e-12) << a << " " << c;
  }
  EXPECT_NEAR(area_of_spheroid(5, 5), 4 * kPi * 25, 1e-12);
}

TEST(Ellipsoid, TriaxialAreaMatchesIndependentQuadrature) {
  // Area = integral over t = cos(theta) in [-1, 1] and phi of
  // sqrt(b^2 c^2 (1 - t^2) cos^2 phi + a^2 c^2 (1 - t^2) sin^2 phi + a^2 b^2 t^2): a smooth
  // integrand, so composite Simpson in t and the trapezoid rule in phi (periodic) are very accurate.
  for (const Eigen::Vector3d& axes :
       {Eigen::Vector3d(3, 2, 1), Eigen::Vector3d(30, 12, 5), Eigen::Vector3d(4, 9, 2.5)}) {
    const double a = axes[0], b = axes[1], c = axes[2];
    const int n_t = 2000, n_phi = 400;
    double total = 0;
    for (int i = 0; i <= n_t; ++i) {
      const double t = -1 + 2.0 * i / n_t;
      const double w_t = (i == 0 || i == n_t) ? 1 : (i % 2 ? 4 : 2);
      double ring = 0;
      for (int j = 0; j < n_phi; ++j) {
        const double phi = 2 * kPi * j / n_phi;
        const double s2 = 1 - t * t, cp = std::cos(phi), sp = std::sin(phi);
        ring +=
            std::sqrt(b * b * c * c * s2 * cp * cp + a * a * c * c * s2 * sp * sp + a * a * b * b * t * t);
      }
      total += w_t * ring * (2 * kPi / n_phi);
    }
    total *= (2.0 / n_t) / 3;
    EXPECT_NEAR(Ellipsoid(a, b, c).area_mm2() / total, 1.0, 1e-9) << axes.transpose();
  }
}

TEST(Ellipsoid, CurvatureMatchesImplicitSurfaceFormulaAndKnownPoints) {
  const double a = 30, b = 12, c = 5;
  const Ellipsoid e(a, b, c);
  Rng rng(3);
  for (int i = 0; i < 200; ++i) {
    // A random surface point, through the closest-point map of a random point.
    const Eigen::Vector3d q(rng.uniform(-40, 40), rng.uniform(-20, 20), rng.uniform(-10, 10));
    const Eigen::Vector3d x = e.closest_point(q);
    // Independent route: mean curvature of the level set F = sum x_i^2/a_i^2 - 1 from its gradient
    // g and Hessian Hs, H = (|g|^2 tr Hs - g^T Hs g) / (2 |g|^3) (Goldman 2005, eq. 4.1), and the
    // Gaussian curvature K = (g^T adj(Hs) g) / |g|^4.
    const Eigen::Vector3d inv2(1 / (a * a), 1 / (b * b), 1 / (c * c));
    const Eigen::Vector3d g = 2 * x.cwiseProduct(inv2);
    const Eigen::Matrix3d Hs = (2 * inv2).asDiagonal();
    const double gn = g.norm();
    const double H = (gn * gn * Hs.trace() - g.dot(Hs * g)) / (2 * gn * gn * gn);
    const Eigen::Matrix3d adj = Hs.determinant() * Hs.inverse();
    const double K = g.dot(adj * g) / std::pow(gn, 4);
    const SurfaceCurvature k = e.curvature(x);
    EXPECT_NEAR(k.mean_per_mm / H, 1.0, 1e-10);
    EXPECT_NEAR(k.gaussian_per_mm2 / K, 1.0, 1e-10);
    EXPECT_NEAR(k.k1_per_mm * k.k2_per_mm, k.gaussian_per_mm2, 1e-9 * std::abs(K));
    EXPECT_GE(k.k1_per_mm, k.k2_per_mm);
    EXPECT_GT(k.k2_per_mm, 0);  // convex
    EXPECT_NEAR(e.normal(x).dot(g.normalized()), 1.0, 1e-12);
  }
  // Oblate spheroid (a, a, c): at the equator the meridian curvature is a/c^2 and the parallel's
  // 1/a; at the pole both are c/a^2.
  const Ellipsoid oblate(10, 10, 4);
  const SurfaceCurvature eq = oblate.curvature({10, 0, 0});
  EXPECT_NEAR(eq.k1_per_mm, 10.0 / 16, 1e-12);
  EXPECT_NEAR(eq.k2_per_mm, 1.0 / 10, 1e-12);
  const SurfaceCurvature pole = oblate.curvature({0, 0, 4});
  EXPECT_NEAR(pole.k1_per_mm, 4.0 / 100, 1e-12);
  EXPECT_NEAR(pole.k2_per_mm, 4.0 / 100, 1e-12);
}

TEST(Ellipsoid, ClosestPointIsOptimalEverywhereIncludingSymmetryPlanes) {
  const Ellipsoid e(20, 10, 4);
  // A dense surface sample for a brute-force upper bound on the distance.
  const TriMesh dense = make_ellipsoid(20, 10, 4, 6);
  Rng rng(9);
  std::vector<Eigen::Vector3d> queries = {{0, 0, 0},  {1, 0, 0}, {0, 2, 0},    {0, 0, 1},
                                          {15, 0, 0}, {0, 0, 9}, {30, 0, 0},   {3, 4, 0},
                                          {0, 3, 1},  {2, 0, 1}, {-7, -2, 0.5}};
  for (int i = 0; i < 150; ++i) {
    const double scale = i < 75 ? 0.7 : 2.0;  // half inside, half outside
    queries.emplace_back(rng.uniform(-20, 20) * scale, rng.uniform(-10, 10) * scale,
                         rng.uniform(-4, 4) * scale);
  }
  for (const Eigen::Vector3d& q : queries) {
    const Eigen::Vector3d x = e.closest_point(q);
    EXPECT_NEAR((x.array() / e.semi_axes_mm().array()).square().sum(), 1.0, 1e-12) << q.transpose();
    const double d = (x - q).norm();
    EXPECT_NEAR(std::abs(e.signed_distance_mm(q)), d, 1e-12);
    const bool inside = (q.array() / e.semi_axes_mm().array()).square().sum() < 1;
    if (d > 1e-9) {
      EXPECT_EQ(e.signed_distance_mm(q) < 0, inside) << q.transpose();
    }
    double sampled = std::numeric_limits<double>::infinity();
    for (Eigen::Index v = 0; v < dense.V.rows(); ++v)
      sampled = std::min(sampled, (dense.V.row(v).transpose() - q).norm());
    EXPECT_LE(d, sampled + 1e-9) << q.transpose();
    // Lagrange condition: q - x is along the normal at x.
    if (d > 1e-9) {
      EXPECT_LT((q - x).normalized().cross(e.normal(x)).norm(), 1e-8) << q.transpose();
    }
  }
  EXPECT_NEAR(e.signed_distance_mm({0, 0, 0}), -4.0, 1e-12);  // the shortest semi-axis
}

TEST(Torus, CurvatureAtKnownParametersAndGaussBonnet) {
  const double R = 20, r = 7;
  const Torus torus(R, r);
  const SurfaceCurvature outer = torus.curvature({R + r, 0, 0});  // v = 0
  EXPECT_NEAR(outer.gaussian_per_mm2, 1 / (r * (R + r)), 1e-15);
  EXPECT_NEAR(outer.mean_per_mm, (R + 2 * r) / (2 * r * (R + r)), 1e-15);
  const SurfaceCurvature inner = torus.curvature({0, R - r, 0});  // v = pi
  EXPECT_NEAR(inner.gaussian_per_mm2, -1 / (r * (R - r)), 1e-15);
  EXPECT_NEAR(inner.mean_per_mm, (R - 2 * r) / (2 * r * (R - r)), 1e-15);
  const SurfaceCurvature top = torus.curvature({R, 0, r});  // v = pi/2
  EXPECT_NEAR(top.gaussian_per_mm2, 0, 1e-15);
  EXPECT_NEAR(top.mean_per_mm, 1 / (2 * r), 1e-15);
  EXPECT_NEAR(top.k1_per_mm, 1 / r, 1e-15);
  // The integral of K over a closed genus-1 surface is 2 pi chi = 0; the integral of H is
  // 2 pi^2 R (as 1/(2r) * area, cos v cancels). Face-centroid quadrature on a fine mesh.
  const TriMesh mesh = make_torus(R, r, 256, 96);
  double integral_K = 0, integral_H = 0, integral_abs_K = 0;
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
    const Eigen::Vector3d a = test::vertex(mesh, f, 0), b = test::vertex(mesh, f, 1),
                          c = test::vertex(mesh, f, 2);
    const double area = 0.5 * (b - a).cross(c - a).norm();
    const SurfaceCurvature k = torus.curvature((a + b + c) / 3);
    integral_K += k.gaussian_per_mm2 * area;
    integral_abs_K += std::abs(k.gaussian_per_mm2) * area;
    integral_H += k.mean_per_mm * area;
  }
  EXPECT_LT(std::abs(integral_K), 1e-3 * integral_abs_K);
  EXPECT_NEAR(integral_H / (2 * kPi * kPi * R), 1.0, 1e-3);
}

TEST(Torus, DistanceAgreesWithDenseParametricSampling) {
  const double R = 20, r = 7;
  const Torus torus(R, r);
  const TriMesh dense = make_torus(R, r, 720, 240);
  Rng rng(5);
  for (int i = 0; i < 100; ++i) {
    const Eigen::Vector3d q(rng.uniform(-35, 35), rng.uniform(-35, 35), rng.uniform(-12, 12));
    const Eigen::Vector3d x = torus.closest_point(q);
    EXPECT_NEAR(torus.signed_distance_mm(x), 0, 1e-12);
    EXPECT_NEAR(std::abs(torus.signed_distance_mm(q)), (x - q).norm(), 1e-11);
    double sampled = std::numeric_limits<double>::infinity();
    for (Eigen::Index v = 0; v < dense.V.rows(); ++v)
      sampled = std::min(sampled, (dense.V.row(v).transpose() - q).norm());
    EXPECT_LE((x - q).norm(), sampled + 1e-9);
    // Vertex sampling is within half the grid diagonal of the true closest point.
    EXPECT_LE(sampled - (x - q).norm(), 0.2);
  }
  EXPECT_NEAR(torus.signed_distance_mm({0, 0, 0}), std::hypot(R, 0.0) - r, 1e-12);
  EXPECT_NEAR(torus.signed_distance_mm({R, 0, 0}), -r, 1e-12);  // on the core circle
}

TEST(Capsule, CurvatureAndDistanceOnCylinderAndCaps) {
  const double r = 5, L = 30;
  const Capsule capsule(r, L);
  const SurfaceCurvature side = capsule.curvature({r, 0, 3});
  EXPECT_DOUBLE_EQ(side.mean_per_mm, 1 / (2 * r));
  EXPECT_DOUBLE_EQ(side.gaussian_per_mm2, 0);
  EXPECT_DOUBLE_EQ(side.k1_per_mm, 1 / r);
  EXPECT_DOUBLE_EQ(side.k2_per_mm, 0);
  const SurfaceCurvature cap = capsule.curvature({0, 0, L / 2 + r});
  EXPECT_DOUBLE_EQ(cap.mean_per_mm, 1 / r);
  EXPECT_DOUBLE_EQ(cap.gaussian_per_mm2, 1 / (r * r));
  EXPECT_DOUBLE_EQ(capsule.signed_distance_mm({0, 0, 0}), -r);
  EXPECT_DOUBLE_EQ(capsule.signed_distance_mm({10, 0, 2}), 10 - r);
  EXPECT_DOUBLE_EQ(capsule.signed_distance_mm({0, 0, L / 2 + 8}), 8 - r);
  EXPECT_DOUBLE_EQ(capsule.signed_distance_mm({3, 4, -L / 2 - 12}), 13 - r);
  EXPECT_TRUE(capsule.normal({0, 0, -40}).isApprox(Eigen::Vector3d(0, 0, -1)));
  EXPECT_TRUE(capsule.normal({2, 0, 1}).isApprox(Eigen::Vector3d(1, 0, 0)));
  // Integrated curvature: K dA totals 4 pi (Gauss-Bonnet, genus 0) with all of it on the caps.
  const TriMesh mesh = make_capsule(r, L, 128);
  double integral_K = 0;
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
    const Eigen::Vector3d a = test::vertex(mesh, f, 0), b = test::vertex(mesh, f, 1),
                          c = test::vertex(mesh, f, 2);
    integral_K += capsule.curvature((a + b + c) / 3).gaussian_per_mm2 * 0.5 * (b - a).cross(c - a).norm();
  }
  EXPECT_NEAR(integral_K / (4 * kPi), 1.0, 2e-3);
}

TEST(Sphere, ClosedFormsAndSignedDistance) {
  const Sphere s(4);
  EXPECT_DOUBLE_EQ(s.area_mm2(), 64 * kPi);
  EXPECT_DOUBLE_EQ(s.volume_mm3(), 256.0 / 3 * kPi);
  EXPECT_DOUBLE_EQ(s.signed_distance_mm({0, 3, 0}), -1);
  EXPECT_DOUBLE_EQ(s.signed_distance_mm({0, 0, 10}), 6);
  EXPECT_TRUE(s.closest_point({0, 0, 0}).isApprox(Eigen::Vector3d(0, 0, 4)));
  const SurfaceCurvature k = s.curvature({1, 1, 1});
  EXPECT_DOUBLE_EQ(k.mean_per_mm, 0.25);
  EXPECT_DOUBLE_EQ(k.gaussian_per_mm2, 1.0 / 16);
}

TEST(AnalyticShapes, InvalidArgumentsThrowWithTheNameOfTheArgument) {
  auto message_of = [](const std::function<void()>& f) -> std::string {
    try {
      f();
    } catch (const InvalidInput& e) {
      return e.what();
    }
    return "(no InvalidInput thrown)";
  };
  EXPECT_NE(message_of([] { Sphere(0); }).find("radius_mm"), std::string::npos);
  EXPECT_NE(message_of([] { Sphere(std::nan("")); }).find("radius_mm"), std::string::npos);
  EXPECT_NE(message_of([] { Ellipsoid(1, -2, 3); }).find("b_mm"), std::string::npos);
  EXPECT_NE(message_of([] { Torus(5, 5); }).find("minor_radius_mm"), std::string::npos);
  EXPECT_NE(message_of([] { Capsule(1, -1); }).find("cylinder_length_mm"), std::string::npos);
  EXPECT_NE(message_of([] { make_icosphere(1, 10); }).find("subdivision_level"), std::string::npos);
  EXPECT_NE(message_of([] { make_icosphere(1, -1); }).find("subdivision_level"), std::string::npos);
  EXPECT_NE(message_of([] { make_torus(5, 1, 2, 8); }).find("n_major"), std::string::npos);
  EXPECT_NE(message_of([] { make_capsule(1, 1, 3); }).find("resolution"), std::string::npos);
  EXPECT_NE(message_of([] { area_of_spheroid(0, 1); }).find("a_mm"), std::string::npos);
}

}  // namespace
}  // namespace osteon::sim
