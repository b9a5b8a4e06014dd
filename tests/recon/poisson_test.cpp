#include "osteon/recon/poisson.h"

#include <Eigen/Geometry>
#include <gtest/gtest.h>
#include <pthread.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "osteon/core/error.h"
#include "osteon/core/topology.h"
#include "osteon/sim/analytic_shapes.h"

namespace osteon::recon {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kR = 10.0;  // sphere radius [mm]
// Far from the origin, as a bone in scanner coordinates: the engine works in float.
const Eigen::Vector3d kCentre(120.0, -80.0, 45.0);

// n points of a Fibonacci spiral on the sphere (near-uniform, deterministic) with the exact
// outward normals of sim::Sphere; points with z above cap_z_mm (sphere frame) left out.
PointCloud sphere_samples(int n, double cap_z_mm = std::numeric_limits<double>::infinity()) {
  const sim::Sphere sphere(kR);
  const double golden = kPi * (3.0 - std::sqrt(5.0));
  PointCloud c;
  c.P.resize(n, 3);
  c.N.resize(n, 3);
  Eigen::Index k = 0;
  for (int i = 0; i < n; ++i) {
    const double z = 1.0 - 2.0 * (i + 0.5) / n, rho = std::sqrt(1.0 - z * z), t = golden * i;
    const Eigen::Vector3d p = kR * Eigen::Vector3d(rho * std::cos(t), rho * std::sin(t), z);
    if (p.z() > cap_z_mm) continue;
    c.P.row(k) = (p + kCentre).transpose();
    c.N.row(k) = sphere.normal(p).transpose();
    ++k;
  }
  c.P.conservativeResize(k, 3);
  c.N.conservativeResize(k, 3);
  return c;
}

// volume_share: the enclosed volume over the sphere's, within 1%.
void expect_closed_outward(const TriMesh& m, double volume_share = 1.0) {
  const MeshTopology t = mesh_topology(m);
  EXPECT_TRUE(t.is_closed);
  EXPECT_TRUE(t.is_manifold);
  EXPECT_TRUE(t.is_oriented);
  EXPECT_EQ(t.n_components, 1);
  ASSERT_TRUE(t.has_genus);
  EXPECT_EQ(t.genus, 0);
  // Outward: positive volume about the centre.
  double volume = 0;
  for (Eigen::Index f = 0; f < m.F.rows(); ++f) {
    const Eigen::Vector3d a = m.V.row(m.F(f, 0)).transpose() - kCentre;
    const Eigen::Vector3d b = m.V.row(m.F(f, 1)).transpose() - kCentre;
    const Eigen::Vector3d c = m.V.row(m.F(f, 2)).transpose() - kCentre;
    volume += a.dot(b.cross(c)) / 6.0;
  }
  const double sphere = 4.0 / 3.0 * kPi * kR * kR * kR;
  EXPECT_NEAR(volume / sphere, volume_share, 0.01);
}

PoissonOptions options(int depth) {
  PoissonOptions o;
  o.depth = depth;
  return o;
}

TEST(Poisson, SphereIsClosedAndOnTheSphere) {
  const PointCloud cloud = sphere_samples(20000);
  const PoissonResult r = reconstruct_poisson(cloud, options(6));
  expect_closed_outward(r.mesh);
  EXPECT_EQ(r.depth_used, 6);
  EXPECT_EQ(r.scale_used, 1.1);
  EXPECT_TRUE(r.diagnostics.empty());
  // Finest cell h = 1.1 * (largest extent of the samples) / 2^6, the extent just under 2R.
  const double h = 1.1 * (cloud.P.colwise().maxCoeff() - cloud.P.colwise().minCoeff()).maxCoeff() / 64.0;
  EXPECT_NEAR(r.cell_width_mm, h, 1e-12);
  EXPECT_NEAR(h, 1.1 * 2.0 * kR / 64.0, 1e-3);
  // Measured (h = 0.344 mm): mean |r - R| = 0.0010 mm (h / 350), max 0.0045 mm (h / 75): the
  // B-spline fit of the iso-value puts vertices well inside a cell (exact normals, no noise).
  // Asserted with margin: mean below h / 50, max below h / 10.
  double sum = 0, worst = 0;
  for (Eigen::Index v = 0; v < r.mesh.V.rows(); ++v) {
    const double e = std::abs((r.mesh.V.row(v).transpose() - kCentre).norm() - kR);
    sum += e;
    worst = std::max(worst, e);
  }
  const double mean = sum / static_cast<double>(r.mesh.V.rows());
  EXPECT_LT(mean, h / 50.0);
  EXPECT_LT(worst, h / 10.0);
  // Area within 1% of 4 pi R^2; every vertex supported by a full sample.
  EXPECT_NEAR(r.area_mm2, 4.0 * kPi * kR * kR, 0.01 * 4.0 * kPi * kR * kR);
  EXPECT_EQ(r.unsupported_vertices, 0u);
  EXPECT_EQ(r.unsupported_area_share, 0.0);
  const ScalarField* support = find_scalar(r.mesh.scalars, "support_distance_mm");
  const ScalarField* unsupported = find_scalar(r.mesh.scalars, "unsupported");
  ASSERT_NE(support, nullptr);
  ASSERT_NE(unsupported, nullptr);
  EXPECT_EQ(support->values.size(), r.mesh.V.rows());
  // Spacing of 20000 spiral points on the sphere: about sqrt(4 pi R^2 / n) = 0.25 mm.
  EXPECT_GT(r.median_spacing_mm, 0.18);
  EXPECT_LT(r.median_spacing_mm, 0.30);
  EXPECT_LT(support->values.maxCoeff(), 0.35);
  EXPECT_DOUBLE_EQ(r.unsupported_distance_mm, std::max(4 * r.median_spacing_mm, 1.5 * h));
}

TEST(Poisson, MissingCapIsUnsupported) {
  // Samples only below z = 0.6 R: the cap above (polar angle < acos 0.6 = 53.1 deg) has none,
  // and Poisson closes it anyway. The cap's analytic share of the sphere: (1 - 0.6) / 2 = 0.2.
  const double cap_z = 0.6 * kR;
  const PointCloud cloud = sphere_samples(20000, cap_z);
  PoissonOptions o = options(6);
  o.unsupported_distance_mm = 0.5;
  const PoissonResult r = reconstruct_poisson(cloud, o);
  // The invented cap is flatter than the sphere: measured 97.8% of its volume.
  expect_closed_outward(r.mesh, 0.978);
  // The cube of scale 1.1 over the samples' box (top at z = 0.6 R) ends below the sphere's top:
  // the first surface was cut open, the second, in a cube twice as large, one level deeper, closed.
  EXPECT_EQ(r.depth_used, 7);
  EXPECT_EQ(r.scale_used, 2.2);
  ASSERT_EQ(r.diagnostics.size(), 1u);
  EXPECT_EQ(r.diagnostics[0].code, "recon.poisson.cube_enlarged");
  const ScalarField* support = find_scalar(r.mesh.scalars, "support_distance_mm");
  const ScalarField* unsupported = find_scalar(r.mesh.scalars, "unsupported");
  ASSERT_NE(support, nullptr);
  ASSERT_NE(unsupported, nullptr);
  EXPECT_EQ(r.unsupported_distance_mm, 0.5);
  // A vertex above the rim is unsupported when it is farther than 0.5 mm from the rim circle;
  // below the rim, all are supported. 1 mm of margin on either side of the rim.
  const double rim = std::acos(0.6);
  std::size_t cap_vertices = 0;
  for (Eigen::Index v = 0; v < r.mesh.V.rows(); ++v) {
    const Eigen::Vector3d p = r.mesh.V.row(v).transpose() - kCentre;
    const double polar = std::acos(std::clamp(p.z() / p.norm(), -1.0, 1.0));
    if (polar < rim - 1.0 / kR) {
      EXPECT_EQ(unsupported->values[v], 1.0) << "cap vertex " << v << " at " << p.transpose();
      ++cap_vertices;
    } else if (polar > rim + 1.0 / kR) {
      EXPECT_EQ(unsupported->values[v], 0.0) << "sampled vertex " << v << " at " << p.transpose();
    }
  }
  EXPECT_GT(cap_vertices, 300u);  // measured 507
  // The unsupported region ends 0.5 mm inside the rim (the rim samples support a band): on the
  // sphere that is the cap of polar radius rim - 0.5 / R, share (1 - cos(rim - 0.05)) / 2 =
  // 0.180. The invented surface is flatter than the sphere (measured share 0.164), so 15%.
  const double expected = (1.0 - std::cos(rim - 0.5 / kR)) / 2.0;
  EXPECT_NEAR(r.unsupported_area_share, expected, 0.15 * expected);
  EXPECT_GT(r.unsupported_vertices, cap_vertices);
}

std::size_t default_thread_stack_bytes() {
  pthread_attr_t attr;
  EXPECT_EQ(pthread_getattr_default_np(&attr), 0);
  std::size_t size = 0;
  EXPECT_EQ(pthread_attr_getstacksize(&attr, &size), 0);
  pthread_attr_destroy(&attr);
  return size;
}

// threads = 1 builds the k-d tree after the engine, threads > 1 beside it (the engine on one
// thread either way): the same mesh and fields to the bit, run after run. The engine's 1 MiB
// thread stacks are the process default only during the call.
TEST(Poisson, BitIdenticalForAnyThreadCountAndRun) {
  const PointCloud cloud = sphere_samples(5000);
  PoissonOptions o = options(6);
  const std::size_t stack_before = default_thread_stack_bytes();
  o.threads = 1;
  const PoissonResult a = reconstruct_poisson(cloud, o);
  o.threads = 2;
  const PoissonResult b = reconstruct_poisson(cloud, o);
  const PoissonResult c = reconstruct_poisson(cloud, o);
  EXPECT_EQ(default_thread_stack_bytes(), stack_before);
  EXPECT_EQ(a.engine_threads, 1);
  EXPECT_EQ(b.engine_threads, 1);
  for (const PoissonResult* x : {&b, &c}) {
    ASSERT_EQ(x->mesh.V.rows(), a.mesh.V.rows());
    ASSERT_EQ(x->mesh.F.rows(), a.mesh.F.rows());
    EXPECT_TRUE(x->mesh.V == a.mesh.V);
    EXPECT_TRUE(x->mesh.F == a.mesh.F);
    ASSERT_EQ(x->mesh.scalars.size(), 2u);
    EXPECT_TRUE(x->mesh.scalars[0].values == a.mesh.scalars[0].values);
    EXPECT_TRUE(x->mesh.scalars[1].values == a.mesh.scalars[1].values);
    EXPECT_EQ(x->unsupported_area_share, a.unsupported_area_share);
    EXPECT_EQ(x->unsupported_distance_mm, a.unsupported_distance_mm);
    EXPECT_EQ(x->median_spacing_mm, a.median_spacing_mm);
  }
}

// Disabled: OpenMP threads spin at barriers, so on a loaded 2-core CI machine this takes a minute.
TEST(Poisson, DISABLED_NonDeterministicModeSaysSo) {
  const PointCloud cloud = sphere_samples(5000);
  PoissonOptions o = options(6);
  o.deterministic = false;
  o.threads = 2;
  const PoissonResult r = reconstruct_poisson(cloud, o);
  EXPECT_EQ(r.engine_threads, 2);
  ASSERT_FALSE(r.diagnostics.empty());
  EXPECT_EQ(r.diagnostics.back().code, "recon.poisson.nondeterministic");
  expect_closed_outward(r.mesh);
}

void expect_invalid(const PointCloud& cloud, const PoissonOptions& o, const std::string& part) {
  try {
    reconstruct_poisson(cloud, o);
    FAIL() << "no exception, expected one with '" << part << "'";
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
  }
}

TEST(Poisson, BadInputIsRefused) {
  PointCloud cloud = sphere_samples(200);
  PointCloud no_normals = cloud;
  no_normals.N.resize(0, 3);
  expect_invalid(no_normals, {}, "has no normals");
  expect_invalid(PointCloud{}, {}, "empty");
  PointCloud few = sphere_samples(5);
  expect_invalid(few, {}, "at least 10");
  PointCloud nan = cloud;
  nan.P(3, 1) = std::numeric_limits<double>::quiet_NaN();
  expect_invalid(nan, {}, "finite");
  PointCloud nan_normal = cloud;
  nan_normal.N(3, 1) = std::numeric_limits<double>::quiet_NaN();
  expect_invalid(nan_normal, {}, "normal row 3 is not finite");
  PointCloud zero_normals = cloud;
  zero_normals.N.setZero();
  expect_invalid(zero_normals, {}, "non-zero normal");
  PointCloud one_point = cloud;
  for (Eigen::Index i = 0; i < one_point.P.rows(); ++i) one_point.P.row(i) = kCentre.transpose();
  expect_invalid(one_point, {}, "one position");
  PoissonOptions o;
  o.depth = 1;
  expect_invalid(cloud, o, "PoissonOptions::depth");
  o = {};
  o.scale = 0.9;
  expect_invalid(cloud, o, "PoissonOptions::scale");
  o = {};
  o.threads = -1;
  expect_invalid(cloud, o, "PoissonOptions::threads");
  o = {};
  o.unsupported_distance_mm = -1;
  expect_invalid(cloud, o, "PoissonOptions::unsupported_distance_mm");
}

}  // namespace
}  // namespace osteon::recon
