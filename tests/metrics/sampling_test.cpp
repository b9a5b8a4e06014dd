// Surface sampling (Metro style): weights, positions, the rule behind the weights, determinism.
#include "osteon/metrics/surface_sampling.h"

#include <Eigen/Geometry>
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <set>
#include <utility>

#include "osteon/core/error.h"
#include "osteon/core/io.h"
#include "osteon/sim/analytic_shapes.h"
#include "test_paths.h"

namespace osteon::metrics {
namespace {

// Face areas by the documented formula, summed in long double: the reference for the weights.
long double reference_area(const TriMesh& m) {
  long double total = 0;
  for (Eigen::Index f = 0; f < m.n_faces(); ++f) {
    const Eigen::Vector3d a = m.V.row(m.F(f, 0)), b = m.V.row(m.F(f, 1)), c = m.V.row(m.F(f, 2));
    total += 0.5L * static_cast<long double>((b - a).cross(c - a).norm());
  }
  return total;
}

long double sum_long(const Eigen::VectorXd& x) {
  long double total = 0;
  for (Eigen::Index i = 0; i < x.size(); ++i) total += x[i];
  return total;
}

TriMesh talus() { return read_mesh(test::fixture_path("bones/talus_L_VHF.ply")); }

// A triangle with corners far from the origin (as the VHF bones) and one obtuse angle.
TriMesh one_triangle() {
  TriMesh m;
  m.V.resize(3, 3);
  m.V << 500.0, 300.0, 900.0,  //
      503.1, 300.2, 900.4,     //
      500.9, 301.3, 899.8;
  m.F.resize(1, 3);
  m.F << 0, 1, 2;
  return m;
}

// Squared distance from p to triangle abc's plane, relative to its size; and whether the
// barycentrics are a convex combination reproducing p.
void expect_on_face(const TriMesh& m, const SurfaceSamples& S, Eigen::Index s, double tol_mm) {
  const int f = S.face[s];
  ASSERT_GE(f, 0);
  ASSERT_LT(f, m.n_faces());
  const Eigen::Vector3d b = S.barycentric.row(s);
  EXPECT_GE(b.minCoeff(), 0.0) << "sample " << s;
  EXPECT_LE(b.maxCoeff(), 1.0) << "sample " << s;
  EXPECT_NEAR(b.sum(), 1.0, 1e-14) << "sample " << s;
  Eigen::Vector3d q = Eigen::Vector3d::Zero();
  for (int c = 0; c < 3; ++c) q += b[c] * m.V.row(m.F(f, c)).transpose();
  EXPECT_LE((q - S.P.row(s).transpose()).norm(), tol_mm) << "sample " << s << " face " << f;
}

TEST(SurfaceSampling, WeightsSumToTheMeshAreaOnAnalyticAndRealMeshes) {
  for (const TriMesh& m : {sim::make_icosphere(10, 3), sim::make_torus(20, 5, 48, 16), sim::make_capsule(4, 20, 24),
                           talus(), one_triangle()}) {
    for (double spacing : {0.3, 1.0, 7.0}) {
      SurfaceSamplingOptions o;
      o.sample_spacing_mm = spacing;
      const SurfaceSamples S = sample_surface(m, o);
      const long double area = reference_area(m);
      EXPECT_NEAR(static_cast<double>(sum_long(S.weight_mm2) / area), 1.0, 1e-12) << "spacing " << spacing;
      EXPECT_NEAR(S.area_mm2 / static_cast<double>(area), 1.0, 1e-14);
      EXPECT_GT(S.weight_mm2.minCoeff(), 0.0);
      // Each face's own entries sum to that face's area (the rule of the header).
      for (Eigen::Index f = 0; f < m.n_faces(); f += 7) {
        long double w = 0;
        for (std::int64_t e = S.face_node_offset[f]; e < S.face_node_offset[f + 1]; ++e) w += S.face_node_weight_mm2[e];
        const Eigen::Vector3d a = m.V.row(m.F(f, 0)), b = m.V.row(m.F(f, 1)), c = m.V.row(m.F(f, 2));
        EXPECT_NEAR(static_cast<double>(w), 0.5 * (b - a).cross(c - a).norm(), 1e-13 * (1 + static_cast<double>(w)));
      }
      EXPECT_LE(S.max_subedge_mm, spacing * (1 + 1e-15));
      EXPECT_DOUBLE_EQ(S.covering_radius_mm, S.max_subedge_mm / std::sqrt(3.0));
    }
  }
}

TEST(SurfaceSampling, SamplesLieOnTheirFacesWithTheDocumentedKindsAndOrder) {
  const TriMesh m = talus();
  SurfaceSamplingOptions o;
  o.sample_spacing_mm = 0.6;
  const SurfaceSamples S = sample_surface(m, o);
  ASSERT_EQ(S.size(), S.n_vertex_samples + S.n_edge_samples + S.n_face_samples);
  EXPECT_EQ(S.n_vertex_samples, m.n_vertices());  // the talus has no unreferenced vertex
  EXPECT_GT(S.n_edge_samples, 0);
  EXPECT_GT(S.n_face_samples, 0);
  for (Eigen::Index s = 0; s < S.size(); ++s) expect_on_face(m, S, s, 1e-12 * 1000);
  // Vertex samples are the vertices, in order, on the lowest face using them.
  std::vector<int> lowest_face(static_cast<std::size_t>(m.n_vertices()), -1);
  for (Eigen::Index f = m.n_faces() - 1; f >= 0; --f) {
    for (int c = 0; c < 3; ++c) lowest_face[static_cast<std::size_t>(m.F(f, c))] = static_cast<int>(f);
  }
  for (Eigen::Index v = 0; v < m.n_vertices(); ++v) {
    const int s = S.vertex_sample[v];
    ASSERT_EQ(s, v);
    EXPECT_EQ(S.kind[static_cast<std::size_t>(s)], SampleKind::Vertex);
    EXPECT_EQ((S.P.row(s) - m.V.row(v)).norm(), 0.0);
    EXPECT_EQ(S.face[s], lowest_face[static_cast<std::size_t>(v)]);
  }
  // Edge samples lie inside an edge (exactly two non-zero barycentrics); face samples inside.
  for (Eigen::Index s = S.n_vertex_samples; s < S.size(); ++s) {
    const Eigen::Vector3d b = S.barycentric.row(s);
    const int zeros = (b.array() == 0).count();
    if (s < S.n_vertex_samples + S.n_edge_samples) {
      EXPECT_EQ(S.kind[static_cast<std::size_t>(s)], SampleKind::Edge);
      EXPECT_EQ(zeros, 1) << s;
    } else {
      EXPECT_EQ(S.kind[static_cast<std::size_t>(s)], SampleKind::Face);
      EXPECT_EQ(zeros, 0) << s;
    }
  }
  // No two samples at the same place: shared vertices and edge nodes were merged.
  std::set<std::tuple<double, double, double>> seen;
  for (Eigen::Index s = 0; s < S.size(); ++s) seen.insert({S.P(s, 0), S.P(s, 1), S.P(s, 2)});
  EXPECT_EQ(static_cast<Eigen::Index>(seen.size()), S.size());
}

// The lattice counts of one face and the composite linear rule's weights, by hand.
TEST(SurfaceSampling, OneTriangleHasTheLatticeOfItsLongestEdge) {
  const TriMesh m = one_triangle();
  const Eigen::Vector3d a = m.V.row(0), b = m.V.row(1), c = m.V.row(2);
  const double longest = std::max({(b - a).norm(), (c - b).norm(), (a - c).norm()});
  const double A = 0.5 * (b - a).cross(c - a).norm();
  SurfaceSamplingOptions o;
  o.sample_spacing_mm = 0.5;
  const SurfaceSamples S = sample_surface(m, o);
  const int n = static_cast<int>(std::ceil(longest / 0.5));
  ASSERT_EQ(S.face_divisions[0], n);
  EXPECT_EQ(S.n_vertex_samples, 3);
  EXPECT_EQ(S.n_edge_samples, 3 * (n - 1));
  EXPECT_EQ(S.n_face_samples, (n - 1) * (n - 2) / 2);
  const double unit = A / (n * n);
  for (Eigen::Index s = 0; s < S.size(); ++s) {
    const double expected = s < 3 ? unit / 3 : (s < 3 + 3 * (n - 1) ? unit : 2 * unit);
    EXPECT_NEAR(S.weight_mm2[s], expected, 1e-15 * A) << s;
    expect_on_face(m, S, s, 1e-12);
  }
  EXPECT_NEAR(S.max_subedge_mm, longest / n, 1e-15 * longest);
}

// Two faces with different divisions share the nodes their edge lattices have in common.
TEST(SurfaceSampling, SharedEdgeNodesAreMergedAcrossDifferentDivisions) {
  TriMesh m;
  m.V.resize(4, 3);
  m.V << 0, 0, 0,  //
      4, 0, 0,     //
      2, 1, 0,     //
      2, -8, 0;    // a long thin second face: more divisions than the first
  m.F.resize(2, 3);
  m.F << 0, 1, 2,  //
      1, 0, 3;
  SurfaceSamplingOptions o;
  o.sample_spacing_mm = 2.0;
  const SurfaceSamples S = sample_surface(m, o);
  const int n0 = S.face_divisions[0], n1 = S.face_divisions[1];
  ASSERT_EQ(n0, 2);  // longest edge 4
  ASSERT_EQ(n1, 5);  // longest edge sqrt(68) = 8.25
  // Edge {0, 1}: face 0 has t = 1/2, face 1 has t = k/5; none in common: 1 + 4 samples.
  int on_shared = 0;
  for (Eigen::Index s = S.n_vertex_samples; s < S.n_vertex_samples + S.n_edge_samples; ++s) {
    if (S.P(s, 1) == 0.0 && S.P(s, 2) == 0.0) {
      ++on_shared;
      EXPECT_EQ(S.face[s], 0);  // the lowest face on the edge
    }
  }
  EXPECT_EQ(on_shared, 1 + 4);
  // Divisions 2 and 4 share t = 1/2: one sample carrying both faces' weights.
  m.V.row(3) << 2, -7, 0;
  const SurfaceSamples U = sample_surface(m, o);
  ASSERT_EQ(U.face_divisions[0], 2);
  ASSERT_EQ(U.face_divisions[1], 4);  // longest edge sqrt(53) = 7.28
  std::vector<double> t_seen;
  for (Eigen::Index s = U.n_vertex_samples; s < U.n_vertex_samples + U.n_edge_samples; ++s) {
    if (U.P(s, 1) != 0.0) continue;
    t_seen.push_back(U.P(s, 0) / 4);
    const double A0 = 4.0 * 1.0 / 2, A1 = 4.0 * 7.0 / 2;
    EXPECT_NEAR(U.weight_mm2[s], (U.P(s, 0) == 2.0 ? A0 / 4 : 0.0) + A1 / 16, 1e-15) << U.P(s, 0);
  }
  EXPECT_EQ(t_seen, (std::vector<double>{0.25, 0.5, 0.75}));
  EXPECT_NEAR(static_cast<double>(sum_long(U.weight_mm2)), 4.0 * 8.0 / 2, 1e-13);
}

TEST(SurfaceSampling, WeightedSumIsExactForLinearFunctions) {
  // A linear function (x + 2y - z + 100) is integrated exactly by the rule at every spacing:
  // its integral over a face is the face area times its value at the centroid.
  const TriMesh m = sim::make_icosphere(10, 2);
  long double exact = 0;
  for (Eigen::Index f = 0; f < m.n_faces(); ++f) {
    const Eigen::Vector3d a = m.V.row(m.F(f, 0)), b = m.V.row(m.F(f, 1)), c = m.V.row(m.F(f, 2));
    const Eigen::Vector3d centroid = (a + b + c) / 3;
    exact += 0.5L * (b - a).cross(c - a).norm() * (centroid.x() + 2 * centroid.y() - centroid.z() + 100);
  }
  for (double spacing : {5.0, 1.0, 0.3}) {
    SurfaceSamplingOptions o;
    o.sample_spacing_mm = spacing;
    const SurfaceSamples S = sample_surface(m, o);
    long double sum = 0;
    for (Eigen::Index s = 0; s < S.size(); ++s) sum += S.weight_mm2[s] * (S.P(s, 0) + 2 * S.P(s, 1) - S.P(s, 2) + 100);
    EXPECT_NEAR(static_cast<double>(sum / exact), 1.0, 1e-13) << spacing;
  }
}

TEST(SurfaceSampling, DeterministicAndIndependentOfThreadCount) {
  const TriMesh m = talus();
  SurfaceSamplingOptions o;
  o.sample_spacing_mm = 0.5;
  SurfaceSamples one, two;
  {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, 1);
    one = sample_surface(m, o);
  }
  {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, 2);
    two = sample_surface(m, o);
  }
  const SurfaceSamples again = sample_surface(m, o);
  for (const SurfaceSamples* x : {static_cast<const SurfaceSamples*>(&two), &again}) {
    ASSERT_EQ(x->size(), one.size());
    EXPECT_TRUE((x->P.array() == one.P.array()).all());
    EXPECT_TRUE((x->weight_mm2.array() == one.weight_mm2.array()).all());
    EXPECT_TRUE((x->barycentric.array() == one.barycentric.array()).all());
    EXPECT_TRUE((x->face.array() == one.face.array()).all());
    EXPECT_EQ(x->face_node_sample, one.face_node_sample);
    EXPECT_EQ(x->face_node_weight_mm2, one.face_node_weight_mm2);
  }
}

TEST(SurfaceSampling, FaceAndVertexReductions) {
  const TriMesh m = sim::make_icosphere(5, 1);
  SurfaceSamplingOptions o;
  o.sample_spacing_mm = 0.4;
  const SurfaceSamples S = sample_surface(m, o);
  // The z coordinate of every sample: per vertex it is the vertex's z, per face the max is the
  // largest corner z (z is linear on a face) and the mean is the centroid's z (exact rule).
  const Eigen::VectorXd z = S.P.col(2);
  const Eigen::VectorXd per_vertex = vertex_values(S, z);
  EXPECT_TRUE((per_vertex.array() == m.V.col(2).array()).all());
  const Eigen::VectorXd fmax = face_max(S, z), fmean = face_mean(S, z);
  for (Eigen::Index f = 0; f < m.n_faces(); ++f) {
    const double z0 = m.V(m.F(f, 0), 2), z1 = m.V(m.F(f, 1), 2), z2 = m.V(m.F(f, 2), 2);
    EXPECT_EQ(fmax[f], std::max({z0, z1, z2}));
    EXPECT_NEAR(fmean[f], (z0 + z1 + z2) / 3, 1e-13);
  }
  EXPECT_THROW(face_mean(S, Eigen::VectorXd::Zero(3)), InvalidInput);
}

TEST(SurfaceSampling, DegenerateInputs) {
  // An isolated vertex gets no sample; a zero-area face (repeated index) gets zero weights.
  TriMesh m;
  m.V.resize(5, 3);
  m.V << 0, 0, 0,  //
      1, 0, 0,     //
      0, 1, 0,     //
      9, 9, 9,     // isolated
      0, 0, 3;
  m.F.resize(2, 3);
  m.F << 0, 1, 2,  //
      0, 4, 0;     // a segment 0-4 written as a triangle
  SurfaceSamplingOptions o;
  o.sample_spacing_mm = 0.5;
  const SurfaceSamples S = sample_surface(m, o);
  EXPECT_EQ(S.vertex_sample[3], -1);
  EXPECT_EQ(S.n_vertex_samples, 4);
  EXPECT_NEAR(static_cast<double>(sum_long(S.weight_mm2)), 0.5, 1e-15);
  EXPECT_EQ(S.weight_mm2[S.vertex_sample[4]], 0.0);
  EXPECT_EQ(S.face_divisions[1], 6);
  int on_segment = 0;
  for (Eigen::Index s = 0; s < S.size(); ++s) {
    if (S.P(s, 0) == 0 && S.P(s, 1) == 0 && S.P(s, 2) > 0) {
      ++on_segment;
      EXPECT_EQ(S.weight_mm2[s], 0.0);
    }
  }
  // 5 edge nodes and the far end, plus the 10 "interior" nodes of the flat lattice, all on it.
  EXPECT_EQ(on_segment, 16);
  for (Eigen::Index s = 0; s < S.size(); ++s) expect_on_face(m, S, s, 1e-15);

  // No faces: no samples. Bad options and bad meshes are refused with the option named.
  TriMesh points_only;
  points_only.V = m.V;
  EXPECT_EQ(sample_surface(points_only).size(), 0);
  for (double bad : {0.0, -1.0, std::nan(""), std::numeric_limits<double>::infinity()}) {
    SurfaceSamplingOptions b;
    b.sample_spacing_mm = bad;
    try {
      sample_surface(m, b);
      ADD_FAILURE() << "accepted spacing " << bad;
    } catch (const InvalidInput& e) {
      EXPECT_NE(std::string(e.what()).find("sample_spacing_mm"), std::string::npos) << e.what();
    }
  }
  SurfaceSamplingOptions tiny;
  tiny.sample_spacing_mm = 1e-5;  // 10^10 nodes for the 3 mm segment
  EXPECT_THROW(sample_surface(m, tiny), InvalidInput);
  TriMesh bad = m;
  bad.F(0, 1) = 17;
  EXPECT_THROW(sample_surface(bad), InvalidInput);
}

}  // namespace
}  // namespace osteon::metrics
