#include "osteon/recon/remesh.h"

#include <Eigen/Geometry>  // Vector3d::cross (declared by Eigen/Core, defined here)
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "osteon/core/error.h"
#include "osteon/core/io.h"
#include "osteon/core/topology.h"
#include "osteon/metrics/mesh_deviation.h"
#include "osteon/sim/analytic_shapes.h"
#include "test_paths.h"

namespace osteon::recon {
namespace {

// The largest distance from the analytic surface of any point of the input tessellation,
// on a barycentric grid of each face (its vertices lie on the surface, its interior inside a
// convex region or outside a concave one).
double tessellation_error_mm(const TriMesh& mesh, const sim::AnalyticShape& shape) {
  constexpr int n = 8;
  double worst = 0;
  for (Eigen::Index f = 0; f < mesh.n_faces(); ++f) {
    const Eigen::Vector3d a = mesh.V.row(mesh.F(f, 0)), b = mesh.V.row(mesh.F(f, 1)), c = mesh.V.row(mesh.F(f, 2));
    for (int i = 0; i <= n; ++i)
      for (int j = 0; i + j <= n; ++j) {
        const Eigen::Vector3d p = a + (b - a) * (double(i) / n) + (c - a) * (double(j) / n);
        worst = std::max(worst, std::abs(shape.signed_distance_mm(p)));
      }
  }
  return worst;
}

double max_vertex_error_mm(const TriMesh& mesh, const sim::AnalyticShape& shape) {
  double worst = 0;
  for (Eigen::Index v = 0; v < mesh.n_vertices(); ++v)
    worst = std::max(worst, std::abs(shape.signed_distance_mm(mesh.V.row(v).transpose())));
  return worst;
}

double volume_mm3(const TriMesh& m) {
  double six_v = 0;
  for (Eigen::Index f = 0; f < m.n_faces(); ++f)
    six_v += Eigen::Vector3d(m.V.row(m.F(f, 0))).dot(Eigen::Vector3d(m.V.row(m.F(f, 1))).cross(Eigen::Vector3d(m.V.row(m.F(f, 2)))));
  return six_v / 6;
}

// The checks every successful level must pass, against its input and its options.
void expect_valid_level(const RemeshResult& r, const TriMesh& input, const RemeshOptions& o, std::int64_t genus) {
  ASSERT_TRUE(r.ok) << r.failure;
  const MeshTopology t = mesh_topology(r.mesh);
  EXPECT_TRUE(t.is_closed);
  EXPECT_TRUE(t.is_manifold);
  EXPECT_TRUE(t.is_oriented);
  ASSERT_TRUE(t.has_genus);
  EXPECT_EQ(t.genus, genus);
  EXPECT_EQ(r.genus, genus);
  EXPECT_EQ(r.n_components, t.n_components);
  EXPECT_GT(volume_mm3(r.mesh), 0) << "faces must point outward";
  EXPECT_EQ(r.n_vertices, r.mesh.n_vertices());
  EXPECT_EQ(r.n_triangles, r.mesh.n_faces());
  EXPECT_GE(r.share_angles_at_least_30, 0.99);
  EXPECT_GE(r.min_angle_deg, 0.0);
  // Every edge <= 2 * Delaunay ball radius <= 2 / sqrt(3) * edge_length; most near the bound.
  EXPECT_LE(r.max_edge_mm, 2.0 / std::sqrt(3.0) * o.edge_length_mm * (1 + 1e-9));
  EXPECT_GT(r.mean_edge_mm, 0.3 * o.edge_length_mm);
  EXPECT_LE(r.max_vertex_distance_mm, 1e-9 * (1 + input.V.cwiseAbs().maxCoeff()));
  EXPECT_LE(r.max_circumcentre_distance_mm, o.distance_mm * (1 + 1e-6));
  EXPECT_LE(r.max_deviation_mm, o.distance_mm);
  EXPECT_LE(r.facet_distance_mm, o.distance_mm);
  EXPECT_GE(r.n_rounds, 1);
  EXPECT_FALSE(r.engine.empty());
  EXPECT_GT(r.n_initial_points, 0);
}

TriMesh reversed(TriMesh m) {
  m.F.col(1).swap(m.F.col(2));
  return m;
}

TEST(LevelOfDetail, ParsesAndNames) {
  const LevelOfDetail l = parse_level_of_detail("0.5:0.05");
  EXPECT_DOUBLE_EQ(l.edge_length_mm, 0.5);
  EXPECT_DOUBLE_EQ(l.distance_mm, 0.05);
  EXPECT_EQ(level_of_detail_stem(l), "lod_0.500_0.050");
  EXPECT_EQ(level_of_detail_stem(parse_level_of_detail("2:0.2")), "lod_2.000_0.200");
  EXPECT_DOUBLE_EQ(parse_level_of_detail("1e0:1e-1").distance_mm, 0.1);
}

TEST(LevelOfDetail, RefusesBadSpecsNamingThem) {
  for (const std::string spec : {"", "1", "1:", ":0.1", "1:0.1:2", "a:0.1", "1:b", "0:0.1", "1:0", "-1:0.1", "1:nan",
                                 "inf:0.1", "1 :0.1", "1:0.1x"}) {
    try {
      (void)parse_level_of_detail(spec);
      ADD_FAILURE() << "accepted '" << spec << "'";
    } catch (const InvalidInput& e) {
      EXPECT_NE(std::string(e.what()).find("'" + spec + "'"), std::string::npos) << e.what();
    }
  }
}

TEST(RemeshOptions, RefusesBadValuesNamingTheField) {
  const auto message = [](const RemeshOptions& o) {
    try {
      check_options(o);
    } catch (const InvalidInput& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  RemeshOptions o;
  EXPECT_EQ(message(o), "");
  o.edge_length_mm = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NE(message(o).find("RemeshOptions::edge_length_mm"), std::string::npos);
  o = {};
  o.distance_mm = 0;
  EXPECT_NE(message(o).find("RemeshOptions::distance_mm"), std::string::npos);
  o = {};
  o.min_angle_deg = 31;
  EXPECT_NE(message(o).find("RemeshOptions::min_angle_deg"), std::string::npos);
  o = {};
  o.max_vertices = 3;
  EXPECT_NE(message(o).find("RemeshOptions::max_vertices"), std::string::npos);
  // remesh_delaunay checks them too, before looking at the mesh.
  o = {};
  o.edge_length_mm = -1;
  EXPECT_THROW(remesh_delaunay(sim::make_icosphere(10, 2), o), InvalidInput);
}

// Icosphere of radius 10 (5120 faces, edges ~0.66 mm, tessellation error ~0.0055 mm) at
// 1.5 mm edges and 0.05 mm curvature error: the size bound rules (sqrt(6 r d) = 1.7 mm > 1.5).
TEST(RemeshDelaunay, SphereIsClosedWellShapedAndOnTheSurface) {
  const sim::Sphere sphere(10);
  const TriMesh input = sim::make_icosphere(10, 4);
  RemeshOptions o;
  o.edge_length_mm = 1.5;
  o.distance_mm = 0.05;
  const RemeshResult r = remesh_delaunay(input, o);
  expect_valid_level(r, input, o, 0);
  EXPECT_EQ(r.n_components, 1);
  const double tess = tessellation_error_mm(input, sphere);
  EXPECT_LT(tess, 0.015);
  EXPECT_LE(max_vertex_error_mm(r.mesh, sphere), tess + 1e-9);
  // An equilateral facet with edges near 1.5 mm covers ~0.97 mm^2; the sphere 1257 mm^2.
  EXPECT_GT(r.n_triangles, 1000);
  EXPECT_LT(r.n_triangles, 6000);
  // Metro deviation from the input, both ways, within the curvature error asked for.
  metrics::MeshDeviationOptions d;
  d.sampling.sample_spacing_mm = 0.1;
  const metrics::MeshDeviationResult dev = metrics::mesh_deviation(r.mesh, input, d);
  EXPECT_LE(dev.hausdorff_mm, o.distance_mm);
  EXPECT_NEAR(dev.hausdorff_mm, r.max_deviation_mm, 0.1 * r.max_deviation_mm);  // two samplings, one distance
  EXPECT_GT(dev.hausdorff_mm, 0.1 * o.distance_mm);  // the facets really are chords
  // ...and from the analytic sphere: the remeshed facets are chords of a 10 mm sphere whose
  // circumradius is at most 1.5 / sqrt(3) mm: depth r - sqrt(r^2 - rho^2) <= 0.0376 mm.
  const double rho = 1.5 / std::sqrt(3.0), depth = 10 - std::sqrt(100 - rho * rho);
  double worst = 0;
  for (Eigen::Index i = 0; i < dev.a_to_b.samples.P.rows(); ++i)
    worst = std::max(worst, std::abs(sphere.signed_distance_mm(dev.a_to_b.samples.P.row(i).transpose())));
  EXPECT_LE(worst, depth + tess);
}

// Torus R 10, r 3 on a 120 x 40 grid: genus 1 must survive, the curvature bound rules on the
// inner equator (principal radii 3 and 7 mm).
TEST(RemeshDelaunay, TorusKeepsGenusOne) {
  const sim::Torus torus(10, 3);
  const TriMesh input = sim::make_torus(10, 3, 120, 40);
  RemeshOptions o;
  o.edge_length_mm = 1.0;
  o.distance_mm = 0.02;
  const RemeshResult r = remesh_delaunay(input, o);
  expect_valid_level(r, input, o, 1);
  const double tess = tessellation_error_mm(input, torus);
  EXPECT_LT(tess, 0.015);
  EXPECT_LE(max_vertex_error_mm(r.mesh, torus), tess + 1e-9);
  metrics::MeshDeviationOptions d;
  d.sampling.sample_spacing_mm = 0.1;
  const metrics::MeshDeviationResult dev = metrics::mesh_deviation(r.mesh, input, d);
  EXPECT_LE(dev.hausdorff_mm, o.distance_mm);
  EXPECT_NEAR(dev.hausdorff_mm, r.max_deviation_mm, 0.1 * r.max_deviation_mm);  // two samplings, one distance
  double worst = 0;
  for (Eigen::Index i = 0; i < dev.a_to_b.samples.P.rows(); ++i)
    worst = std::max(worst, std::abs(torus.signed_distance_mm(dev.a_to_b.samples.P.row(i).transpose())));
  EXPECT_LE(worst, o.distance_mm + tess);
}

TEST(RemeshDelaunay, SameInputSameOutputBitForBit) {
  const TriMesh input = sim::make_torus(10, 3, 60, 20);
  RemeshOptions o;
  o.edge_length_mm = 1.5;
  o.distance_mm = 0.1;
  const RemeshResult a = remesh_delaunay(input, o);
  const RemeshResult b = remesh_delaunay(input, o);
  ASSERT_TRUE(a.ok) << a.failure;
  ASSERT_EQ(a.mesh.V.rows(), b.mesh.V.rows());
  ASSERT_EQ(a.mesh.F.rows(), b.mesh.F.rows());
  EXPECT_TRUE(a.mesh.V == b.mesh.V);
  EXPECT_TRUE(a.mesh.F == b.mesh.F);
  // Another seed starts from other vertices: another (equally valid) mesh.
  o.seed = 2;
  const RemeshResult c = remesh_delaunay(input, o);
  ASSERT_TRUE(c.ok) << c.failure;
  EXPECT_FALSE(c.mesh.V.rows() == a.mesh.V.rows() && c.mesh.V == a.mesh.V);
}

// Inward faces and two components: the domain's inside test does not care about the input
// orientation, the output faces point outward; every component gets initial points.
TEST(RemeshDelaunay, InwardInputAndTwoComponents) {
  TriMesh one = reversed(sim::make_icosphere(5, 3));
  TriMesh two = one;
  two.V.col(0).array() += 20;
  TriMesh both;
  both.V.resize(one.V.rows() * 2, 3);
  both.V << one.V, two.V;
  both.F.resize(one.F.rows() * 2, 3);
  both.F << one.F, (two.F.array() + static_cast<std::int32_t>(one.V.rows())).matrix();
  RemeshOptions o;
  o.edge_length_mm = 1.0;
  o.distance_mm = 0.1;
  const RemeshResult r = remesh_delaunay(both, o);
  expect_valid_level(r, both, o, 0);
  EXPECT_EQ(r.n_input_components, 2);
  EXPECT_EQ(r.n_components, 2);
  EXPECT_EQ(r.n_initial_points, 24);
}

TEST(RemeshDelaunay, RefusesOpenAndNonManifoldMeshesNamingTheProblem) {
  TriMesh open = sim::make_icosphere(10, 2);
  open.F.conservativeResize(open.F.rows() - 1, 3);  // one triangular hole
  try {
    (void)remesh_delaunay(open);
    ADD_FAILURE() << "accepted an open mesh";
  } catch (const InvalidInput& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("not closed (1 boundary loop, 3 boundary edges"), std::string::npos) << m;
  }
  TriMesh doubled = sim::make_icosphere(10, 2);
  doubled.F.conservativeResize(doubled.F.rows() + 1, 3);
  doubled.F.row(doubled.F.rows() - 1) = doubled.F.row(0).reverse();  // a back-to-back copy
  try {
    (void)remesh_delaunay(doubled);
    ADD_FAILURE() << "accepted a non-manifold mesh";
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("3 non-manifold edges"), std::string::npos) << e.what();
  }
  TriMesh flipped = sim::make_icosphere(10, 2);
  flipped.F.row(0) = flipped.F.row(0).reverse().eval();
  EXPECT_THROW(remesh_delaunay(flipped), InvalidInput);
  TriMesh nan = sim::make_icosphere(10, 2);
  nan.V(0, 0) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(remesh_delaunay(nan), InvalidInput);
}

TEST(RemeshDelaunay, TooFineALevelStopsAtTheVertexCap) {
  RemeshOptions o;
  o.edge_length_mm = 0.2;
  o.distance_mm = 0.01;
  o.max_vertices = 500;
  const RemeshResult r = remesh_delaunay(sim::make_icosphere(10, 3), o);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.failure.find("max_vertices"), std::string::npos) << r.failure;
  ASSERT_FALSE(r.diagnostics.empty());
  EXPECT_EQ(r.diagnostics.back().code, "remesh.failed");
}

// A real bone (the Visible Human Female talus, 11 074 faces) at the coarse level 2:0.2.
TEST(RemeshDelaunay, TalusAtCoarseLevel) {
  const TriMesh input = read_mesh(test::fixture_path("bones/talus_L_VHF.ply"));
  const MeshTopology t = mesh_topology(input);
  ASSERT_TRUE(t.has_genus);
  RemeshOptions o;
  o.edge_length_mm = 2.0;
  o.distance_mm = 0.2;
  const RemeshResult r = remesh_delaunay(input, o);
  expect_valid_level(r, input, o, t.genus);
  metrics::MeshDeviationOptions d;
  d.sampling.sample_spacing_mm = 0.25;
  const metrics::MeshDeviationResult dev = metrics::mesh_deviation(r.mesh, input, d);
  EXPECT_LE(dev.hausdorff_mm, o.distance_mm);
  EXPECT_NEAR(dev.hausdorff_mm, r.max_deviation_mm, 0.1 * r.max_deviation_mm);  // two samplings, one distance
  EXPECT_LT(dev.mean_mm, 0.5 * o.distance_mm);
}

}  // namespace
}  // namespace osteon::recon
