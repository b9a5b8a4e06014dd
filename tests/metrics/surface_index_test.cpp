// SurfaceIndex against an independent double-precision brute force (Ericson's Voronoi-region
// closest point, written here), closed forms (sphere), and an independent inside/outside
// oracle (the generalised winding number) for the signs.
#include "osteon/metrics/surface_index.h"

#include "osteon/core/error.h"
#include "osteon/core/io.h"
#include "osteon/core/rng.h"
#include "osteon/core/topology.h"
#include "osteon/sim/analytic_shapes.h"
#include "sampled_meshes.h"
#include "test_paths.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <Eigen/Geometry>

#include <array>
#include <cmath>
#include <cstring>
#include <cstdlib>
#include <limits>
#include <optional>
#include <string>
#include <vector>

namespace osteon::metrics {
namespace {

using Vec3 = Eigen::Vector3d;

// ---- the reference: O(P·F), no shared code with the implementation ----

Vec3 ref_closest_on_segment(const Vec3& p, const Vec3& a, const Vec3& b) {
  const Vec3 ab = b - a;
  const double len_sq = ab.squaredNorm();
  if (len_sq == 0) return a;
  const double t = std::clamp((p - a).dot(ab) / len_sq, 0.0, 1.0);
  return a + t * ab;
}

// Ericson, Real-Time Collision Detection (2005), 5.1.5.
Vec3 ref_closest_on_triangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return a;
  const Vec3 bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + d1 / (d1 - d3) * ab;
  const Vec3 cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + d2 / (d2 - d6) * ac;
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) return b + (d4 - d3) / ((d4 - d3) + (d5 - d6)) * (c - b);
  const double denom = 1 / (va + vb + vc);
  return a + ab * (vb * denom) + ac * (vc * denom);
}

// Exactly collinear or coincident corners: the triangle is its three segments.
double ref_distance_to_face(const Vec3& p, const TriMesh& mesh, Eigen::Index f) {
  const Vec3 a = mesh.V.row(mesh.F(f, 0)), b = mesh.V.row(mesh.F(f, 1)), c = mesh.V.row(mesh.F(f, 2));
  double best = std::min({(p - ref_closest_on_segment(p, a, b)).norm(), (p - ref_closest_on_segment(p, b, c)).norm(),
                          (p - ref_closest_on_segment(p, c, a)).norm()});
  if ((b - a).cross(c - a).squaredNorm() > 0) best = std::min(best, (p - ref_closest_on_triangle(p, a, b, c)).norm());
  return best;
}

double ref_distance(const Vec3& p, const TriMesh& mesh) {
  double best = std::numeric_limits<double>::infinity();
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) best = std::min(best, ref_distance_to_face(p, mesh, f));
  return best;
}

// Generalised winding number (Jacobson et al. 2013) by the solid angle of each triangle (van
// Oosterom & Strackee 1983): ~1 inside a closed outward-oriented mesh, ~0 outside.
double winding_number(const Vec3& p, const TriMesh& mesh) {
  double total = 0;
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
    const Vec3 a = Vec3(mesh.V.row(mesh.F(f, 0))) - p, b = Vec3(mesh.V.row(mesh.F(f, 1))) - p,
               c = Vec3(mesh.V.row(mesh.F(f, 2))) - p;
    const double la = a.norm(), lb = b.norm(), lc = c.norm();
    const double numerator = a.dot(b.cross(c));
    const double denominator = la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb;
    total += 2 * std::atan2(numerator, denominator);
  }
  return total / (4 * M_PI);
}

// ---- fixtures ----

TriMesh talus() { return read_mesh(test::fixture_path("bones/talus_L_VHF.ply")); }

// Points around a mesh: uniform in its padded box, near its vertices, exactly on vertices and
// edge midpoints, and far outliers 1000 mm away.
Points3 query_cloud(const TriMesh& mesh, std::uint64_t seed, int n_each) {
  Rng rng(seed);
  const BoundingBox box = bounding_box(mesh.V);
  const Vec3 pad = Vec3::Constant(0.2 * box.diagonal_mm());
  std::vector<Vec3> points;
  for (int i = 0; i < n_each; ++i) {
    Vec3 p;
    for (int k = 0; k < 3; ++k) p[k] = rng.uniform(box.min_mm[k] - pad[k], box.max_mm[k] + pad[k]);
    points.push_back(p);
  }
  for (int i = 0; i < n_each; ++i) {
    const auto v = static_cast<Eigen::Index>(rng.below(static_cast<std::uint64_t>(mesh.V.rows())));
    points.push_back(Vec3(mesh.V.row(v)) + 0.05 * Vec3(rng.normal(), rng.normal(), rng.normal()));
  }
  for (int i = 0; i < n_each / 4; ++i) {
    const auto f = static_cast<Eigen::Index>(rng.below(static_cast<std::uint64_t>(mesh.F.rows())));
    points.push_back(mesh.V.row(mesh.F(f, 0)));
    points.push_back(0.5 * (Vec3(mesh.V.row(mesh.F(f, 1))) + Vec3(mesh.V.row(mesh.F(f, 2)))));
  }
  const Vec3 centre = 0.5 * (box.min_mm + box.max_mm);
  for (int i = 0; i < 8; ++i) {
    const Vec3 dir = Vec3(rng.normal(), rng.normal(), rng.normal()).normalized();
    points.push_back(centre + (0.5 * box.diagonal_mm() + 1000.0) * dir);
  }
  Points3 P(static_cast<Eigen::Index>(points.size()), 3);
  for (std::size_t i = 0; i < points.size(); ++i) P.row(static_cast<Eigen::Index>(i)) = points[i];
  return P;
}

// Every per-query output agrees with the brute force and with itself.
void expect_matches_brute_force(const TriMesh& mesh, const Points3& P, const std::string& name) {
  const SurfaceIndex index(mesh);
  const ClosestPoints r = index.closest(P);
  ASSERT_EQ(r.distance_mm.size(), P.rows());
  for (Eigen::Index i = 0; i < P.rows(); ++i) {
    const Vec3 p = P.row(i);
    const double expected = ref_distance(p, mesh);
    ASSERT_NEAR(r.distance_mm[i], expected, 1e-9) << name << " query " << i;
    // The reported face really is at that distance, and the closest point is consistent.
    const std::int32_t f = r.face[i];
    ASSERT_GE(f, 0);
    ASSERT_LT(f, mesh.F.rows());
    EXPECT_NEAR(ref_distance_to_face(p, mesh, f), expected, 1e-9) << name << " query " << i;
    const Vec3 c = r.closest_mm.row(i);
    EXPECT_NEAR((p - c).norm(), r.distance_mm[i], 1e-9) << name << " query " << i;
    const Vec3 from_bary = r.barycentric(i, 0) * Vec3(mesh.V.row(mesh.F(f, 0))) +
                           r.barycentric(i, 1) * Vec3(mesh.V.row(mesh.F(f, 1))) +
                           r.barycentric(i, 2) * Vec3(mesh.V.row(mesh.F(f, 2)));
    EXPECT_NEAR((from_bary - c).norm(), 0, 1e-9) << name << " query " << i;
    EXPECT_NEAR(r.barycentric.row(i).sum(), 1, 1e-12);
    EXPECT_GE(r.barycentric.row(i).minCoeff(), -1e-12);
  }
}

// Every output of two answers to the same queries is bitwise equal.
void expect_same_bits(const ClosestPoints& a, const ClosestPoints& b, const std::string& what) {
  auto same = [](const auto& x, const auto& y) {
    return x.size() == y.size() && std::memcmp(x.data(), y.data(), sizeof(*x.data()) * static_cast<std::size_t>(x.size())) == 0;
  };
  EXPECT_TRUE(same(a.distance_mm, b.distance_mm)) << what;
  EXPECT_TRUE(same(a.signed_distance_mm, b.signed_distance_mm)) << what;
  EXPECT_TRUE(same(a.face, b.face)) << what;
  EXPECT_TRUE(same(a.barycentric, b.barycentric)) << what;
  EXPECT_TRUE(same(a.closest_mm, b.closest_mm)) << what;
  EXPECT_EQ(a.feature, b.feature) << what;
}

TEST(SurfaceIndex, SingleTriangleSevenVoronoiRegions) {
  TriMesh mesh;
  mesh.V.resize(3, 3);
  mesh.V << 0, 0, 0, 1, 0, 0, 0, 1, 0;
  mesh.F.resize(1, 3);
  mesh.F << 0, 1, 2;
  const double h = 0.5;
  struct Case {
    Vec3 q, closest;
    ClosestFeature feature;
    Vec3 bary;
  };
  const std::vector<Case> cases = {
      {{0.25, 0.25, h}, {0.25, 0.25, 0}, ClosestFeature::Face, {0.5, 0.25, 0.25}},
      {{0.5, -1, h}, {0.5, 0, 0}, ClosestFeature::Edge0, {0.5, 0.5, 0}},
      {{1, 1, h}, {0.5, 0.5, 0}, ClosestFeature::Edge1, {0, 0.5, 0.5}},
      {{-1, 0.25, -h}, {0, 0.25, 0}, ClosestFeature::Edge2, {0.75, 0, 0.25}},
      {{-1, -1, h}, {0, 0, 0}, ClosestFeature::Vertex0, {1, 0, 0}},
      {{2, -0.5, h}, {1, 0, 0}, ClosestFeature::Vertex1, {0, 1, 0}},
      {{-0.5, 2, -h}, {0, 1, 0}, ClosestFeature::Vertex2, {0, 0, 1}},
  };
  Points3 P(static_cast<Eigen::Index>(cases.size()), 3);
  for (std::size_t i = 0; i < cases.size(); ++i) P.row(static_cast<Eigen::Index>(i)) = cases[i].q;
  const SurfaceIndex index(mesh);
  EXPECT_FALSE(index.is_closed());
  ClosestQueryOptions options;
  options.signed_distance = true;
  const ClosestPoints r = index.closest(P, options);
  for (std::size_t i = 0; i < cases.size(); ++i) {
    const auto row = static_cast<Eigen::Index>(i);
    EXPECT_EQ(r.face[row], 0);
    EXPECT_EQ(r.feature[i], cases[i].feature) << "case " << i;
    EXPECT_NEAR((Vec3(r.closest_mm.row(row)) - cases[i].closest).norm(), 0, 1e-15) << "case " << i;
    EXPECT_NEAR((Vec3(r.barycentric.row(row)) - cases[i].bary).norm(), 0, 1e-15) << "case " << i;
    EXPECT_NEAR(r.distance_mm[row], (cases[i].q - cases[i].closest).norm(), 1e-15);
  }
  // The interior has a side even on an open mesh; edges and vertices of a lone triangle do not.
  EXPECT_EQ(r.sign_status[0], SignStatus::Defined);
  EXPECT_EQ(r.signed_distance_mm[0], h);
  for (std::size_t i = 1; i < cases.size(); ++i) {
    EXPECT_EQ(r.sign_status[i], SignStatus::Boundary) << "case " << i;
    EXPECT_TRUE(std::isnan(r.signed_distance_mm[static_cast<Eigen::Index>(i)]));
  }
  EXPECT_EQ(r.n_sign_undefined, 6);
}

TEST(SurfaceIndex, EqualsBruteForceOnAnalyticMeshes) {
  expect_matches_brute_force(sim::make_icosphere(10, 3), query_cloud(sim::make_icosphere(10, 3), 1, 300), "icosphere");
  const TriMesh torus = sim::make_torus(20, 5, 40, 20);
  expect_matches_brute_force(torus, query_cloud(torus, 2, 300), "torus");
  const TriMesh capsule = sim::make_capsule(5, 20, 24);
  expect_matches_brute_force(capsule, query_cloud(capsule, 3, 300), "capsule");
}

TEST(SurfaceIndex, EqualsBruteForceOnRealBone) {
  const TriMesh mesh = talus();
  expect_matches_brute_force(mesh, query_cloud(mesh, 4, 200), "talus");
}

TEST(SurfaceIndex, PointsOnVerticesAndEdgesHaveDistanceZero) {
  const TriMesh mesh = talus();
  Points3 P(200, 3);
  Rng rng(5);
  for (Eigen::Index i = 0; i < 100; ++i) P.row(i) = mesh.V.row(static_cast<Eigen::Index>(rng.below(5539)));
  for (Eigen::Index i = 100; i < 200; ++i) {
    const auto f = static_cast<Eigen::Index>(rng.below(static_cast<std::uint64_t>(mesh.F.rows())));
    const Vec3 a = mesh.V.row(mesh.F(f, 0)), b = mesh.V.row(mesh.F(f, 1));
    P.row(i) = a + 0.375 * (b - a);  // on the edge up to one rounding of the coordinates
  }
  const ClosestPoints r = SurfaceIndex(mesh).closest(P);
  for (Eigen::Index i = 0; i < 100; ++i) {
    EXPECT_EQ(r.distance_mm[i], 0.0) << i;  // a vertex is met exactly
    EXPECT_GE(static_cast<int>(r.feature[static_cast<std::size_t>(i)]), static_cast<int>(ClosestFeature::Vertex0));
  }
  for (Eigen::Index i = 100; i < 200; ++i) EXPECT_LT(r.distance_mm[i], 1e-12) << i;
}

TEST(SurfaceIndex, FarFromOriginEqualsRecentredProblem) {
  // Recentring: a mesh and its queries 1000 mm away give the distances of the centred problem.
  const TriMesh centred = sim::make_capsule(5, 20, 24);
  TriMesh far = centred;
  const Eigen::RowVector3d shift(1000, -1000, 1000);
  far.V.rowwise() += shift;
  const Points3 P = query_cloud(centred, 6, 400);
  Points3 P_far = P;
  P_far.rowwise() += shift;
  const ClosestPoints a = SurfaceIndex(centred).closest(P);
  const ClosestPoints b = SurfaceIndex(far).closest(P_far);
  for (Eigen::Index i = 0; i < P.rows(); ++i) {
    ASSERT_NEAR(a.distance_mm[i], b.distance_mm[i], 1e-9) << i;
    EXPECT_NEAR((Vec3(a.closest_mm.row(i)) + shift.transpose() - Vec3(b.closest_mm.row(i))).norm(), 0, 1e-9);
  }
  expect_matches_brute_force(far, P_far, "capsule 1000 mm away");
}

TEST(SurfaceIndex, DegenerateTrianglesAreSegmentsAndPoints) {
  TriMesh mesh;
  mesh.V.resize(8, 3);
  mesh.V << 0, 0, 0,  //
      1, 0, 0,        //
      0, 1, 0,        //
      10, 0, 0,       // 3: collinear triple 3, 4, 5
      14, 0, 0,       //
      12, 0, 0,       //
      0, 10, 0,       // 6: repeated-vertex face (6, 6, 7) is the segment 6-7
      0, 10, 4;
  mesh.F.resize(4, 3);
  mesh.F << 0, 1, 2,  //
      3, 4, 5,        // zero area
      6, 6, 7,        // repeated index
      7, 7, 7;        // a single point
  const SurfaceIndex index(mesh);
  EXPECT_EQ(index.n_degenerate_faces(), 3);
  Points3 P(5, 3);
  P << 12.5, 3, 0,  // above the middle of the collinear segment 3-4 (through 5)
      15, 0, 0,     // past its end 4
      0, 11, 2,     // beside the segment 6-7
      0, 10, 5,     // beyond 7: the point face and the segment tie at vertex 7
      0, 10, -1;    // below 6
  const ClosestPoints r = index.closest(P);
  EXPECT_NEAR(r.distance_mm[0], 3, 1e-15);
  EXPECT_EQ(r.face[0], 1);
  EXPECT_TRUE(r.feature[0] == ClosestFeature::Edge0 || r.feature[0] == ClosestFeature::Edge1 ||
              r.feature[0] == ClosestFeature::Edge2);
  EXPECT_NEAR(r.distance_mm[1], 1, 1e-15);
  EXPECT_EQ(r.face[1], 1);
  EXPECT_EQ(r.feature[1], ClosestFeature::Vertex1);
  EXPECT_NEAR(r.distance_mm[2], 1, 1e-15);
  EXPECT_EQ(r.face[2], 2);
  EXPECT_NEAR(r.distance_mm[3], 1, 1e-15);
  EXPECT_EQ(r.face[3], 2);  // faces 2 and 3 tie exactly at vertex 7: the lower index wins
  EXPECT_NEAR(r.distance_mm[4], 1, 1e-15);
  EXPECT_EQ(r.face[4], 2);
  ClosestQueryOptions options;
  options.signed_distance = true;
  const ClosestPoints s = index.closest(P, options);
  // These degenerate faces stand alone, so their edges are also boundary edges (reported first).
  for (std::size_t i = 0; i < 5; ++i) EXPECT_NE(s.sign_status[i], SignStatus::Defined) << i;
  expect_matches_brute_force(mesh, query_cloud(mesh, 7, 200), "degenerate");
}

TEST(SurfaceIndex, SliverInClosedMeshMakesItsNeighbourhoodDegenerate) {
  // Split one edge (a, b) of an icosphere at its midpoint m on one side only and close the crack
  // with the zero-area sliver (b, m, a): still closed, manifold and consistently oriented.
  TriMesh mesh = sim::make_icosphere(10, 1);
  const std::int32_t a = mesh.F(0, 0), b = mesh.F(0, 1), c = mesh.F(0, 2);
  const auto m = static_cast<std::int32_t>(mesh.V.rows());
  mesh.V.conservativeResize(m + 1, 3);
  mesh.V.row(m) = 0.5 * (mesh.V.row(a) + mesh.V.row(b));
  mesh.F.row(0) << a, m, c;
  mesh.F.conservativeResize(mesh.F.rows() + 2, 3);
  mesh.F.row(mesh.F.rows() - 2) << m, b, c;
  mesh.F.row(mesh.F.rows() - 1) << b, m, a;
  ASSERT_TRUE(mesh_topology(mesh).is_closed);
  const SurfaceIndex index(mesh);
  EXPECT_TRUE(index.is_closed());
  EXPECT_EQ(index.n_degenerate_faces(), 1);
  Points3 P(2, 3);
  P.row(0) = 1.2 * mesh.V.row(m);   // outside, over the sliver
  P.row(1) = -1.2 * mesh.V.row(m);  // the far side of the sphere
  ClosestQueryOptions options;
  options.signed_distance = true;
  const ClosestPoints r = index.closest(P, options);
  EXPECT_EQ(r.sign_status[0], SignStatus::Degenerate);
  EXPECT_TRUE(std::isnan(r.signed_distance_mm[0]));
  EXPECT_EQ(r.sign_status[1], SignStatus::Defined);
  EXPECT_GT(r.signed_distance_mm[1], 0);
  expect_matches_brute_force(mesh, query_cloud(mesh, 12, 200), "sliver");
}

TEST(SurfaceIndex, TiesGoToTheLowestFace) {
  // Duplicated triangle (rotated corner order) in front of the original, and a shared edge.
  TriMesh mesh;
  mesh.V.resize(4, 3);
  mesh.V << 0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 1, 0;
  mesh.F.resize(3, 3);
  mesh.F << 1, 3, 2,  // right triangle of the square
      2, 0, 1,        // left triangle, rotated
      0, 1, 2;        // the left triangle again
  Points3 P(3, 3);
  P << 0.2, 0.2, 1,  // over the duplicated left triangle: faces 1 and 2 tie
      0.5, 0.5, 1,   // over the shared diagonal 1-2: faces 0, 1, 2 tie
      1, 0, 1;       // over vertex 1, used by all three
  const ClosestPoints r = SurfaceIndex(mesh).closest(P);
  EXPECT_EQ(r.face[0], 1);
  EXPECT_EQ(r.face[1], 0);
  EXPECT_EQ(r.face[2], 0);
  for (Eigen::Index i = 0; i < 3; ++i) EXPECT_EQ(r.distance_mm[i], 1.0);

  // On a real mesh: points straight out of a vertex report its lowest-index face.
  const TriMesh sphere = sim::make_icosphere(10, 2);
  Points3 Q(sphere.V.rows(), 3);
  for (Eigen::Index v = 0; v < sphere.V.rows(); ++v) Q.row(v) = 1.5 * sphere.V.row(v);
  const ClosestPoints s = SurfaceIndex(sphere).closest(Q);
  for (Eigen::Index v = 0; v < sphere.V.rows(); ++v) {
    std::int32_t lowest = std::numeric_limits<std::int32_t>::max();
    for (Eigen::Index f = 0; f < sphere.F.rows() && lowest == std::numeric_limits<std::int32_t>::max(); ++f) {
      if ((sphere.F.row(f).array() == v).any()) lowest = static_cast<std::int32_t>(f);
    }
    EXPECT_EQ(s.face[v], lowest) << "vertex " << v;
    EXPECT_EQ(s.distance_mm[v], (Vec3(Q.row(v)) - Vec3(sphere.V.row(v))).norm());
  }
}

TEST(SurfaceIndex, IcosphereAgainstClosedFormWithinChordError) {
  const double r_mm = 10;
  const TriMesh mesh = sim::make_icosphere(r_mm, 4);
  // Every mesh point lies in the shell [r - s, r], with s = r - sqrt(r^2 - rho^2) for the
  // largest circumradius rho of a face (a flat triangle inscribed in the sphere). The radial
  // ray through q meets the mesh inside that shell, so |d_mesh - |‖q‖ - r|| <= s.
  double rho_max = 0;
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
    const Vec3 a = mesh.V.row(mesh.F(f, 0)), b = mesh.V.row(mesh.F(f, 1)), c = mesh.V.row(mesh.F(f, 2));
    const double la = (b - c).norm(), lb = (c - a).norm(), lc = (a - b).norm();
    rho_max = std::max(rho_max, la * lb * lc / (2 * (b - a).cross(c - a).norm()));
  }
  const double sagitta_mm = r_mm - std::sqrt(r_mm * r_mm - rho_max * rho_max);
  ASSERT_LT(sagitta_mm, 0.02);
  Rng rng(8);
  Points3 P(3000, 3);
  for (Eigen::Index i = 0; i < P.rows(); ++i) {
    const Vec3 dir = Vec3(rng.normal(), rng.normal(), rng.normal()).normalized();
    P.row(i) = rng.uniform(0.2, 2.0) * r_mm * dir;
  }
  ClosestQueryOptions options;
  options.signed_distance = true;
  const ClosestPoints res = SurfaceIndex(mesh).closest(P, options);
  EXPECT_EQ(res.n_sign_undefined, 0);
  double worst = 0;
  for (Eigen::Index i = 0; i < P.rows(); ++i) {
    const double t = P.row(i).norm();
    const double err = std::abs(res.distance_mm[i] - std::abs(t - r_mm));
    worst = std::max(worst, err);
    EXPECT_LE(err, sagitta_mm * (1 + 1e-12)) << i;
    if (t > r_mm) {
      EXPECT_GT(res.signed_distance_mm[i], 0) << i;
    }
    if (t < r_mm - sagitta_mm) {
      EXPECT_LT(res.signed_distance_mm[i], 0) << i;
    }
  }
  EXPECT_GT(worst, 0.3 * sagitta_mm);  // the bound is tight, not vacuous
}

TEST(SurfaceIndex, TorusSignsInsideTubeOutsideAndInTheHole) {
  const double R = 20, r = 5;
  const TriMesh mesh = sim::make_torus(R, r, 96, 48);
  const sim::Torus torus(R, r);
  Rng rng(9);
  std::vector<Vec3> points;
  // Pushed off every 7th vertex along the exact normal, both ways: closest features there are
  // vertices and edges, where the pseudo-normals matter.
  for (Eigen::Index v = 0; v < mesh.V.rows(); v += 7) {
    const Vec3 p = mesh.V.row(v);
    const Vec3 n = torus.normal(p);
    points.push_back(p + 0.3 * n);
    points.push_back(p - 0.3 * n);
  }
  for (int i = 0; i < 2000; ++i) points.emplace_back(rng.uniform(-30, 30), rng.uniform(-30, 30), rng.uniform(-8, 8));
  for (int i = 0; i < 200; ++i) {  // in the hole, near the axis
    points.emplace_back(rng.uniform(-10, 10), rng.uniform(-10, 10), rng.uniform(-3, 3));
  }
  Points3 P(static_cast<Eigen::Index>(points.size()), 3);
  for (std::size_t i = 0; i < points.size(); ++i) P.row(static_cast<Eigen::Index>(i)) = points[i];
  const SurfaceIndex index(mesh);
  EXPECT_TRUE(index.is_closed());
  ClosestQueryOptions options;
  options.signed_distance = true;
  const ClosestPoints res = index.closest(P, options);
  EXPECT_EQ(res.n_sign_undefined, 0);
  int checked_inside = 0, checked_outside = 0, hole = 0;
  for (Eigen::Index i = 0; i < P.rows(); ++i) {
    const Vec3 p = P.row(i);
    const double truth = torus.signed_distance_mm(p);
    if (std::abs(truth) < 0.1) continue;  // within the mesh's chord error (< 0.03 mm here)
    ASSERT_EQ(res.signed_distance_mm[i] > 0, truth > 0) << "point " << p.transpose() << " truth " << truth;
    EXPECT_NEAR(std::abs(res.signed_distance_mm[i]), res.distance_mm[i], 0);
    (truth > 0 ? checked_outside : checked_inside)++;
    if (p.head<2>().norm() < R - r) ++hole;
  }
  EXPECT_GT(checked_inside, 500);
  EXPECT_GT(checked_outside, 1000);
  EXPECT_GT(hole, 150);
}

TEST(SurfaceIndex, TalusSignsAgreeWithWindingNumber) {
  const TriMesh mesh = talus();
  const SurfaceIndex index(mesh);
  ASSERT_TRUE(index.is_closed());
  Rng rng(10);
  std::vector<Vec3> points;
  for (int i = 0; i < 300; ++i) {
    const auto f = static_cast<Eigen::Index>(rng.below(static_cast<std::uint64_t>(mesh.F.rows())));
    const Vec3 a = mesh.V.row(mesh.F(f, 0)), b = mesh.V.row(mesh.F(f, 1)), c = mesh.V.row(mesh.F(f, 2));
    const Vec3 n = (b - a).cross(c - a).normalized();
    double u = rng.uniform01(), w = rng.uniform01();
    if (u + w > 1) u = 1 - u, w = 1 - w;
    const Vec3 on_face = a + u * (b - a) + w * (c - a);
    const double delta = (i % 3 == 0) ? 1e-3 : (i % 3 == 1 ? 0.05 : 0.5);
    points.push_back(on_face + delta * n);
    points.push_back(on_face - delta * n);
    // Out of a vertex and an edge midpoint, along area-weighted normals, to reach those features.
    Vec3 vertex_normal = Vec3::Zero();
    const std::int32_t v = mesh.F(f, 0);
    for (Eigen::Index g = 0; g < mesh.F.rows(); ++g) {
      if ((mesh.F.row(g).array() == v).any()) {
        vertex_normal += (Vec3(mesh.V.row(mesh.F(g, 1))) - Vec3(mesh.V.row(mesh.F(g, 0))))
                             .cross(Vec3(mesh.V.row(mesh.F(g, 2))) - Vec3(mesh.V.row(mesh.F(g, 0))));
      }
    }
    points.push_back(a + delta * vertex_normal.normalized());
    points.push_back(a - delta * vertex_normal.normalized());
    points.push_back(0.5 * (a + b) + delta * n);
    points.push_back(0.5 * (a + b) - delta * n);
  }
  Points3 P(static_cast<Eigen::Index>(points.size()), 3);
  for (std::size_t i = 0; i < points.size(); ++i) P.row(static_cast<Eigen::Index>(i)) = points[i];
  ClosestQueryOptions options;
  options.signed_distance = true;
  const ClosestPoints res = index.closest(P, options);
  EXPECT_EQ(res.n_sign_undefined, 0);
  int vertex_features = 0, edge_features = 0;
  for (Eigen::Index i = 0; i < P.rows(); ++i) {
    const double w = winding_number(P.row(i), mesh);
    ASSERT_TRUE(std::abs(w) < 0.01 || std::abs(w - 1) < 0.01) << "winding number " << w;
    ASSERT_EQ(res.signed_distance_mm[i] < 0, w > 0.5) << "point " << i << " winding " << w;
    const int feature = static_cast<int>(res.feature[static_cast<std::size_t>(i)]);
    vertex_features += feature >= static_cast<int>(ClosestFeature::Vertex0);
    edge_features += feature >= 1 && feature <= 3;
  }
  EXPECT_GT(vertex_features, 50);  // the test does reach the vertex and edge pseudo-normals
  EXPECT_GT(edge_features, 50);
}

TriMesh hemisphere() {
  const TriMesh sphere = sim::make_icosphere(10, 3);
  TriMesh cap;
  cap.V = sphere.V;
  std::vector<Eigen::Index> keep;
  for (Eigen::Index f = 0; f < sphere.F.rows(); ++f) {
    const double z = (sphere.V(sphere.F(f, 0), 2) + sphere.V(sphere.F(f, 1), 2) + sphere.V(sphere.F(f, 2), 2)) / 3;
    if (z > 0) keep.push_back(f);
  }
  cap.F.resize(static_cast<Eigen::Index>(keep.size()), 3);
  for (std::size_t i = 0; i < keep.size(); ++i) cap.F.row(static_cast<Eigen::Index>(i)) = sphere.F.row(keep[i]);
  return cap;
}

TEST(SurfaceIndex, OpenMeshSignUndefinedAtTheBoundary) {
  const TriMesh cap = hemisphere();
  const SurfaceIndex index(cap);
  EXPECT_FALSE(index.is_closed());
  Points3 P(4, 3);
  P << 0, 0, 12,  // above the pole: face interior, outside
      0, 0, 8,     // below the pole: inside
      0, 0, -20,   // far below the rim: closest point on the boundary
      15, 0, -5;   // beside and below the rim
  ClosestQueryOptions options;
  options.signed_distance = true;
  const ClosestPoints r = index.closest(P, options);
  EXPECT_GT(r.signed_distance_mm[0], 0);
  EXPECT_LT(r.signed_distance_mm[1], 0);
  EXPECT_EQ(r.sign_status[0], SignStatus::Defined);
  for (Eigen::Index i : {2, 3}) {
    EXPECT_TRUE(std::isnan(r.signed_distance_mm[i])) << i;
    EXPECT_EQ(r.sign_status[static_cast<std::size_t>(i)], SignStatus::Boundary) << i;
  }
  EXPECT_EQ(r.n_sign_undefined, 2);
}

TEST(SurfaceIndex, ClosedAgreesWithMeshTopology) {
  std::vector<TriMesh> meshes = {sim::make_icosphere(5, 2), sim::make_torus(10, 3, 12, 8), talus(), hemisphere()};
  // Three faces on one edge (non-manifold), and a sphere with a duplicated face.
  TriMesh fin = sim::make_icosphere(5, 1);
  fin.V.conservativeResize(fin.V.rows() + 1, 3);
  fin.V.row(fin.V.rows() - 1) << 0, 0, 20;
  fin.F.conservativeResize(fin.F.rows() + 1, 3);
  fin.F.row(fin.F.rows() - 1) << fin.F(0, 0), fin.F(0, 1), static_cast<std::int32_t>(fin.V.rows() - 1);
  meshes.push_back(fin);
  TriMesh duplicated = sim::make_icosphere(5, 1);
  duplicated.F.conservativeResize(duplicated.F.rows() + 1, 3);
  duplicated.F.row(duplicated.F.rows() - 1) = duplicated.F.row(3);
  meshes.push_back(duplicated);
  for (std::size_t i = 0; i < meshes.size(); ++i) {
    EXPECT_EQ(SurfaceIndex(meshes[i]).is_closed(), mesh_topology(meshes[i]).is_closed) << "mesh " << i;
  }
  EXPECT_FALSE(SurfaceIndex(fin).is_closed());
}

TEST(SurfaceIndex, PinchedVertexAndFlippedFaceLeaveSignUndefined) {
  // Two tetrahedra touching at one apex, side by side above z = 0 (a V): every edge has two
  // faces (closed), but the apex has two fans and no meaningful normal; a point below the apex
  // has the apex as its unique closest point.
  TriMesh pinch;
  pinch.V.resize(7, 3);
  pinch.V << 0, 0, 0,                        // shared apex
      1, -0.5, 1, 2, 0, 1, 1, 0.5, 1,        // base of tetrahedron A (x > 0)
      -1, -0.5, 1, -2, 0, 1, -1, 0.5, 1;     // base of tetrahedron B (x < 0)
  pinch.F.resize(8, 3);
  for (int t = 0; t < 2; ++t) {
    const std::int32_t b = 1 + 3 * t;
    const std::int32_t faces[4][3] = {{b, b + 1, b + 2}, {0, b, b + 1}, {0, b + 1, b + 2}, {0, b + 2, b}};
    const Vec3 centre = (Vec3(pinch.V.row(b)) + Vec3(pinch.V.row(b + 1)) + Vec3(pinch.V.row(b + 2))) / 4;
    for (int k = 0; k < 4; ++k) {
      std::int32_t i0 = faces[k][0], i1 = faces[k][1], i2 = faces[k][2];
      const Vec3 a = pinch.V.row(i0), p1 = pinch.V.row(i1), p2 = pinch.V.row(i2);
      if ((p1 - a).cross(p2 - a).dot((a + p1 + p2) / 3 - centre) < 0) std::swap(i1, i2);  // outward
      pinch.F.row(4 * t + k) << i0, i1, i2;
    }
  }
  const SurfaceIndex index(pinch);
  EXPECT_TRUE(index.is_closed());
  EXPECT_EQ(index.is_closed(), mesh_topology(pinch).is_closed);
  Points3 P(3, 3);
  P << 0, 0, -1,   // below the apex: closest feature is the pinched vertex
      1.3, 0, 2,   // above A's base
      1.2, 0, 0.9; // inside A
  ClosestQueryOptions options;
  options.signed_distance = true;
  const ClosestPoints r = index.closest(P, options);
  EXPECT_EQ(r.distance_mm[0], 1.0);
  EXPECT_GE(static_cast<int>(r.feature[0]), static_cast<int>(ClosestFeature::Vertex0));
  EXPECT_EQ(r.sign_status[0], SignStatus::NonManifold);
  EXPECT_GT(r.signed_distance_mm[1], 0);
  EXPECT_LT(r.signed_distance_mm[2], 0);

  TriMesh flipped = sim::make_icosphere(10, 2);
  std::swap(flipped.F(7, 1), flipped.F(7, 2));
  const Eigen::Vector3d centre = (Vec3(flipped.V.row(flipped.F(7, 0))) + Vec3(flipped.V.row(flipped.F(7, 1))) +
                                  Vec3(flipped.V.row(flipped.F(7, 2)))) / 3;
  Points3 Q(1, 3);
  Q.row(0) = 1.1 * centre;
  const ClosestPoints s = SurfaceIndex(flipped).closest(Q, options);
  EXPECT_EQ(s.face[0], 7);
  EXPECT_EQ(s.sign_status[0], SignStatus::Inconsistent);
}

TEST(SurfaceIndex, BitIdenticalForOneAndTwoThreadsAndAnyQueryOrder) {
  const TriMesh mesh = talus();
  const Points3 P = query_cloud(mesh, 11, 20000);
  ClosestQueryOptions options;
  options.signed_distance = true;
  auto run = [&](int threads, const Points3& queries) {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(threads));
    return SurfaceIndex(mesh).closest(queries, options);
  };
  const ClosestPoints one = run(1, P);
  const ClosestPoints two = run(2, P);
  expect_same_bits(one, two, "1 against 2 threads");
  // Reversed query order: each query's answer does not depend on its neighbours.
  const Points3 reversed = P.colwise().reverse();
  const ClosestPoints back = run(2, reversed);
  for (Eigen::Index i = 0; i < P.rows(); ++i) {
    const Eigen::Index j = P.rows() - 1 - i;
    ASSERT_EQ(std::memcmp(&one.distance_mm[i], &back.distance_mm[j], sizeof(double)), 0) << i;
    ASSERT_EQ(one.face[i], back.face[j]) << i;
  }
}

// Scan-like clouds: many points per certificate cell (docs/metrics.md, "Certified cells"), at
// distances from 0 to well past the certificate's reach (about 3 mean edges), so that both the
// certified answers and the fallback for points just beyond the reach are exercised; plus
// repeated points and points exactly on vertices (ties inside one cell).
Points3 dense_scan(const TriMesh& mesh, std::uint64_t seed, int n, double max_offset_mm) {
  Rng rng(seed);
  Points3 P(n, 3);
  for (int i = 0; i < n; ++i) {
    const auto f = static_cast<Eigen::Index>(rng.below(static_cast<std::uint64_t>(mesh.F.rows())));
    const Vec3 a = mesh.V.row(mesh.F(f, 0)), b = mesh.V.row(mesh.F(f, 1)), c = mesh.V.row(mesh.F(f, 2));
    double u = rng.uniform(0, 1), v = rng.uniform(0, 1);
    if (u + v > 1) {
      u = 1 - u;
      v = 1 - v;
    }
    const Vec3 on = a + u * (b - a) + v * (c - a);
    const Vec3 dir = Vec3(rng.normal(), rng.normal(), rng.normal()).normalized();
    Vec3 p = on + rng.uniform(0, max_offset_mm) * dir;
    if (i % 50 == 7) p = a;                                    // exactly on a vertex
    if (i % 50 == 8 && i > 0) p = P.row(i - 1).transpose();   // a repeated point
    P.row(i) = p;
  }
  return P;
}

double mean_edge(const TriMesh& mesh) {
  double sum = 0;
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
    for (int k = 0; k < 3; ++k) sum += (mesh.V.row(mesh.F(f, k)) - mesh.V.row(mesh.F(f, (k + 1) % 3))).norm();
  }
  return sum / static_cast<double>(3 * mesh.F.rows());
}

TEST(SurfaceIndex, CertifiedCellsEqualBruteForceOnDenseScans) {
  const TriMesh sphere = sim::make_icosphere(10, 3);
  expect_matches_brute_force(sphere, dense_scan(sphere, 21, 2000, 4 * mean_edge(sphere)), "dense icosphere");
  const TriMesh bone = talus();
  expect_matches_brute_force(bone, dense_scan(bone, 22, 800, 4 * mean_edge(bone)), "dense talus");
}

TEST(SurfaceIndex, CertifiedCellsWithGiantAndDegenerateTrianglesFarFromOrigin) {
  // A fine sphere (cells about 3 of its edges wide), one triangle spanning hundreds of cells
  // through it, a zero-area triangle and a repeated-index one next to the surface, all 1000 mm
  // from the origin.
  TriMesh mesh = sim::make_icosphere(10, 3);
  const Eigen::Index n_v = mesh.V.rows(), n_f = mesh.F.rows();
  mesh.V.conservativeResize(n_v + 6, 3);
  mesh.V.row(n_v) << -60, -40, 0.3;
  mesh.V.row(n_v + 1) << 60, -40, -0.2;
  mesh.V.row(n_v + 2) << 0, 70, 0.1;
  mesh.V.row(n_v + 3) << 10.2, 0, 0;  // with the next two: a zero-area (collinear) triangle
  mesh.V.row(n_v + 4) << 10.6, 0, 0;
  mesh.V.row(n_v + 5) << 10.4, 0, 0;
  mesh.F.conservativeResize(n_f + 3, 3);
  mesh.F.row(n_f) << static_cast<std::int32_t>(n_v), static_cast<std::int32_t>(n_v + 1), static_cast<std::int32_t>(n_v + 2);
  mesh.F.row(n_f + 1) << static_cast<std::int32_t>(n_v + 3), static_cast<std::int32_t>(n_v + 4),
      static_cast<std::int32_t>(n_v + 3);
  mesh.F.row(n_f + 2) << static_cast<std::int32_t>(n_v + 3), static_cast<std::int32_t>(n_v + 4),
      static_cast<std::int32_t>(n_v + 5);
  mesh.V.rowwise() += Eigen::RowVector3d(1000, -700, 400);
  Points3 P = dense_scan(mesh, 23, 2500, 3.0);
  // Points right next to the giant triangle, far from the sphere: certified against it alone.
  Rng rng(24);
  for (Eigen::Index i = 0; i < 300; ++i) {
    P.row(i) = Eigen::RowVector3d(1000 + rng.uniform(-30, 30), -700 + rng.uniform(-30, -15), 400 + rng.uniform(-0.5, 0.5));
  }
  expect_matches_brute_force(mesh, P, "giant, degenerate, far");
}

// The triangles of an nx × ny lattice of vertices numbered row by row (j nx + i), two per
// square.
Triangles lattice_triangles(int nx, int ny) {
  Triangles F(2 * (nx - 1) * (ny - 1), 3);
  Eigen::Index f = 0;
  for (int j = 0; j + 1 < ny; ++j) {
    for (int i = 0; i + 1 < nx; ++i) {
      const std::int32_t a = j * nx + i, b = a + 1, c = a + nx, d = c + 1;
      F.row(f++) << a, b, d;
      F.row(f++) << a, d, c;
    }
  }
  return F;
}

// A curved height field whose rows of triangles are 0.3 mm down to 5e-5 mm wide and 1 mm long
// (|n|/l² from 0.3 to 5e-5): the cells' plane-and-edge bound is used above |n|/l² = 1e-3 and
// replaced by "always test" below it.
TriMesh needle_field() {
  const std::array<double, 4> widths_mm{0.3, 0.002, 0.0002, 0.00005};
  const int nx = 30, ny = 40;
  TriMesh mesh;
  mesh.V.resize(nx * ny, 3);
  double y = 0;
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) {
      const double x = i;
      mesh.V.row(j * nx + i) << x, y, 0.2 * std::sin(0.7 * x) + 0.1 * std::cos(1.3 * y);
    }
    y += widths_mm[static_cast<std::size_t>(j) % widths_mm.size()];
  }
  mesh.F = lattice_triangles(nx, ny);
  return mesh;
}

TEST(SurfaceIndex, CertifiedCellsWithNeedleTriangles) {
  // Both sides of the shape threshold must give the brute force's answer.
  const TriMesh mesh = needle_field();
  expect_matches_brute_force(mesh, dense_scan(mesh, 25, 2000, 0.5), "needles");
}

// Sets an environment variable for one scope, then restores it.
class ScopedEnv {
 public:
  ScopedEnv(const char* name, const char* value) : name_(name) {
    if (const char* old = std::getenv(name)) old_ = old;
    setenv(name, value, 1);
  }
  ~ScopedEnv() {
    if (old_) {
      setenv(name_, old_->c_str(), 1);
    } else {
      unsetenv(name_);
    }
  }
  ScopedEnv(const ScopedEnv&) = delete;
  ScopedEnv& operator=(const ScopedEnv&) = delete;

 private:
  const char* name_;
  std::optional<std::string> old_;
};

TEST(SurfaceIndex, BaselineKernelsEqualTheDefaultAndTheBruteForce) {
  // The certified cells' plane set-up and bounds run as AVX-512 where the CPU has it, else as
  // x86-64 baseline code; OSTEON_SIMD=baseline forces the latter, so that an AVX-512 machine
  // tests both. Both must give the brute force's answers and the same bits (only the set of
  // triangles tested may differ, never a tested triangle's distance).
  ClosestQueryOptions options;
  options.signed_distance = true;
  const TriMesh sphere = sim::make_icosphere(10, 3), needles = needle_field(), bone = talus();
  const Points3 on_sphere = dense_scan(sphere, 41, 1500, 4 * mean_edge(sphere));
  const Points3 on_needles = dense_scan(needles, 42, 1500, 0.5);
  const Points3 on_bone = dense_scan(bone, 43, 20000, 4 * mean_edge(bone));
  const SurfaceIndex bone_index(bone);
  const ClosestPoints fast = bone_index.closest(on_bone, options);
  {
    const ScopedEnv baseline("OSTEON_SIMD", "baseline");
    expect_matches_brute_force(sphere, on_sphere, "dense icosphere, baseline kernels");
    expect_matches_brute_force(needles, on_needles, "needles, baseline kernels");
    const ClosestPoints base = bone_index.closest(on_bone, options);
    expect_same_bits(fast, base, "default against baseline kernels");
  }
  const ScopedEnv typo("OSTEON_SIMD", "avx512");
  try {
    (void)bone_index.closest(on_bone.topRows(10));
    FAIL() << "OSTEON_SIMD=avx512 accepted";
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("OSTEON_SIMD"), std::string::npos) << e.what();
  }
}

// A planar grid of (nx - 1) × (ny - 1) squares of side `step`, two triangles each, at height z.
TriMesh plane_patch(int nx, int ny, double step, double z, double x0 = 0) {
  TriMesh mesh;
  mesh.V.resize(nx * ny, 3);
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) mesh.V.row(j * nx + i) << x0 + i * step, j * step, z + 0.01 * std::sin(i + 2.0 * j);
  }
  mesh.F = lattice_triangles(nx, ny);
  return mesh;
}

TEST(SurfaceIndex, GridCertificateEdgesAndNeighbourCubes) {
  // Two planes 1.5 mm apart, the upper one covering only half of the lower (mean edge ~0.3 mm,
  // cubes ~1 mm): queries at every height between and around them, on a lattice finer than
  // the cubes with points exactly on and just beside multiples of the step (cube faces lie at
  // such offsets from the box corner) and at distances on both sides of the certificate's
  // margin, so that the closest triangle often lies only in a neighbouring cube.
  const TriMesh mesh = test::concatenate(plane_patch(21, 21, 0.25, 0), plane_patch(11, 21, 0.25, 1.5, 0.1));
  std::vector<Vec3> points;
  Rng rng(31);
  for (int i = 0; i < 1500; ++i) {
    const double x = rng.uniform(-1, 6), y = rng.uniform(-1, 6), z = rng.uniform(-2, 3.5);
    points.push_back({x, y, z});
  }
  for (int i = -4; i <= 28; ++i) {
    for (const double dz : {0.0, 1e-9, 0.05, 0.1873, 0.25, 0.5, 0.75, 1.0, 1.2}) {
      const double x = 0.125 * i, y = 0.125 * ((7 * i) % 41);
      for (const double eps : {-1e-12, 0.0, 1e-12}) points.push_back({x + eps, y - eps, dz});
    }
  }
  Points3 P(static_cast<Eigen::Index>(points.size()), 3);
  for (std::size_t i = 0; i < points.size(); ++i) P.row(static_cast<Eigen::Index>(i)) = points[i];
  expect_matches_brute_force(mesh, P, "two planes");
}

TEST(SurfaceIndex, GridFarOutliersAndQueriesOutsideTheGrid) {
  const TriMesh mesh = talus();
  const BoundingBox box = bounding_box(mesh.V);
  Rng rng(32);
  std::vector<Vec3> points;
  // Outliers 10 to 1000 mm from a surface point, in random directions (the far search).
  for (const double d : {10.0, 30.0, 100.0, 300.0, 1000.0}) {
    for (int i = 0; i < 30; ++i) {
      const auto v = static_cast<Eigen::Index>(rng.below(static_cast<std::uint64_t>(mesh.V.rows())));
      points.push_back(Vec3(mesh.V.row(v)) + d * Vec3(rng.normal(), rng.normal(), rng.normal()).normalized());
    }
  }
  // Just outside the mesh's box on every side (negative cube coordinates and beyond the last
  // cube), 0 to 3 mm out.
  for (int i = 0; i < 300; ++i) {
    Vec3 p;
    for (int k = 0; k < 3; ++k) p[k] = rng.uniform(box.min_mm[k], box.max_mm[k]);
    const int axis = i % 3;
    p[axis] = (i / 3) % 2 ? box.max_mm[axis] + rng.uniform(0, 3) : box.min_mm[axis] - rng.uniform(0, 3);
    points.push_back(p);
  }
  Points3 P(static_cast<Eigen::Index>(points.size()), 3);
  for (std::size_t i = 0; i < points.size(); ++i) P.row(static_cast<Eigen::Index>(i)) = points[i];
  expect_matches_brute_force(mesh, P, "far and outside");
}

TEST(SurfaceIndex, GridDegenerateLattices) {
  // Many tiny triangles and one huge tilted one (2000 mm, its box spans the whole grid in all
  // three axes): the cube budget makes the cubes grow; and the opposite, many large triangles
  // and one tiny one (1e-4 mm) with queries around it.
  TriMesh tiny = sim::make_icosphere(0.5, 3);
  const Eigen::Index n_v = tiny.V.rows(), n_f = tiny.F.rows();
  tiny.V.conservativeResize(n_v + 3, 3);
  tiny.V.row(n_v) << -1000, -900, -800;
  tiny.V.row(n_v + 1) << 1000, -700, 900;
  tiny.V.row(n_v + 2) << 100, 1000, 1000;
  tiny.F.conservativeResize(n_f + 1, 3);
  tiny.F.row(n_f) << static_cast<std::int32_t>(n_v), static_cast<std::int32_t>(n_v + 1), static_cast<std::int32_t>(n_v + 2);
  Points3 P = dense_scan(tiny, 33, 1500, 0.3);
  Rng rng(34);
  for (Eigen::Index i = 0; i < 200; ++i) P.row(i) = 1200 * Eigen::RowVector3d(rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1));
  expect_matches_brute_force(tiny, P, "tiny and huge");

  TriMesh large = sim::make_icosphere(50, 2);
  const Eigen::Index m_v = large.V.rows(), m_f = large.F.rows();
  large.V.conservativeResize(m_v + 3, 3);
  large.V.row(m_v) << 10, 10, 10;
  large.V.row(m_v + 1) << 10.0001, 10, 10;
  large.V.row(m_v + 2) << 10, 10.0001, 10.00005;
  large.F.conservativeResize(m_f + 1, 3);
  large.F.row(m_f) << static_cast<std::int32_t>(m_v), static_cast<std::int32_t>(m_v + 1), static_cast<std::int32_t>(m_v + 2);
  Points3 Q = dense_scan(large, 35, 800, 5.0);
  for (Eigen::Index i = 0; i < 300; ++i) {
    Q.row(i) = Eigen::RowVector3d(10, 10, 10) + rng.uniform(0, 1e-3 * (1 + i % 7) * (i % 11)) *
                                                    Eigen::RowVector3d(rng.normal(), rng.normal(), rng.normal()).normalized();
  }
  expect_matches_brute_force(large, Q, "large and tiny");
}

TEST(SurfaceIndex, BadInputIsInvalidInput) {
  const TriMesh mesh = sim::make_icosphere(1, 1);
  const SurfaceIndex index(mesh);
  Points3 P = Points3::Zero(5, 3);
  P(3, 1) = std::numeric_limits<double>::quiet_NaN();
  try {
    (void)index.closest(P);
    FAIL() << "NaN query accepted";
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("query row 3"), std::string::npos) << e.what();
  }
  EXPECT_THROW(SurfaceIndex(TriMesh{}), InvalidInput);
  TriMesh points_only;
  points_only.V = Points3::Zero(3, 3);
  EXPECT_THROW(SurfaceIndex{points_only}, InvalidInput);
  TriMesh bad_index = mesh;
  bad_index.F(2, 1) = 1000;
  EXPECT_THROW(SurfaceIndex{bad_index}, InvalidInput);
  TriMesh nan_vertex = mesh;
  nan_vertex.V(0, 0) = std::numeric_limits<double>::infinity();
  EXPECT_THROW(SurfaceIndex{nan_vertex}, InvalidInput);
  // No queries is not an error.
  const ClosestPoints none = index.closest(Points3(0, 3));
  EXPECT_EQ(none.distance_mm.size(), 0);
}

TEST(SurfaceIndex, OptionalOutputsAndMove) {
  SurfaceIndex index(sim::make_icosphere(1, 1));
  SurfaceIndex moved(std::move(index));
  ClosestQueryOptions options;
  options.barycentrics = false;
  options.closest_points = false;
  const ClosestPoints r = moved.closest(Points3::Constant(1, 3, 2.0), options);
  EXPECT_EQ(r.barycentric.rows(), 0);
  EXPECT_EQ(r.closest_mm.rows(), 0);
  EXPECT_EQ(r.signed_distance_mm.size(), 0);
  EXPECT_EQ(r.distance_mm.size(), 1);
  EXPECT_GT(r.distance_mm[0], 2.0);
}

}  // namespace
}  // namespace osteon::metrics
